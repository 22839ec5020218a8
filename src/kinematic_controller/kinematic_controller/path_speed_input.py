"""The controller's real-time path speed input: which sample each answer is for, and the bounded stop (no rclpy).

``AnswerTracker``: the supervisor's ``path_speed_stamped`` carries the stamp of the joint-speed pair
it answers. The controller records the stamp of every pair it sends; each sample it expects the
answer to its previous pair. A sample that begins with only an answer for an older sample counts
as *late*; a pair that was never answered, because an answer for a later one came first (or it left
the bounded history unanswered), counts as *missing*.

``PathSpeedRamp``: the lambda_dot the controller uses falls at most by a bounded step per sample,
whatever the input does (a stale path speed, a restarted supervisor that answers 0): it ramps down,
never steps. A rise is taken as it comes.
"""

from collections import deque

# The supervisor's graceful stop: the same step, and its default length in samples. ``max_deceleration:
# 0`` here means from the speed the ramp starts at (the controller does not know lambda_dot_d).
from sm_runtime.liveness import DEFAULT_STOP_SAMPLES, stop_step
#: Sent stamps kept while they wait for their answer.
HISTORY = 256


class AnswerTracker:
    def __init__(self, history=HISTORY):
        self.waiting = deque(maxlen=int(history))   # stamps sent, not yet answered, oldest first
        self.last_sent_ns = None
        self.newest_ns = None     # stamp of the newest answer taken
        self.answered = 0
        self.late = 0
        self.missing = 0
        self.unknown = 0          # answers for a stamp this controller did not send (or older than the newest)

    def sent(self, stamp_ns):
        """A pair stamped ``stamp_ns`` went out."""
        if len(self.waiting) == self.waiting.maxlen:
            self.missing += 1     # the oldest leaves the history unanswered
        self.waiting.append(stamp_ns)
        self.last_sent_ns = stamp_ns

    def answer(self, stamp_ns):
        """An answer for ``stamp_ns`` arrived; True if its value is the one to use (not older than the newest)."""
        if self.newest_ns is not None and stamp_ns < self.newest_ns:
            self.unknown += 1
            return False
        if stamp_ns == self.newest_ns:
            return True           # the same sample again (a timer trigger, the supervisor's stop ramp)
        self.newest_ns = stamp_ns
        while self.waiting and self.waiting[0] < stamp_ns:
            self.waiting.popleft()
            self.missing += 1
        if self.waiting and self.waiting[0] == stamp_ns:
            self.waiting.popleft()
            self.answered += 1
        else:
            self.unknown += 1
        return True

    def check(self):
        """Before a sample: True (and counted late) if the previous pair's answer is not here yet.

        Before the first answer nothing is late: the supervisor is not there yet.
        """
        if self.last_sent_ns is None or self.newest_ns is None or self.newest_ns >= self.last_sent_ns:
            return False
        self.late += 1
        return True

    def lag_ns(self):
        """How far the newest answer's stamp is behind the last pair sent, ns (None before either)."""
        if self.last_sent_ns is None or self.newest_ns is None:
            return None
        return max(0, self.last_sent_ns - self.newest_ns)

    def restart(self):
        """Forget the stamps (a restarted time master: its stamps may start lower), keep the counts."""
        self.waiting.clear()
        self.last_sent_ns = self.newest_ns = None


class PathSpeedRamp:
    """The lambda_dot in use, falling at most ``max_deceleration * Ts`` per sample.

    :param sample_time: Ts, s
    :param max_deceleration: path units/s^2; 0: ``DEFAULT_STOP_SAMPLES`` samples from the speed a ramp
        starts at (outside a ramp: from the speed in use)
    """

    def __init__(self, sample_time, max_deceleration=0.0):
        self.sample_time = float(sample_time)
        self.max_deceleration = float(max_deceleration)
        self.value = 0.0
        self.ramp_from = None     # the speed the current ramp started at, None outside a ramp
        self.ramps = 0            # samples on which the bound held the speed above its target

    def deceleration(self):
        """The deceleration bound this sample, path units/s^2."""
        if self.max_deceleration > 0.0:
            return self.max_deceleration
        start = self.value if self.ramp_from is None else self.ramp_from
        return start / (DEFAULT_STOP_SAMPLES * self.sample_time)

    def next(self, target):
        """The lambda_dot for this sample: ``target`` (0 for a stale input), or the ramp's next value above it."""
        floor = stop_step(self.value, self.deceleration(), self.sample_time)
        if target >= floor:
            self.value, self.ramp_from = float(target), None
            return self.value
        if self.ramp_from is None:
            self.ramp_from = self.value
        self.ramps += 1
        self.value = floor
        return self.value

    @property
    def ramping(self):
        return self.ramp_from is not None

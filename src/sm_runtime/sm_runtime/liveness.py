"""The supervisor node's input watch, graceful stop and period check (no rclpy).

``InputWatch``: the pairs are stale when none arrived for the timeout (steady clock); the node
reacts to the transitions (real time: the path speed ramps down to 0, see ``stop_step``; lock-step:
report only).
``stop_step``: one sample of the graceful stop, the path speed decreases by at most
``max_deceleration * Ts`` per sample, never below 0; ``stop_ramp`` is the whole ramp (shutdown).
``PeriodCheck``: the median input period over a window of pair stamps against ``sample_time``.
"""

import math
from collections import deque

from .validation import Freshness

#: ``max_deceleration: 0`` means: stop from lambda_dot_d to 0 in this many samples.
DEFAULT_STOP_SAMPLES = 20
#: ``stale_timeout: 0`` means this many sample times; a set value must exceed ``MIN_STALE_SAMPLES`` samples.
DEFAULT_STALE_SAMPLES = 10
MIN_STALE_SAMPLES = 2
#: The measured input period may differ from ``sample_time`` by this fraction before it is reported.
PERIOD_TOLERANCE = 0.25
#: Pair stamps (periods + 1) the median period is taken over.
PERIOD_WINDOW = 50


def seconds_to_ns(seconds):
    return int(round(seconds * 1e9))


class InputWatch:
    def __init__(self, timeout_ns):
        self.freshness = Freshness(timeout_ns)
        self.stale = False
        self.stale_events = 0

    def arrived(self, now_ns):
        """A pair arrived; True if the inputs were stale until now (they are back)."""
        back, self.stale = self.stale, False
        self.freshness.touch(now_ns)
        return back

    def check(self, now_ns):
        """True if the inputs became stale just now (counted once per stale period)."""
        if self.stale or not self.freshness.stale(now_ns):
            return False
        self.stale = True
        self.stale_events += 1
        return True


def resolve_max_deceleration(max_deceleration, lambda_dot_d, sample_time):
    """The deceleration in use, path units/s^2: ``0`` -> lambda_dot_d / (DEFAULT_STOP_SAMPLES * Ts)."""
    if max_deceleration > 0.0:
        return float(max_deceleration)
    return lambda_dot_d / (DEFAULT_STOP_SAMPLES * sample_time)


def resolve_stale_timeout(stale_timeout, sample_time):
    """The stale timeout in use, s: ``0`` -> DEFAULT_STALE_SAMPLES * Ts; ValueError if it is not > 2 Ts."""
    if not (isinstance(stale_timeout, (int, float)) and math.isfinite(stale_timeout) and stale_timeout >= 0.0):
        raise ValueError(f'stale_timeout must be a finite number >= 0 (0: {DEFAULT_STALE_SAMPLES} x sample_time), '
                         f'got {stale_timeout!r}')
    if stale_timeout == 0.0:
        return DEFAULT_STALE_SAMPLES * sample_time
    if stale_timeout <= MIN_STALE_SAMPLES * sample_time:
        raise ValueError(f'stale_timeout must be > {MIN_STALE_SAMPLES} x sample_time = '
                         f'{MIN_STALE_SAMPLES * sample_time} s (or 0: {DEFAULT_STALE_SAMPLES} x sample_time), '
                         f'got {stale_timeout}')
    return float(stale_timeout)


def stop_step(lambda_dot, max_deceleration, sample_time):
    """One sample of the graceful stop: ``max(0, lambda_dot - max_deceleration * Ts)``."""
    return max(0.0, lambda_dot - max_deceleration * sample_time)


def stop_ramp(lambda_dot, max_deceleration, sample_time):
    """The graceful stop from ``lambda_dot``: the values of the following samples, the last one 0."""
    values = []
    while lambda_dot > 0.0:
        lambda_dot = stop_step(lambda_dot, max_deceleration, sample_time)
        values.append(lambda_dot)
    return values


def stopping_distance(lambda_dot, max_deceleration):
    """Path travelled while the ramp stops ``lambda_dot`` (continuous bound), path units."""
    return lambda_dot ** 2 / (2.0 * max_deceleration)


class PeriodCheck:
    """The median period of the pair stamps over the last ``window`` pairs, against ``sample_time``."""

    def __init__(self, sample_time_ns, window=PERIOD_WINDOW, tolerance=PERIOD_TOLERANCE):
        self.sample_time_ns = int(sample_time_ns)
        self.tolerance = float(tolerance)
        self.periods = deque(maxlen=int(window))
        self.last_ns = None
        self.median_ns = None
        self.mismatch = False

    def add(self, stamp_ns):
        """A pair's stamp; True if the median period left the tolerance band just now."""
        if self.last_ns is not None and stamp_ns > self.last_ns:
            self.periods.append(stamp_ns - self.last_ns)
        self.last_ns = stamp_ns
        if len(self.periods) < self.periods.maxlen:
            return False
        ordered = sorted(self.periods)
        self.median_ns = ordered[len(ordered) // 2]
        was, self.mismatch = self.mismatch, abs(self.median_ns - self.sample_time_ns) > self.tolerance * self.sample_time_ns
        return self.mismatch and not was

    def restart(self):
        """Forget the stamps (e.g. after a stale gap: a restarted controller's clock may differ)."""
        self.periods.clear()
        self.last_ns = None


class ConsumerHold:
    """Real time: a new *consumer* (a path_speed subscriber that publishes q_dot_d, the controller) holds f_SM at 0.

    Its side of the match may lag (e.g. after this node restarted): for ``settle_ns`` the path speed
    stays 0, then f_SM ramps from 0. Observers (subscribers that publish no q_dot_d) are not counted.
    """

    def __init__(self, settle_ns):
        self.settle_ns = int(settle_ns)
        self.consumers = 0
        self.until_ns = 0

    def update(self, now_ns, consumers):
        """``(a new consumer matched just now, the path speed is held at 0)``."""
        new = consumers > self.consumers
        if new:
            self.until_ns = now_ns + self.settle_ns
        self.consumers = consumers
        return new, now_ns < self.until_ns

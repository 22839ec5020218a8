"""The operator's speed override ``s`` (no rclpy): ``lambda_dot = f_SM * lambda_dot_d * s`` (docs/override.md).

``s`` moves toward the operator's value (or 0 while paused) by at most one bounded step per sample (a
pair answered; real time with the timer trigger, a tick):
down at ``max_deceleration``, up at ``override_acceleration`` (both path units/s^2, so the step of
``s`` is that times Ts / lambda_dot_d); it never jumps. The sliding mode (eqs. 17-22) keeps
regulating f_SM under it: the controller sees the product.

Which sample a command takes effect at: a value from ``speed_override`` (Float64) at the first answer
after it arrived; one from ``speed_override_stamped`` at the answer to the first pair stamped at or
after its stamp (:meth:`SpeedOverride.command`), so a lock-step run with the same schedule by stamp
gives the same numbers every time.
"""

import bisect

from sm_runtime.validation import check_scalar

#: ``speed_override_stamped``'s one joint (its position is s).
STAMPED_NAME = 'speed_override'


def check_override(value):
    """``None`` if ``value`` is a valid override (finite, in [0, 1]), else a :class:`Rejection`."""
    return check_scalar(value, name='speed override', low=0.0, high=1.0)


def override_step(s, target, down_step, up_step):
    """One sample of the rate limit: ``s`` moved toward ``target`` by at most ``down_step`` / ``up_step``."""
    if target < s:
        return max(target, s - down_step)
    return min(target, s + up_step)


class SpeedOverride:
    """The override factor ``s`` in [0, 1], its commanded value and the pause.

    :param s0: the factor at start (1: no override)
    """

    def __init__(self, s0=1.0):
        self.s = float(s0)
        self.commanded = float(s0)
        self.paused = False
        self.held = False        # a managed node that is not active: s goes to 0 and stays
        self.pending = []        # [(stamp_ns, value)], sorted: stamped commands for later pairs
        self.applied = 0         # commands taken into force
        self.late = 0            # stamped commands whose stamp had already been answered on arrival

    @property
    def target(self):
        """What ``s`` moves toward: 0 while paused or held, else the commanded value."""
        return 0.0 if self.paused or self.held else self.commanded

    def command(self, value, stamp_ns=None, answered_stamp_ns=None):
        """An accepted override value; ``stamp_ns``: from the answer to the first pair stamped at or after it.

        ``answered_stamp_ns``: the stamp of the last pair answered; a stamped command at or before it is late
        (counted) and takes effect at the next sample, like an unstamped one.
        """
        if stamp_ns is None or stamp_ns <= 0:
            self.pending.append((-1, float(value)))  # before every stamp: at the next sample
            self.pending.sort(key=lambda item: item[0])
            return
        if answered_stamp_ns is not None and stamp_ns <= answered_stamp_ns:
            self.late += 1
        keys = [stamp for stamp, _ in self.pending]
        self.pending.insert(bisect.bisect_right(keys, stamp_ns), (int(stamp_ns), float(value)))

    def pause(self, paused):
        self.paused = bool(paused)

    def step(self, stamp_ns, down_step, up_step):
        """The answer to the pair stamped ``stamp_ns``: commands due by then are in force, ``s`` takes one step.

        :param down_step: the largest decrease of ``s`` in this sample (max_deceleration * Ts / lambda_dot_d)
        :param up_step: the largest increase (override_acceleration * Ts / lambda_dot_d)
        :returns: the new ``s``
        """
        while self.pending and self.pending[0][0] <= stamp_ns:
            self.commanded = self.pending.pop(0)[1]
            self.applied += 1
        self.s = override_step(self.s, self.target, down_step, up_step)
        return self.s

    def key_values(self):
        """``[(key, value)]`` for /diagnostics."""
        return [('speed_override', round(self.s, 6)), ('speed_override_commanded', self.commanded),
                ('paused', self.paused), ('speed_override_applied', self.applied),
                ('speed_override_late', self.late), ('speed_override_pending', len(self.pending))]

"""The real-time simulator's tick schedule and tick record (numpy only, no rclpy).

Ticks fall on absolute steady-clock deadlines k*Ts from the start; a tick that comes late by whole
periods integrates those periods too (skipped samples) and the next deadline stays on the grid.
"""

import ctypes
import time

import numpy as np

#: prctl's option number for the timer slack (linux/prctl.h).
PR_SET_TIMERSLACK = 29


def set_timer_slack_ns(ns):
    """prctl(PR_SET_TIMERSLACK): how late the kernel may wake this thread from a sleep (Linux only; elsewhere
    nothing). ctypes, because the standard library has no prctl."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0)
    except (OSError, AttributeError):
        pass


class TickSchedule:
    """Deadlines ``start + k * period`` (integer ns).

    :param period_ns: Ts, ns (> 0)
    :param start_ns: the first deadline, steady clock ns
    """

    def __init__(self, period_ns, start_ns):
        if period_ns <= 0:
            raise ValueError(f'period_ns must be > 0, got {period_ns}')
        self.period_ns = int(period_ns)
        self.deadline_ns = int(start_ns)

    def remaining(self, now_ns):
        """ns until the next deadline (<= 0: it is due)."""
        return self.deadline_ns - now_ns

    def tick(self, now_ns):
        """Take the tick due at ``now_ns``: returns the samples it integrates (1 + whole periods overrun)
        and moves the deadline to the first grid point after ``now_ns``."""
        behind = max(0, (now_ns - self.deadline_ns) // self.period_ns)  # whole periods overrun: skipped samples
        self.deadline_ns += (behind + 1) * self.period_ns
        return 1 + behind


class RealtimeStats:
    """Real-time tick record: periods, deadline misses (the command did not answer the previous
    joint_states in time), skipped samples (whole periods the loop overran).

    Counted from the first command on; ticks after the last on-time command (the run is over) are
    left out of the summary.
    """

    def __init__(self):
        self.ticks = 0
        self.times = []     # steady ns of each counted tick
        self.missed = []    # tick index of each deadline miss
        self.skipped = []   # (tick index, samples skipped before it)
        self.last_on_time = None
        self.latency = []   # ns from a tick to the arrival of the command answering it

    def answered(self, latency_ns):
        self.latency.append(latency_ns)

    def tick(self, now, on_time, skipped, commanded):
        self.ticks += 1
        if not commanded:
            return
        i = len(self.times)
        self.times.append(now)
        if on_time:
            self.last_on_time = i
        else:
            self.missed.append(i)
        if skipped:
            self.skipped.append((i, skipped))

    def summary(self):
        end = -1 if self.last_on_time is None else self.last_on_time
        times = np.asarray(self.times[:end + 1], dtype=float) / 1e9
        periods = np.diff(times)
        out = {'ticks': int(times.size), 'deadline_misses': sum(1 for i in self.missed if i <= end),
               'skipped_samples': sum(n for i, n in self.skipped if i <= end)}
        if periods.size:
            to_unix = (time.time_ns() - time.monotonic_ns()) / 1e9  # so others can line up CPU readings
            out.update(t_first_unix=float(times[0] + to_unix), t_last_unix=float(times[-1] + to_unix),
                       rate_hz=float(periods.size / (times[-1] - times[0])),
                       period_p50_s=float(np.percentile(periods, 50)),
                       period_p99_s=float(np.percentile(periods, 99)), period_max_s=float(periods.max()))
        if self.latency:
            latency = np.asarray(self.latency, dtype=float) / 1e9
            out.update(command_latency_p50_s=float(np.percentile(latency, 50)),
                       command_latency_p99_s=float(np.percentile(latency, 99)))
        return out


"""Start a launch file's processes in a :class:`ProcessGroup` and watch them until the launch ends.

``sm_launch`` and the graph engine (``experiments.graph.run_graph``) both run through here. The
launch ends when a process marked ``on_exit: shutdown`` exits 0 (the others are then stopped, in
reverse start order: SIGINT, then SIGKILL after a timeout), when every process has exited 0, or
when the caller asks to stop. A process that exits non-zero or is killed ends it with a
:class:`LaunchError` naming the process, how it ended and the tail of its log, and how every
other one was stopped. There is no limit on the total time: a :class:`StallWatchdog` ends a launch
that has not advanced for a given time, by a measure of progress the caller chooses.
"""

import time
from dataclasses import dataclass
from typing import Optional

from .process import LaunchError, describe_exit


@dataclass
class LaunchEnd:
    """How a launch ended: ``reason`` is 'shutdown' (``by`` exited 0), 'all exited' or 'stopped'."""

    reason: str
    by: Optional[str] = None


def start_all(group, processes, echo=None, own_process_group=False):
    """Start ``processes`` (:class:`yaml_launch.ProcessDescription`) in order.

    ``echo``: a text stream for the output of those with ``output: screen`` or ``both`` (None: logs only).
    """
    for p in processes:
        group.start(p.name, p.argv, extra_env=p.env, echo=echo if p.output in ('screen', 'both') else None,
                    own_process_group=own_process_group)


#: s without progress before a watched launch is aborted, unless the caller says otherwise.
DEFAULT_STALL_TIMEOUT = 60.0


class StallWatchdog:
    """Ends a launch that has not advanced for ``stall_timeout`` s; the whole run may take any time.

    :param progress: called at most every ``interval`` s; returns where the run is now (any value
        that changes as it advances; None before its first step)
    :param what: what ``progress`` follows, for the message, e.g. 'the controller's samples in bag X'
    :param describe: turns a ``progress`` value into text for the message
    """

    def __init__(self, progress, stall_timeout, what, describe=str, interval=0.5):
        if not stall_timeout > 0:
            raise ValueError(f'stall timeout must be > 0 s, got {stall_timeout}')
        self.progress, self.stall_timeout, self.what = progress, float(stall_timeout), what
        self.describe, self.interval = describe, interval
        self.position, self.since, self.next_check = None, None, None

    def stalled(self, now):
        """None while the run advances; the reason once it has not for ``stall_timeout`` s."""
        if self.since is None:
            self.since = self.next_check = now
        if now < self.next_check:
            return None
        self.next_check = now + self.interval
        position = self.progress()
        if position != self.position:
            self.position, self.since = position, now
            return None
        if now - self.since <= self.stall_timeout:
            return None
        last = 'nothing yet' if position is None else f'last at {self.describe(position)}'
        return f'{self.what} did not advance for {self.stall_timeout:g} s ({last})'


def stopped_processes(group):
    """Names of the group's processes the kernel has stopped (SIGSTOP, a debugger): state T or t."""
    names = []
    for name, proc in group.procs.items():
        try:
            with open(f'/proc/{proc.pid}/stat') as f:
                state = f.read().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state in ('T', 't') and proc.poll() is None:
            names.append(name)
    return names


def supervise(group, processes, early_exit_fails=False, stop_requested=None,
              stop_timeout=5.0, abort_stop_timeout=3.0, report=None, poll=0.05, watchdog=None):
    """Watch the started ``processes`` until the launch ends; returns a :class:`LaunchEnd`.

    :param early_exit_fails: any exit, also with code 0, before a shutdown process ends the launch
        is a failure (the graph: every node is needed until the controller finishes)
    :param stop_requested: called while waiting; True stops everything (e.g. after Ctrl-C)
    :param stop_timeout: SIGKILL this long after SIGINT when the launch ends normally, s
    :param abort_stop_timeout: the same after a failure, s
    :param report: called with one line for each process that exits 0 without ending the launch
    :param watchdog: a :class:`StallWatchdog`: the launch fails once it reports a stall (None: no limit)
    :raises LaunchError: a process failed, or the watchdog saw no progress
    """
    order = [p.name for p in processes][::-1]     # stop: last started first
    shutdown = [p.name for p in processes if p.shutdown_on_exit]
    watched = shutdown + [p.name for p in processes if p.name not in shutdown]
    waiting_for = f'exited while waiting for {", ".join(shutdown)}' if shutdown else 'exited'
    ended = set()

    def abort(exc):
        alive = [n for n in order if group.procs[n].poll() is None]
        group.stop_all(order, timeout=abort_stop_timeout)
        stopped = ', '.join(f'{n}: {describe_exit(group.procs[n].returncode)}' for n in alive) or 'none'
        return LaunchError(f'{exc}\nstill running then, now stopped (SIGINT, then SIGKILL after '
                           f'{abort_stop_timeout:g} s): {stopped}; logs in {group.log_dir}')

    while True:
        group.note_shm()
        if stop_requested is not None and stop_requested():
            group.stop_all(order, timeout=stop_timeout)
            return LaunchEnd('stopped')
        for name in watched:
            proc = group.procs[name]
            if name in ended or proc.poll() is None:
                continue
            ended.add(name)
            if proc.returncode != 0:
                raise abort(group.failure(name, 'failed' if name in shutdown else waiting_for))
            if name in shutdown:
                group.stop_all(order, timeout=stop_timeout)
                return LaunchEnd('shutdown', name)
            if early_exit_fails:
                raise abort(group.failure(name, waiting_for))
            if report is not None:
                report(f'{name} (pid {proc.pid}) exited, {describe_exit(proc.returncode)}')
        if len(ended) == len(order):
            return LaunchEnd('all exited')
        stall = watchdog.stalled(time.monotonic()) if watchdog is not None else None
        if stall:
            held = stopped_processes(group)
            if held:
                stall += f'; stopped by a signal (SIGSTOP, a debugger): {", ".join(held)}'
            tail = group.log_tail(shutdown[0]) if shutdown else ''
            raise abort(LaunchError(f'{stall}; {shutdown[0] if shutdown else "the launch"}\'s output ends with:\n'
                                    f'{tail}'))
        time.sleep(poll)

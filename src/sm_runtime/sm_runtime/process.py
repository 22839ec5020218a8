"""How every process of the workspace starts and stops: signals, rclpy's context, exit codes.

One implementation for the nodes (``ros_io.run_node``), the recorder, the player, the viewer and
the launcher:

- :class:`StopSignals`: SIGINT and SIGTERM (and any others asked for) only set a flag the process
  polls between callbacks; rclpy's own handlers would shut the context down from another thread,
  which a running callback may meet half-way. A second signal ends the process at once.
- :func:`ros_context`: ``rclpy.init`` into a context of its own with rclpy's signal handlers off and
  the workspace's Fast DDS profile set; on the way out the caller's cleanups run, then rclpy shuts
  down under :func:`exit_if_stuck` (its shutdown rarely hangs: ~1 in 170 runs).
- :func:`own_arguments`: the command line without its ROS arguments, malformed ROS arguments
  reported as a usage error (exit 2); :func:`ros_arguments`: only those, for ``rclpy.init``.
- :func:`interruptible`: a command that starts processes of its own (``sm_paper``, ``sm_fleet``)
  takes SIGTERM as Ctrl-C, so its ``finally`` blocks stop them, and exits 130.
- :func:`error_line`: the one ``PROG: error: ...`` line of a refused input.
"""

import contextlib
import os
import signal
import sys
import threading

#: The signals a process turns into a stop request by default.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Longest wait for rclpy's shutdown (and the cleanups before it) once a process is done, s.
SHUTDOWN_TIMEOUT = 5.0
#: Exit codes: bad input (usage, parameters, a file that is not a bag) is 2, as argparse's.
EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


class StopSignals:
    """Context manager: the ``signals`` set :attr:`requested`; a second one exits at once (128 + signum)
    unless ``repeat_exits`` is False (a launcher, whose children must still be stopped, counts it).

    ``wakeup=True`` also gives :attr:`fileno`, a pipe's read end that becomes readable on each
    signal (``signal.set_wakeup_fd``), for loops that wait in ``select``.
    Outside the main thread (a test calling ``main()`` from a thread) no handler can be installed:
    the context manager then does nothing and :attr:`requested` stays empty.
    """

    def __init__(self, signals=STOP_SIGNALS, wakeup=False, repeat_exits=True):
        self.signals = tuple(signals)
        self.wakeup = wakeup
        self.repeat_exits = repeat_exits
        self.requested = []      # the signal numbers received, in order
        self.fileno = None
        self._previous = {}
        self._pipe = None
        self._old_wakeup = None

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        self._previous = {s: signal.signal(s, self._handle) for s in self.signals}
        if self.wakeup:
            self._pipe = os.pipe()
            for fd in self._pipe:
                os.set_blocking(fd, False)
            self.fileno = self._pipe[0]
            self._old_wakeup = signal.set_wakeup_fd(self._pipe[1], warn_on_full_buffer=False)
        return self

    def _handle(self, signum, _frame):
        if self.requested and self.repeat_exits:
            os._exit(128 + signum)
        self.requested.append(signum)

    def __bool__(self):
        return bool(self.requested)

    @property
    def name(self):
        """The first signal's name ('SIGINT'), or None."""
        return signal.Signals(self.requested[0]).name if self.requested else None

    def __exit__(self, *exc):
        if self._pipe is not None:
            signal.set_wakeup_fd(self._old_wakeup)
            for fd in self._pipe:
                os.close(fd)
            self._pipe = self.fileno = None
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}
        return False


@contextlib.contextmanager
def exit_if_stuck(code, timeout=SHUTDOWN_TIMEOUT):
    """Run the block; if it takes longer than ``timeout`` s, end the process with ``code()`` (or ``code``).

    For the last steps of a process whose work is done (files closed, messages flushed): what could
    hang there (rclpy's shutdown) must not keep a finished process alive.
    """
    timer = threading.Timer(timeout, lambda: os._exit(code() if callable(code) else code))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


@contextlib.contextmanager
def ros_context(prog, ros_args, cleanups=(), exit_code=lambda: EXIT_OK, timeout=SHUTDOWN_TIMEOUT):
    """``rclpy.init`` a context of its own for ``prog`` with ``ros_args``; yields the context.

    rclpy's signal handlers stay off (:class:`StopSignals` does that job) and the Fast DDS profile
    of :mod:`sm_runtime.dds_profile` is set first (the participant reads it when it is created).
    On the way out, whatever happened, each callable of ``cleanups`` (a list the caller may append
    to while the block runs) is called in reverse order, then rclpy shuts down; if that takes longer
    than ``timeout`` s the process exits with ``exit_code()``.
    Bad ROS arguments raise rclpy's RuntimeError subclasses from here, before anything is created.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .dds_profile import use_fastdds_profile
    use_fastdds_profile()
    context = rclpy.Context()
    rclpy.init(args=[prog, *ros_args], context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context
    finally:
        with exit_if_stuck(exit_code, timeout):
            for cleanup in reversed(list(cleanups)):
                cleanup()
            rclpy.try_shutdown(context=context)


def own_arguments(prog, argv, parser=None):
    """``argv`` without its ROS arguments (each ``--ros-args ... [--]`` block, :func:`ros_arguments`).

    rclpy's ``remove_ros_args`` would also drop a bare ``NAME:=VALUE`` (a deprecated remap rule to
    rcl), which a command's own options may hold (``sm_replay --remap a:=b``); it only checks the
    blocks here. Malformed ROS arguments: ``parser.error`` (exit 2) if a parser is given, else ValueError.
    """
    from rclpy.utilities import remove_ros_args
    try:
        remove_ros_args([prog, *ros_arguments(argv)])
    except RuntimeError as exc:     # rclpy's RCLInvalidROSArgsError (its class is not public)
        message = ' '.join(str(exc).split())
        if parser is not None:
            parser.error(message)
        raise ValueError(message) from None
    own, inside = [], False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif inside and arg == '--':
            inside = False
        elif not inside:
            own.append(arg)
    return own


def ros_arguments(argv):
    """The ROS arguments of ``argv``: each ``--ros-args ... [--]`` block, for ``rclpy.init``.

    rclpy has no public function for this part. Only these go to rcl: it still reads a bare
    ``old:=new`` outside them as a (deprecated) remap rule, which would take a command's own
    ``NAME:=VALUE`` options (``sm_replay --remap``) for one.
    """
    ros, inside = [], False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
            ros.append(arg)
        elif inside and arg == '--':
            inside = False
        elif inside:
            ros.append(arg)
    return ros


def _interrupt(signum, _frame):
    raise KeyboardInterrupt(signum)


def interruptible(body, message):
    """``body()`` with SIGTERM raising KeyboardInterrupt, as Ctrl-C does; returns its result, or after
    either signal prints ``message`` on stderr and returns 130 (the ``finally`` blocks of ``body`` ran)."""
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    try:
        return body()
    except KeyboardInterrupt:
        print(message, file=sys.stderr, flush=True)
        return 128 + signal.SIGINT
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


def error_line(prog, message, stream=None):
    """Print ``PROG: error: MESSAGE`` on one line (whitespace folded) to stderr."""
    text = ' '.join(str(message).split())
    print(f'{prog}: error: {text}' if prog else f'error: {text}', file=stream or sys.stderr, flush=True)

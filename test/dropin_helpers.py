"""Helpers shared by the tests that run the real ``sm_speed_supervisor`` node beside a controller of their own.

(Not a test module: pytest collects only ``test_*.py``.) Processes are started through
``sm_launch.process.ProcessGroup`` (output to ``<log_dir>/<name>.log``, stopped by PID with
SIGINT then SIGKILL), on a domain of the test's own with localhost-only discovery.
"""

import sys
import time

from sm_launch.process import ProcessGroup, graph_environment

#: Generous: on a loaded 2-core machine a Python process with rclpy takes seconds to start.
START_TIMEOUT = 60.0


def supervisor_argv(namespace=None, remaps=(), params=None, params_file=None):
    """``python -m sm_speed_supervisor.node --ros-args ...``: namespace, ``FROM:=TO`` remaps, params."""
    argv = [sys.executable, '-m', 'sm_speed_supervisor.node', '--ros-args']
    if params_file is not None:
        argv += ['--params-file', str(params_file)]
    for name, value in (params or {}).items():
        argv += ['-p', f'{name}:={value}']
    if namespace is not None:
        argv += ['-r', f'__ns:={namespace}']
    for remap in remaps:
        argv += ['-r', remap]
    return argv


def start_processes(log_dir, domain_id):
    """A :class:`ProcessGroup` for ``domain_id`` (localhost discovery), logging to ``log_dir``."""
    return ProcessGroup(str(log_dir), graph_environment(domain_id))


def spin_until(executor, condition, timeout=START_TIMEOUT, what='condition'):
    """Spin ``executor`` until ``condition()`` holds; ``TimeoutError`` naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f'{what} not reached within {timeout:.0f} s')
        executor.spin_once(timeout_sec=0.01)


def matched(publishers=(), subscriptions=()):
    """A condition: every publisher has a subscriber and every subscription a publisher (matched, not just seen)."""
    return lambda: (all(p.get_subscription_count() >= 1 for p in publishers)
                    and all(s.get_publisher_count() >= 1 for s in subscriptions))

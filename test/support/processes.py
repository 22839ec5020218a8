"""Processes of the tests: the environment of a run's domain, a logged child process, and the argv of
the processes the tests start.

Groups of graph processes go through ``sm_launch.process.ProcessGroup`` (output to
``<log_dir>/<name>.log``, stopped by PID with SIGINT then SIGKILL); :class:`Proc` is one process
whose output a test reads and to whose stdin it may write.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sm_launch.process import ProcessGroup, graph_environment
from support.waits import START_TIMEOUT

#: test/, the folder that holds the ``support`` package.
TEST_DIR = str(Path(__file__).resolve().parent.parent)


def child_env(domain):
    """This process's environment on ``domain``, localhost-only discovery, unbuffered output."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def support_env():
    """Variables that let a child run ``python -m support.<module>``: pytest.ini puts test/ on this
    process's path only, not on its children's."""
    return {'PYTHONPATH': os.pathsep.join(p for p in (TEST_DIR, os.environ.get('PYTHONPATH')) if p)}


class Proc:
    """A process of a test; stderr (and stdout) to a file, killed at teardown if still alive."""

    def __init__(self, tmp_path, name, argv, domain, stdin=None):
        self.log_path = tmp_path / f'{name}-{time.monotonic_ns()}.log'
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(argv, env=child_env(domain), stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.PIPE if stdin == 'pipe' else subprocess.DEVNULL)

    @property
    def output(self):
        return self.log_path.read_text()

    def write(self, data: bytes):
        self.proc.stdin.write(data)
        self.proc.stdin.flush()

    def wait(self, timeout=START_TIMEOUT):
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f'process did not exit within {timeout} s:\n{self.output}')

    def stop(self, sig=signal.SIGINT, timeout=20.0):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        if self.proc.stdin:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        self._log.close()


def replay_argv(*args):
    """``python -m sm_bag_transport.replay ARGS`` (``sm_replay``)."""
    return [sys.executable, '-m', 'sm_bag_transport.replay', *[str(a) for a in args]]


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

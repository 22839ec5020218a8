"""Start, watch and stop the graph's processes (our stand-in for ros2 launch, which PyPI lacks)."""

import os
import signal
import subprocess
import sys
import time


class LaunchError(RuntimeError):
    """A process of the graph failed; the message carries its name, exit code and stderr tail."""


def graph_environment(domain_id, base=None):
    """Environment for the graph's processes: localhost-only discovery on the run's own domain."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy, conflicts with the range
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def pick_domain_id():
    """The caller's ROS_DOMAIN_ID if set, else one derived from the PID (1..200), so parallel runs differ."""
    if os.environ.get('ROS_DOMAIN_ID'):
        return int(os.environ['ROS_DOMAIN_ID'])
    return 1 + os.getpid() % 200


class ProcessGroup:
    """Processes started by this run, with their output in ``log_dir/<name>.log``.

    Only the processes started here are ever signalled, by PID.
    """

    def __init__(self, log_dir, env):
        self.log_dir = log_dir
        self.env = env
        self.procs = {}
        os.makedirs(log_dir, exist_ok=True)

    def start(self, name, argv):
        log = open(os.path.join(self.log_dir, f'{name}.log'), 'wb')
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=self.env)
        log.close()
        self.procs[name] = proc
        return proc

    def log_tail(self, name, lines=15):
        try:
            with open(os.path.join(self.log_dir, f'{name}.log'), 'rb') as f:
                text = f.read().decode(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.rstrip().splitlines()[-lines:])

    def failure(self, name, what):
        proc = self.procs[name]
        return LaunchError(f'{name} (pid {proc.pid}) {what}, exit code {proc.returncode}; '
                           f'its output ends with:\n{self.log_tail(name)}')

    def wait_for(self, name, timeout, watch=()):
        """Wait for ``name`` to exit; raise LaunchError if it fails, times out, or one of ``watch`` dies first."""
        deadline = time.monotonic() + timeout
        proc = self.procs[name]
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                if proc.returncode != 0:
                    raise self.failure(name, 'failed')
                return
            for other in watch:
                if self.procs[other].poll() is not None:
                    raise self.failure(other, f'exited while waiting for {name}')
            time.sleep(0.05)
        raise LaunchError(f'{name} did not finish within {timeout:.0f} s; its output ends with:\n{self.log_tail(name)}')

    def stop(self, name, timeout=5.0):
        """SIGINT, then SIGKILL after ``timeout``; returns the exit code (negative if killed)."""
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                print(f'bringup: {name} (pid {proc.pid}) ignored SIGINT for {timeout} s: SIGKILL', file=sys.stderr)
                proc.kill()
                proc.wait()
        return proc.returncode

    def stop_all(self, order=None, timeout=5.0):
        for name in (order or list(self.procs)[::-1]):
            if name in self.procs:
                self.stop(name, timeout)

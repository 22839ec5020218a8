"""Start, watch and stop the graph's processes (our stand-in for ros2 launch, which PyPI lacks).

Every wait has a deadline; a stop is SIGINT, then SIGKILL. Fast DDS shared-memory files a dead
process leaves in /dev/shm are removed, and only those: while a child runs, the group notes the
``/dev/shm/fastrtps_*`` files it maps (segments, ``/proc/PID/maps``) or holds open (their
``_el`` lock files, ``/proc/PID/fd``); once it is dead, the noted files that no live process on
the machine maps or holds are unlinked, with the named semaphore of each port file
(``sem.fastrtps_portN_mutex``). A file another live process still uses (e.g. a port segment a
peer writes into, or the domain's discovery port) is left alone.
"""

import glob
import os
import signal
import subprocess
import sys
import threading
import time


from sm_runtime.dds_profile import fastdds_profile_path, use_fastdds_profile  # noqa: F401 (the path: docs)


#: A process that keeps working after SIGINT is killed after this many stop timeouts at the latest.
STOP_CAP = 20


def cpu_seconds(pid):
    """User + system CPU time of a process, s (None once it is gone): /proc/PID/stat."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def child_pids(pid='self'):
    """PIDs of the direct children of a process (all its threads'): /proc/PID/task/*/children."""
    pids = set()
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return pids
    for task in tasks:
        try:
            with open(f'/proc/{pid}/task/{task}/children') as f:
                pids.update(int(p) for p in f.read().split())
        except OSError:
            pass
    return pids


def cmdline(pid):
    """A process's command line, arguments joined by spaces ('' once it is gone)."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode(errors='replace')
    except OSError:
        return ''


class LaunchError(RuntimeError):
    """A process of the graph failed; the message carries its name, exit code and stderr tail."""


#: Environment variable Fast DDS (Jazzy: 2.14) reads its default XML profiles from.
FASTDDS_PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def graph_environment(domain_id, base=None):
    """Environment for the graph's processes: localhost-only discovery on the run's own domain, and
    (unless the caller has profiles of its own) Fast DDS's writer heartbeat at 50 ms
    (``sm_runtime.dds_profile``: lock-step repairs and acknowledgements are
    prompt), for every process, not only our nodes (the recorder, a player)."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy, conflicts with the range
    env.setdefault('PYTHONUNBUFFERED', '1')
    return use_fastdds_profile(env)


SHM_DIR = '/dev/shm'
SHM_PREFIX = 'fastrtps_'


def describe_exit(code):
    """'exit code 3', 'killed by SIGKILL', ... for a Popen return code."""
    if code is None:
        return 'still running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}'


def shm_files_of(pid):
    """The Fast DDS files in /dev/shm that process ``pid`` maps or holds open (empty if it is gone)."""
    found = set()
    prefix = os.path.join(SHM_DIR, SHM_PREFIX)
    try:
        with open(f'/proc/{pid}/maps') as f:
            for line in f:
                i = line.find(prefix)
                if i >= 0:
                    found.add(line[i:].split()[0])
    except OSError:
        pass
    try:
        for fd in os.listdir(f'/proc/{pid}/fd'):
            try:
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
            except OSError:
                continue
            if target.startswith(prefix):
                found.add(target.split()[0])
    except OSError:
        pass
    return found


def shm_files_in_use():
    """Fast DDS files mapped or held by any live process we can inspect."""
    used = set()
    for entry in glob.glob('/proc/[0-9]*'):
        used |= shm_files_of(os.path.basename(entry))
    return used


def _copy_output(pipe, log_path, echo, prefix):
    """Copy a child's output, line by line, to its log file and (prefixed) to ``echo``."""
    with open(log_path, 'wb') as log, pipe:
        for line in iter(pipe.readline, b''):
            log.write(line)
            log.flush()
            try:
                echo.write(prefix + line.decode(errors='replace').rstrip('\n') + '\n')
                echo.flush()
            except (OSError, ValueError):  # the terminal went away: keep the log complete
                pass


class ProcessGroup:
    """Processes started by this run, with their output in ``log_dir/<name>.log``.

    Only the processes started here are ever signalled, by PID.
    """

    def __init__(self, log_dir, env):
        self.log_dir = log_dir
        self.env = env
        self.procs = {}
        self.shm_seen = {}      # pid -> Fast DDS files it was seen using
        self.shm_kept = set()   # files of dead children that cleanup_shm left: a live process used them
        self.output_threads = {}  # name -> thread copying its output (echo)
        self._last_shm_scan = 0.0
        os.makedirs(log_dir, exist_ok=True)

    def start(self, name, argv, extra_env=None, echo=None, own_process_group=False):
        """Start ``argv`` as ``name``; its output goes to ``log_dir/<name>.log``.

        :param extra_env: variables added to the group's environment for this process
        :param echo: a text stream that also gets each output line, prefixed ``[name] ``
        :param own_process_group: put it in a process group of its own, so that a terminal's
            Ctrl-C reaches only the launcher (which then stops it once, by PID)
        """
        env = dict(self.env, **extra_env) if extra_env else self.env
        path = os.path.join(self.log_dir, f'{name}.log')
        options = dict(stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
        if own_process_group:
            options['start_new_session'] = True
        if echo is None:
            with open(path, 'wb') as log:
                proc = subprocess.Popen(argv, stdout=log, **options)
        else:
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, **options)
            thread = threading.Thread(target=_copy_output, args=(proc.stdout, path, echo, f'[{name}] '),
                                      name=f'output of {name}', daemon=True)
            thread.start()
            self.output_threads[name] = thread
        self.procs[name] = proc
        self.shm_seen[proc.pid] = set()
        return proc

    def flush_output(self, timeout=2.0):
        """Wait (up to ``timeout``) until the echoed output of exited processes is copied."""
        deadline = time.monotonic() + timeout
        for name, thread in self.output_threads.items():
            if self.procs[name].poll() is not None:
                thread.join(max(0.0, deadline - time.monotonic()))

    def note_shm(self, every=0.25):
        """Note each live child's Fast DDS files (at most every ``every`` s); wait loops call it."""
        now = time.monotonic()
        if now - self._last_shm_scan < every:
            return
        self._last_shm_scan = now
        for proc in self.procs.values():
            if proc.poll() is None:
                self.shm_seen.setdefault(proc.pid, set()).update(shm_files_of(proc.pid))

    def cleanup_shm(self):
        """Unlink the Fast DDS files of dead children that no live process uses; returns them."""
        dead = [p.pid for p in self.procs.values() if p.poll() is not None]
        candidates = set().union(*(self.shm_seen.get(pid, set()) for pid in dead)) if dead else set()
        candidates = {f for f in candidates if os.path.exists(f)}
        if not candidates:
            return []
        in_use = shm_files_in_use()
        self.shm_kept |= candidates & in_use
        removed = []
        for path in sorted(candidates - in_use):
            extra = []
            base = os.path.basename(path)
            if base.startswith(SHM_PREFIX + 'port') and not base.endswith('_el'):
                extra.append(os.path.join(SHM_DIR, f'sem.{base}_mutex'))
            for target in [path] + extra:
                try:
                    os.unlink(target)
                    removed.append(target)
                except FileNotFoundError:
                    pass
        return removed

    def watch(self, duration, names=None):
        """Sleep ``duration`` s while noting shared-memory files; returns the names that exited meanwhile."""
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.note_shm()
            time.sleep(0.05)
        return [n for n in (names or self.procs) if self.procs[n].poll() is not None]

    def log_tail(self, name, lines=15):
        try:
            with open(os.path.join(self.log_dir, f'{name}.log'), 'rb') as f:
                text = f.read().decode(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.rstrip().splitlines()[-lines:])

    def failure(self, name, what):
        proc = self.procs[name]
        return LaunchError(f'{name} (pid {proc.pid}) {what}, {describe_exit(proc.returncode)}; '
                           f'its output ends with:\n{self.log_tail(name)}')

    def wait_for(self, name, timeout=None, watch=(), watchdog=None):
        """Wait for ``name`` to exit; raise LaunchError if it fails, one of ``watch`` dies first, it has not
        exited within ``timeout`` s (None: no limit), or ``watchdog`` (a ``runner.StallWatchdog``) says the
        run stopped advancing."""
        deadline = None if timeout is None else time.monotonic() + timeout
        proc = self.procs[name]
        while deadline is None or time.monotonic() < deadline:
            self.note_shm()
            if proc.poll() is not None:
                if proc.returncode != 0:
                    raise self.failure(name, 'failed')
                return
            for other in watch:
                if self.procs[other].poll() is not None:
                    raise self.failure(other, f'exited while waiting for {name}')
            stalled = watchdog.stalled(time.monotonic()) if watchdog is not None else None
            if stalled:
                raise LaunchError(f'{stalled} while waiting for {name}; its output ends with:\n{self.log_tail(name)}')
            try:
                proc.wait(timeout=0.05)  # returns when it exits; the timeout only paces the other checks
            except subprocess.TimeoutExpired:
                pass
        raise LaunchError(f'{name} did not finish within {timeout:.0f} s; its output ends with:\n{self.log_tail(name)}')

    def stop(self, name, timeout=5.0):
        """SIGINT, then SIGKILL once it has used no CPU for ``timeout`` s; returns the exit code (negative if killed).

        A process that still works after SIGINT (a recorder writing what it received, a node flushing)
        is not killed for being slow, only for standing still; ``STOP_CAP`` timeouts bound a busy hang.
        """
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            cap = time.monotonic() + STOP_CAP * timeout
            used, since = cpu_seconds(proc.pid), time.monotonic()
            while proc.poll() is None:
                now = time.monotonic()
                if now - since >= timeout or now >= cap:
                    print(f'bringup: {name} (pid {proc.pid}) did not exit after SIGINT ({timeout} s without '
                          'progress): SIGKILL', file=sys.stderr)
                    proc.kill()
                    try:
                        proc.wait(timeout)
                    except subprocess.TimeoutExpired:  # unkillable (D state): report, never hang
                        print(f'bringup: {name} (pid {proc.pid}) survived SIGKILL for {timeout} s', file=sys.stderr)
                    break
                try:
                    proc.wait(0.1)
                except subprocess.TimeoutExpired:
                    pass
                now_used = cpu_seconds(proc.pid)
                if now_used is not None and now_used != used:
                    used, since = now_used, time.monotonic()
        return proc.returncode

    def stop_all(self, order=None, timeout=5.0):
        for name in (order or list(self.procs)[::-1]):
            if name in self.procs:
                self.stop(name, timeout)

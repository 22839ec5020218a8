"""Samples per second of the lock-step ROS 2 graph against the ceiling of a bare rclpy ring.

Shows, measured in one run on this machine:

* (a) the ceiling: a bare ring of three rclpy processes A -> B -> C -> A passing a
  sensor_msgs/JointState of 6 joints (names, positions, velocities; A builds a new one each cycle,
  B and C forward what they receive), each spun by a loop of ``EventsExecutor.spin_once(timeout_sec=..)``,
  reliable keep-last-100 QoS as the graph's streams; cycles/s over N timed cycles after a warm-up;
* (b) the lock-step graph on ``paper_case('regular', 4)``:
  - through ``graph.run_graph`` (recorder + puma_sim + kinematic_controller + sm_speed_supervisor):
    the steady state from the bag's publish times (joint_states of sample 0 to the last one; the
    recorder's receive times, as the graph records by default, or with ``--publish-time source`` the
    senders' timestamps at twice the recorder's CPU per message),
    the controller's log lines (start line to 'done': includes discovery and the start barrier),
    end to end from spawning to the bag closed (its metadata.yaml written), and run_graph() whole
    (IK, spawning, discovery, run, bag close and read-back);
  - without the recorder: the same three nodes started here with run_graph's params.yaml (start
    barrier lowered by the recorder's subscriptions), the controller run through a thin wrapper
    that notes the wall time of its first sample and of 'done' (first sample to done);
  - the batch engine (one process, no ROS) for scale;
* the CPU each process used during each timed window (read from /proc/<pid>/stat of the processes
  this script started), per sample and as a share of the machine's cores, and what the rest of the
  machine used meanwhile (/proc/stat), which tells a disturbed measurement;
* where one lock-step sample's wall time goes, from the bag's publish times (means add up to
  the period; exact with ``--publish-time source``, shifted by the recorder's lag with receive times);
* with ``--py-spy BIN`` (py-spy from a separate venv, never the workspace's): one more, untimed
  no-recorder run with each node under ``py-spy record --nonblocking``, and the share of each
  node's busy samples in publish(), the numerical cores, the executor (take/deserialize/dispatch)
  and the rest.

Every process gets this run's own ROS_DOMAIN_ID (--domain-base; by default free ones from the workspace's allocator) and
localhost-only discovery; outputs go to a temporary directory (kept with --keep DIR).
Run through the workspace environment: ``tools/run python bench/bench_graph.py [--quick]``.
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from sm_launch import domains

from ring import REFERENCE, read_marker, run_ring as run_ring_variant  # bench/ is on sys.path as a script

CONTROLLER_RESULT = 'BENCH_CONTROLLER '
NODE_NAMES = {'sm_bag_transport.record': 'sm_record', 'puma_sim.node': 'puma_sim',
              'kinematic_controller.node': 'kinematic_controller',
              'sm_speed_supervisor.node': 'sm_speed_supervisor'}
PROCESS_ORDER = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor', 'sm_record',
                 'ring-A', 'ring-B', 'ring-C')
CLK_TCK = os.sysconf('SC_CLK_TCK')


# ------------------------------------------------------------------------------------------------
# Roles run in child processes
# ------------------------------------------------------------------------------------------------

def controller_role(ros_args):
    """``kinematic_controller.node`` unchanged, plus the wall/CPU time of its first sample and of 'done'."""
    import kinematic_controller.node as node_module

    cls = node_module.KinematicControllerNode
    original_step, original_finish = cls.step, cls.finish
    marks = {}

    def step(self, stamp_ns, q, lambda_dot):
        if 't0' not in marks:
            marks['t0'], marks['cpu0'] = time.time(), time.process_time()
        return original_step(self, stamp_ns, q, lambda_dot)

    def finish(self):
        t1, cpu1 = time.time(), time.process_time()
        print(CONTROLLER_RESULT + json.dumps({'samples': self.samples, 't0': marks.get('t0'), 't1': t1,
                                              'cpu': cpu1 - marks.get('cpu0', cpu1)}), flush=True)
        return original_finish(self)

    cls.step, cls.finish = step, finish
    sys.argv = ['kinematic_controller'] + list(ros_args)
    node_module.main()


# ------------------------------------------------------------------------------------------------
# Measuring from the parent
# ------------------------------------------------------------------------------------------------

class CpuSampler(threading.Thread):
    """Polls the CPU time (utime + stime) of this process's children from /proc.

    Only reads /proc/<pid>/stat of processes whose parent is this process (the ones started here,
    directly or through run_graph); never signals anything.
    """

    def __init__(self, period=0.1, scan_period=0.5):
        super().__init__(daemon=True)
        self.period, self.scan_period = period, scan_period
        self.samples = {}     # pid -> [(wall, cpu_s)]
        self.names = {}       # pid -> name
        self.machine = []     # [(wall, busy CPU s of the whole machine)]
        self._halt = threading.Event()
        self._me = os.getpid()

    def _read(self, pid):
        try:
            with open(f'/proc/{pid}/stat') as f:
                text = f.read()
        except OSError:
            return None
        fields = text[text.rindex(')') + 2:].split()
        return int(fields[1]), (int(fields[11]) + int(fields[12])) / CLK_TCK  # ppid, utime+stime

    def _cmd_name(self, pid):
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                argv = f.read().decode(errors='replace').split('\0')
        except OSError:
            return None
        if '-m' in argv and argv.index('-m') + 1 < len(argv):
            module = argv[argv.index('-m') + 1]
            return NODE_NAMES.get(module, module)
        if '--role' in argv and argv.index('--role') + 1 < len(argv):
            role = argv[argv.index('--role') + 1]
            return 'kinematic_controller' if role == 'controller' else role
        for arg in argv[1:3]:  # a node the launch file starts: python .../lib/<pkg>/<executable> ...
            if os.path.basename(arg) in PROCESS_ORDER:
                return os.path.basename(arg)
        return os.path.basename(argv[0]) if argv and argv[0] else None

    def _scan(self):
        for entry in os.listdir('/proc'):
            if entry.isdigit() and int(entry) not in self.samples:
                got = self._read(entry)
                if got and got[0] == self._me:
                    self.samples[int(entry)] = []

    @staticmethod
    def _machine_busy():
        """CPU seconds the whole machine has been busy (all cores; /proc/stat, idle and iowait excluded)."""
        with open('/proc/stat') as f:
            fields = [int(v) for v in f.readline().split()[1:]]
        return (sum(fields[:8]) - fields[3] - fields[4]) / CLK_TCK  # user nice system idle iowait irq softirq steal

    def poll(self):
        now = time.time()
        self.machine.append((now, self._machine_busy()))
        for pid, series in self.samples.items():
            got = self._read(pid)
            if got and got[0] == self._me:
                series.append((now, got[1]))
                name = self._cmd_name(pid)
                if name:
                    self.names[pid] = name  # the last one: the bootstrapper re-executes Python

    def run(self):
        next_scan = 0.0
        while not self._halt.is_set():
            if time.monotonic() >= next_scan:
                self._scan()
                next_scan = time.monotonic() + self.scan_period
            self.poll()
            self._halt.wait(self.period)

    def stop(self):
        self._halt.set()
        self.join()

    @staticmethod
    def _at(series, t):
        """CPU seconds at wall time ``t``, linearly interpolated between polls."""
        if not series or t <= series[0][0]:
            return series[0][1] if series else 0.0
        for (ta, ca), (tb, cb) in zip(series, series[1:]):
            if ta <= t <= tb:
                return ca + (cb - ca) * (t - ta) / (tb - ta) if tb > ta else cb
        return series[-1][1]

    def cpu_between(self, t0, t1):
        """{process name: CPU seconds used between wall times t0 and t1}."""
        out = {}
        for pid, series in self.samples.items():
            if series and series[0][0] <= t1 and series[-1][0] >= t0:
                name = self.names.get(pid, str(pid))
                out[name] = out.get(name, 0.0) + self._at(series, t1) - self._at(series, t0)
        return out

    def machine_between(self, t0, t1):
        """CPU seconds the whole machine was busy between wall times t0 and t1."""
        return self._at(self.machine, t1) - self._at(self.machine, t0)


def controller_log_times(log_path):
    """Unix times of the controller's first log line and of its 'done' line (ROS log prefix)."""
    import re
    start = done = None
    samples = None
    with open(log_path, encoding='utf-8', errors='replace') as f:
        for line in f:
            m = re.match(r'\[INFO\] \[(\d+\.\d+)\] \[kinematic_controller\]: (.*)', line)
            if not m:
                continue
            if start is None:
                start = float(m.group(1))
            d = re.search(r'after (\d+) samples: done', m.group(2))
            if d:
                done, samples = float(m.group(1)), int(d.group(1))
    return start, done, samples


def bag_publish_times(bag_dir):
    """{topic: sorted publish times in s} from the bag (one publisher per topic: k-th = sample k)."""
    from mcap.reader import make_reader

    from sm_bag import mcap_files
    times = {}
    for file in mcap_files(bag_dir):
        with open(file, 'rb') as stream:
            for _schema, channel, message in make_reader(stream).iter_messages():
                times.setdefault(channel.topic, []).append(message.publish_time / 1e9)
    return {t: sorted(v) for t, v in times.items()}


def stage_breakdown(times, samples):
    """Rows (stage, mean us, median us) of where the lock-step period goes, from the bag's publish times."""
    js, des, sat = times['/joint_states'], times['/joint_speed_desired'], times['/joint_speed_saturated']
    st, ps, ee = times['/controller_state'], times.get('/path_speed'), times['/ee_pose']
    ks = range(1, samples - 1)
    period = [js[k + 1] - js[k] for k in ks]
    wait_ps = [max(0.0, ps[k - 1] - js[k]) if ps else 0.0 for k in ks]
    # The controller sends q_dot_ds first (the simulator waits for it), then q_dot_d.
    ctrl = [sat[k] - max(js[k], ps[k - 1] if ps else js[k]) for k in ks]
    sim = [js[k + 1] - sat[k] for k in ks]
    rows = [
        ('period: joint_states(k) -> joint_states(k+1)', period, True),
        ('  path_speed(k-1) published after joint_states(k): wait', wait_ps, True),
        ('  controller: its last input published -> joint_speed_saturated published', ctrl, True),
        ('  puma_sim: joint_speed_saturated -> next joint_states published', sim, True),
        ('(parallel) controller: saturated -> joint_speed_desired published', [des[k] - sat[k] for k in ks], False),
        ('(parallel) controller: saturated -> controller_state published', [st[k] - sat[k] for k in ks], False),
        ('(parallel) puma_sim: joint_states -> ee_pose published', [ee[k] - js[k] for k in ks], False),
    ]
    if ps:
        rows.append(('(parallel) supervisor: saturated -> path_speed published', [ps[k] - sat[k] for k in ks], False))
        late = sum(1 for k in ks if ps[k - 1] > js[k]) / len(ks)
    else:
        late = 0.0
    out = [(label, statistics.fmean(v) * 1e6, statistics.median(v) * 1e6) for label, v, _ in rows]
    return out, late


# ------------------------------------------------------------------------------------------------
# The measurements
# ------------------------------------------------------------------------------------------------

def run_ring(out_dir, domain_id, cycles, warmup, sampler):
    """The reference ring (message objects, EventsExecutor; ring.py), timed over ``cycles``."""
    return run_ring_variant(out_dir, domain_id, REFERENCE, cycles, warmup, sampler)


def run_graph_case(config, out_dir, domain_id, sampler, publish_time='receive'):
    from bringup_scripts.experiments.graph import run_graph
    t0 = time.perf_counter()
    t0_wall = time.time()
    trace, extra = run_graph(config, out_dir, domain_id=domain_id, publish_time=publish_time)
    wall = time.perf_counter() - t0
    # The recorder writes metadata.yaml last, when it closes the bag: spawn .. bag closed, the "end to end".
    closed = os.path.getmtime(os.path.join(extra['bag'], 'metadata.yaml')) - t0_wall
    run_dir = os.path.join(out_dir, 'runs', config.name)
    times = bag_publish_times(extra['bag'])
    samples = len(trace)
    js = times['/joint_states']
    steady0, steady1 = js[0], js[samples]  # sample 0 published .. the joint_states that ends the run
    log_start, log_done, log_samples = controller_log_times(os.path.join(run_dir, 'logs', 'kinematic_controller.log'))
    stages, late = stage_breakdown(times, samples)
    return {'samples': samples, 'wall': wall, 'closed': closed, 'publish_time': publish_time, 'steady': (steady0, steady1), 'log': (log_start, log_done),
            'log_samples': log_samples, 'stages': stages, 'late_path_speed': late,
            'cpu': sampler.cpu_between(steady0, steady1), 'machine': sampler.machine_between(steady0, steady1),
            'params': os.path.join(run_dir, 'params.yaml'),
            'finished': trace.finished}


def run_without_recorder(config, params_file, out_dir, domain_id, sampler):
    """The three nodes as run_graph starts them, minus the recorder; the controller via controller_role."""
    import yaml

    from sm_launch.process import ProcessGroup, graph_environment
    with open(params_file) as f:
        params = yaml.safe_load(f)
    barrier = []
    for entry in params['puma_sim']['ros__parameters'].get('start_barrier', []):
        topic, _, count = entry.rpartition(':')
        if int(count) > 1:  # the recorder subscribes once to every recorded topic
            barrier.append(f'{topic}:{int(count) - 1}')
    params['puma_sim']['ros__parameters']['start_barrier'] = barrier
    os.makedirs(out_dir, exist_ok=True)
    own_params = os.path.join(out_dir, 'params.yaml')
    with open(own_params, 'w') as f:
        yaml.safe_dump(params, f, sort_keys=False)
    group = ProcessGroup(os.path.join(out_dir, 'logs'), graph_environment(domain_id))
    py, ros_args = sys.executable, ['--ros-args', '--params-file', own_params]
    group.start('puma_sim', [py, '-m', 'puma_sim.node', *ros_args, '-r', 'joint_speed_command:=joint_speed_saturated'])
    if config.supervised:
        group.start('sm_speed_supervisor', [py, '-m', 'sm_speed_supervisor.node', *ros_args])
    group.start('kinematic_controller', [py, os.path.abspath(__file__), '--role', 'controller', *ros_args])
    try:
        group.wait_for('kinematic_controller', 60.0 + config.max_time / config.sample_time / 200.0,
                       watch=[n for n in group.procs if n != 'kinematic_controller'])
    finally:
        group.stop_all(['kinematic_controller', 'sm_speed_supervisor', 'puma_sim'], timeout=3.0)
    result = read_marker(os.path.join(out_dir, 'logs', 'kinematic_controller.log'), CONTROLLER_RESULT)
    if result is None or result['t0'] is None:
        raise RuntimeError(f'the controller printed no timing; see {out_dir}/logs')
    result['cpu'] = sampler.cpu_between(result['t0'], result['t1'])
    result['machine'] = sampler.machine_between(result['t0'], result['t1'])
    return result


def run_batch_case(config):
    from bringup_scripts.experiments.batch import initial_joints, run_batch
    q0 = initial_joints(config)
    t0 = time.perf_counter()
    trace = run_batch(config, q0)
    return len(trace), time.perf_counter() - t0


#: py-spy profile categories, first match wins (frames are 'function (file:line)').
PROFILE_CATEGORIES = (
    ('publish()', lambda frames: any(f.startswith('Publisher.publish ') for f in frames)),
    ('numerical cores', lambda frames: any(core in f for f in frames for core in (
        'puma_description/kinematics.py', 'puma_sim/plant.py', 'kinematic_controller/control.py',
        'kinematic_controller/path.py', 'sm_speed_supervisor/supervisor.py'))),
    ('executor: take, deserialize, dispatch (native)', lambda frames: frames[-1].startswith('spin (')),
    ('message building, node code, rest', lambda frames: True),
)


def profile_processes(run, wanted, out_dir, sampler, py_spy, categories, loop_frames, rate=200, settle=1.0):
    """Call ``run()`` with each new process named in ``wanted`` under ``py-spy record --nonblocking``.

    A process is attached ``settle`` s after it appears (after the bootstrapper's re-exec). Returns
    ``{process: {category: share, 'samples': n}}`` over the samples whose stack holds one of
    ``loop_frames`` (the steady state, not start-up or shutdown); ``categories`` are
    ``(label, match(frames))``, first match wins. Shared by bench_graph and bench_realtime.
    """
    import subprocess
    os.makedirs(out_dir, exist_ok=True)
    spies, attached, halt = [], set(), threading.Event()
    earlier = set(sampler.names)  # processes of the runs before this one

    def attach():
        first_seen = {}
        while not halt.is_set() and len(attached) < len(wanted):
            for pid, name in list(sampler.names.items()):
                if name in wanted and pid not in attached and pid not in earlier:
                    first_seen.setdefault(pid, time.monotonic())
                    if time.monotonic() - first_seen[pid] >= settle:
                        attached.add(pid)
                        out = os.path.join(out_dir, f'{name}.pyspy.txt')
                        spies.append((name, out, subprocess.Popen(
                            [py_spy, 'record', '--pid', str(pid), '--format', 'raw', '--rate', str(rate),
                             '--nonblocking', '-o', out], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)))
            halt.wait(0.05)

    watcher = threading.Thread(target=attach, daemon=True)
    watcher.start()
    try:
        run()
    finally:
        halt.set()
        watcher.join()
        for _name, _out, spy in spies:  # py-spy ends with its target; only ours, by PID
            try:
                spy.wait(10.0)
            except subprocess.TimeoutExpired:
                spy.kill()
                spy.wait()
    shares = {}
    for name, out, _spy in spies:
        counts, total = {}, 0
        try:
            lines = open(out, encoding='utf-8', errors='replace').read().splitlines()
        except OSError:
            continue
        for line in lines:
            stack, _, n = line.rpartition(' ')
            frames = stack.split(';')
            if not n.isdigit() or not any(f.startswith(loop_frames) for f in frames):
                continue
            label = next(lb for lb, match in categories if match(frames))
            counts[label] = counts.get(label, 0) + int(n)
            total += int(n)
        if total:
            shares[name] = {lb: counts.get(lb, 0) / total for lb, _ in categories}
            shares[name]['samples'] = total
    return shares


def profile_without_recorder(config, params_file, out_dir, domain_id, sampler, py_spy, rate=200):
    """The no-recorder graph once more, each node under py-spy (not timed); see :func:`profile_processes`."""
    return profile_processes(
        lambda: run_without_recorder(config, params_file, os.path.join(out_dir, 'run'), domain_id, sampler),
        {'puma_sim', 'kinematic_controller', 'sm_speed_supervisor'}, out_dir, sampler, py_spy,
        PROFILE_CATEGORIES, ('spin (',), rate=rate)


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------

from bench_core import table  # noqa: E402  (bench/ is on sys.path when run as a script)


def rate_row(label, samples, seconds, ring_rate):
    rate = samples / seconds
    return [label, f'{samples:,}', f'{seconds:.3f}', f'{rate:,.0f}', f'{rate / ring_rate:.3f}']


def cpu_row(label, run, seconds, samples, cores):
    cpu = run['cpu']
    names = [n for n in PROCESS_ORDER if n in cpu] + sorted(n for n in cpu if n not in PROCESS_ORDER)
    total = sum(cpu.values())
    parts = ', '.join(f'{n} {cpu[n] / samples * 1e6:.0f}' for n in names)
    others = max(0.0, run['machine'] - total) / seconds
    return [label, parts, f'{total / samples * 1e6:.0f}', f'{total / seconds:.2f} of {cores}', f'{others:.2f}']


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0],
                                     epilog='Prints Markdown tables; takes ~1 min (the graph run is ~25 s).')
    parser.add_argument('--quick', action='store_true', help='fewer ring cycles (2000 instead of 10000)')
    parser.add_argument('--cycles', type=int, default=None, help='timed ring cycles (default 10000, --quick 2000)')
    parser.add_argument('--warmup', type=int, default=200, help='untimed ring cycles first (default 200)')
    parser.add_argument('--domain-base', type=int, default=None,
                        help='ROS_DOMAIN_ID of the ring; the graph runs use the next two, a --py-spy run the '
                        'third (default: four free ones from sm_launch.domains)')
    parser.add_argument('--skip-no-recorder', action='store_true', help='skip the graph run without the recorder')
    parser.add_argument('--py-spy', metavar='BIN', help='also profile the no-recorder graph (an extra, untimed run) '
                        'with this py-spy executable, e.g. one installed in a separate venv under /tmp')
    parser.add_argument('--publish-time', choices=('receive', 'source'), default='receive',
                        help="the recorder's publish_time (sm_record --publish-time): receive (the graph's "
                             'default) or source (exact stage times, twice the recorder\'s CPU per message)')
    parser.add_argument('--keep', metavar='DIR', help='write outputs (logs, bag, params) here instead of a temp dir')
    parser.add_argument('--role', help=argparse.SUPPRESS)
    args, rest = parser.parse_known_args(argv)

    if args.role:  # a child process of this benchmark
        if args.role == 'controller':
            return controller_role(rest)
        parser.error(f'unknown role {args.role}')
    if rest:
        parser.error(f'unrecognized arguments: {" ".join(rest)}')

    from bringup_scripts.experiments.scenarios import paper_case
    cycles = args.cycles or (2000 if args.quick else 10000)
    if args.domain_base is None:
        args.domain_base = domains.claim(4)
    cores = os.cpu_count()
    config = paper_case('regular', 4)
    t_start = time.perf_counter()
    load = os.getloadavg()
    print(f'bench_graph: {cores} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} before the run; '
          f'ROS_DOMAIN_ID {args.domain_base}..{args.domain_base + (3 if args.py_spy else 2)}', flush=True)

    tmp = None
    if args.keep:
        out = os.path.abspath(args.keep)
        os.makedirs(out, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix='bench_graph_')
        out = tmp.name
    sampler = CpuSampler()
    sampler.start()
    try:
        ring = run_ring(os.path.join(out, 'ring'), args.domain_base, cycles, args.warmup, sampler)
        print(f'bench_graph: ring done ({ring["seconds"]:.2f} s)', flush=True)
        graph = run_graph_case(config, os.path.join(out, 'graph'), args.domain_base + 1, sampler, args.publish_time)
        print(f'bench_graph: run_graph done ({graph["wall"]:.1f} s)', flush=True)
        norec = None
        if not args.skip_no_recorder:
            norec = run_without_recorder(config, graph['params'], os.path.join(out, 'no_recorder'),
                                         args.domain_base + 2, sampler)
            print(f'bench_graph: no-recorder run done ({norec["t1"] - norec["t0"]:.1f} s)', flush=True)
        batch_samples, batch_s = run_batch_case(config)
        profile = None
        if args.py_spy:
            profile = profile_without_recorder(config, graph['params'], os.path.join(out, 'profile'),
                                               args.domain_base + 3, sampler, args.py_spy)
            print('bench_graph: profiled run done', flush=True)
    finally:
        sampler.stop()
        if tmp is not None:
            tmp.cleanup()

    ring_rate = ring['cycles'] / ring['seconds']
    steady_s = graph['steady'][1] - graph['steady'][0]
    rows = [rate_row('ring A->B->C->A, 3 rclpy processes, JointState(6), EventsExecutor (ceiling)',
                     ring['cycles'], ring['seconds'], ring_rate),
            rate_row(f'{config.name} lock-step, 4 processes with recorder (run_graph): steady state',
                     graph['samples'], steady_s, ring_rate)]
    if graph['log'][0] and graph['log'][1]:
        rows.append(rate_row('  same run, controller log: start line -> done (incl. discovery, barrier)',
                             graph['samples'], graph['log'][1] - graph['log'][0], ring_rate))
    rows.append(rate_row('  same run, end to end: spawn .. bag closed (IK, spawn, discovery, run, close)',
                         graph['samples'], graph['closed'], ring_rate))
    rows.append(rate_row('  same run, run_graph() whole (the above, then the bag read back)',
                         graph['samples'], graph['wall'], ring_rate))
    if norec:
        rows.append(rate_row(f'{config.name} lock-step, 3 processes, no recorder: first sample -> done',
                             norec['samples'], norec['t1'] - norec['t0'], ring_rate))
    rows.append(rate_row(f'{config.name} batch engine, one process, no ROS (for scale)',
                         batch_samples, batch_s, ring_rate))
    print('\n## Graph throughput (samples/s; a ring cycle counts as one sample)\n')
    print(table(['configuration', 'samples', 'seconds', 'samples/s', 'ratio to ring'], rows))

    cpu_rows = [cpu_row('ring (per cycle)', ring, ring['seconds'], ring['cycles'], cores),
                cpu_row('graph with recorder (steady state)', graph, steady_s, graph['samples'], cores)]
    if norec:
        cpu_rows.append(cpu_row('graph without recorder', norec, norec['t1'] - norec['t0'],
                                norec['samples'], cores))
    print('\n## CPU used during each timed window (from /proc, 10 ms ticks)\n')
    print(table(['configuration', 'CPU us per sample, by process', 'total us/sample', 'cores busy',
                 'other load, cores'], cpu_rows, ['<', '<', '>', '>', '>']))
    print('(other load: what the rest of the machine used meanwhile; above ~0.1 the rates above are disturbed)')

    times = 'senders\' timestamps' if graph['publish_time'] == 'source' else 'the recorder\'s receive times'
    print(f'\n## Where one lock-step sample goes (run_graph with recorder; bag publish times: {times})\n')
    print(table(['stage', 'mean us', 'median us'],
                [[label, f'{mean:.0f}', f'{med:.0f}'] for label, mean, med in graph['stages']]))
    print(f'(indented rows add up to the period in the mean; path_speed(k-1) came after joint_states(k) '
          f'in {graph["late_path_speed"] * 100:.0f} % of samples; finished: {graph["finished"]})')
    if args.py_spy:
        print('\n## py-spy, graph without recorder: share of each node\'s CPU-active samples in its spin loop\n')
        labels = [label for label, _ in PROFILE_CATEGORIES]
        prow = [[name, f"{p['samples']}"] + [f'{p[label] * 100:.0f} %' for label in labels]
                for name, p in sorted((profile or {}).items(), key=lambda kv: PROCESS_ORDER.index(kv[0]))]
        print(table(['process', 'samples'] + labels, prow))
        print('(an extra run under py-spy --nonblocking at 200 Hz; publish() includes the middleware\'s '
              'delivery to every matched reader)')
    load = os.getloadavg()
    print(f'\nbench_graph: {time.perf_counter() - t_start:.1f} s; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} after')
    return 0


if __name__ == '__main__':
    sys.exit(main())

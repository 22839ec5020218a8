"""The real-time graph at the paper's Ts = 1 ms: achieved rate, jitter, deadline misses, CPU per sample.

Runs ``paper_case('regular', 4)`` (5 s of path at Ts = 1 ms) through ``graph.run_graph(mode='realtime')``
once per configuration and prints, per run:

* from the simulator (the graph's only time master; its ``REALTIME_STATS`` line): ticks from its
  first command to its last on-time one, achieved rate, period p50/p99/max, deadline misses (ticks
  whose command did not answer the previous joint_states in time, so the plant integrated a
  stale or missing command) and skipped samples (whole periods the tick loop overran);
* the CPU each process used over those ticks (``/proc/<pid>/stat`` of the processes this script
  started, 10 ms ticks), per sample, and what the rest of the machine used meanwhile (/proc/stat):
  CPU time is far less sensitive to other load than the wall-clock figures;
* the 1-minute load average before each run (other load makes the wall-clock figures worse).

Configurations (``RealtimeOptions``): ``timer`` = controller and supervisor on their own 1/Ts
timers (``realtime_trigger: timer``) against ``event`` = they answer each message at once; ``dec10`` =
ee_pose and supervisor_state every 10th sample; with and without the recorder; ``--nice N``
and ``--fifo PRIO`` add runs with the three nodes at nice N or under SCHED_FIFO (both need root;
FIFO only without the recorder, which at normal priority may be starved before it matches). ``--py-spy BIN`` adds one untimed
run with every process under ``py-spy record --nonblocking`` and prints where each one's CPU goes.

Every run gets its own ROS_DOMAIN_ID (``--domain-base``; by default free ones from the workspace's allocator) and localhost-only
discovery. Run through the workspace environment: ``tools/run python bench/bench_realtime.py [--quick]``.
"""

import argparse
import os
import sys
import tempfile
import time

from bench_core import table  # bench/ is on sys.path when run as a script
from bench_graph import CpuSampler, profile_processes
from sm_launch import domains

PROCESSES = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor', 'sm_record')
SHORT = {'puma_sim': 'sim', 'kinematic_controller': 'ctrl', 'sm_speed_supervisor': 'sup', 'sm_record': 'rec'}


def configurations(quick, nice, fifo):
    from bringup_scripts.experiments.graph import RealtimeOptions as O
    runs = [('timer, record all', O(trigger='timer')),
            ('event, record all', O()),
            ('event dec10, record', O(decimation=10)),
            ('timer, no recorder', O(trigger='timer', record=False)),
            ('event dec10, no recorder', O(decimation=10, record=False))]
    if quick:
        runs = [runs[0], runs[2], runs[4]]
    if nice is not None:
        runs += [(f'event dec10, record, nice {nice}', O(decimation=10, nice=nice)),
                 (f'event dec10, no recorder, nice {nice}', O(decimation=10, record=False, nice=nice))]
    if fifo is not None:  # not with the recorder: at normal priority it may be starved before it matches
        runs += [(f'event dec10, no recorder, FIFO {fifo}', O(decimation=10, record=False, fifo=fifo))]
    return runs


def run_one(config, options, out_dir, domain_id, sampler):
    from bringup_scripts.experiments.graph import run_graph
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    trace, extra = run_graph(config, out_dir, mode='realtime', domain_id=domain_id, realtime=options)
    stats = extra.get('realtime') or {}
    if 't_first_unix' not in stats:
        raise RuntimeError(f'puma_sim printed no REALTIME_STATS; see {out_dir}/runs/{config.name}/logs')
    t_a, t_b = stats['t_first_unix'], stats['t_last_unix']
    lam = None
    if trace is not None:
        lam = (float(min(trace['lambda_dot'])), float(max(trace['lambda_dot'])))
    return {'stats': stats, 'load': load, 'wall': time.perf_counter() - t0, 'cpu': sampler.cpu_between(t_a, t_b),
            'machine': sampler.machine_between(t_a, t_b), 'seconds': t_b - t_a, 'lambda_dot': lam,
            'finished': None if trace is None else trace.finished}


def row(label, ts, run):
    s, cpu, n = run['stats'], run['cpu'], max(1, run['stats']['ticks'])
    parts = ' '.join(f'{SHORT[p]} {cpu[p] / n * 1e6:.0f}' for p in PROCESSES if p in cpu)
    total = sum(cpu.get(p, 0.0) for p in PROCESSES)
    other = max(0.0, run['machine'] - total) / max(run['seconds'], 1e-9)
    return [label, f'{ts * 1e3:g}', f'{run["load"]:.1f}', f'{s["ticks"]:,}', f'{s.get("rate_hz", 0):.0f}',
            f'{s.get("period_p50_s", 0) * 1e3:.2f}', f'{s.get("period_p99_s", 0) * 1e3:.2f}',
            f'{s.get("period_max_s", 0) * 1e3:.1f}',
            f'{s["deadline_misses"]:,} ({s["deadline_misses"] / n * 100:.1f} %)', f'{s["skipped_samples"]:,}',
            f'{s.get("command_latency_p50_s", 0) * 1e3:.2f}/{s.get("command_latency_p99_s", 0) * 1e3:.2f}',
            parts, f'{total / n * 1e6:.0f}', f'{other:.2f}']


#: py-spy categories, first match wins (frames are 'function (file:line)').
PROFILE_CATEGORIES = (
    ('publish()', lambda fr: any(f.startswith('publish (') and 'rclpy/publisher.py' in f for f in fr)),
    ('numerical cores', lambda fr: any(c in f for f in fr for c in (
        'puma_description/kinematics.py', 'puma_sim/plant.py', 'kinematic_controller/control.py',
        'kinematic_controller/path.py', 'sm_speed_supervisor/supervisor.py'))),
    ('message building', lambda fr: any(c in f for f in fr for c in ('joint_state (', '_msg/', '/msg/_'))),
    ('input checks', lambda fr: any('validation.py' in f for f in fr)),
    ('bag writing', lambda fr: any('bag.py' in f or '/mcap/' in f for f in fr)),
    ('executor: wait, take, deserialize (native)', lambda fr: fr[-1].startswith('spin_once (')),
    ('rest (node code, timers)', lambda fr: True),
)


def profile_run(config, options, out_dir, domain_id, sampler, py_spy, rate=250):
    """One more run with each process under py-spy; ``{process: {category: share, 'samples': n}}``."""
    from bringup_scripts.experiments.graph import run_graph
    return profile_processes(
        lambda: run_graph(config, out_dir, mode='realtime', domain_id=domain_id, realtime=options),
        set(PROCESSES), out_dir, sampler, py_spy, PROFILE_CATEGORIES,
        ('spin_once (', 'realtime_loop (', 'spin ('), rate=rate, settle=0.5)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0],
                                     epilog='Prints plain-text tables; ~25 s per run (5 runs, --quick 3).')
    parser.add_argument('--quick', action='store_true', help='three runs: timer/record, event dec10 with and '
                        'without the recorder')
    parser.add_argument('--nice', type=int, default=None, help='also run the event configurations with the three '
                        'nodes at this nice value (negative needs root)')
    parser.add_argument('--fifo', type=int, default=None, metavar='PRIO', help='also run them under SCHED_FIFO at '
                        'this priority, 1-99 (needs root; the kernel keeps 5 %% of each second for the rest)')
    parser.add_argument('--sample-time', type=float, default=None, metavar='TS',
                        help="run the case at this Ts, s, instead of the paper's 1 ms (path speed unchanged)")
    parser.add_argument('--domain-base', type=int, default=None,
                        help="first ROS_DOMAIN_ID; one per run (default: free ones from the workspace's allocator)")
    parser.add_argument('--py-spy', metavar='BIN', help='one more, untimed run (event dec10, recorder) with every '
                        'process under this py-spy executable (one from a separate venv)')
    parser.add_argument('--keep', metavar='DIR', help='write outputs (logs, bags, params) here instead of a temp dir')
    args = parser.parse_args(argv)

    from bringup_scripts.experiments.graph import RealtimeOptions
    from bringup_scripts.experiments.scenarios import paper_case
    config = paper_case('regular', 4)
    if args.sample_time:
        import dataclasses
        config = dataclasses.replace(config, sample_time=args.sample_time)
    runs = configurations(args.quick, args.nice, args.fifo)
    if args.domain_base is None:
        args.domain_base = domains.claim(len(runs) + 1)
    elif args.domain_base < 0 or args.domain_base + len(runs) > 101:
        parser.error('--domain-base must leave room for one ROS_DOMAIN_ID per run within 0..101')
    load = os.getloadavg()
    print(f'bench_realtime: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; '
          f'{config.name} at Ts = {config.sample_time * 1e3:g} ms; ROS_DOMAIN_ID {args.domain_base}..'
          f'{args.domain_base + len(runs) - (0 if args.py_spy else 1)}', flush=True)
    tmp = None
    if args.keep:
        out = os.path.abspath(args.keep)
    else:
        tmp = tempfile.TemporaryDirectory(prefix='bench_realtime_')
        out = tmp.name
    sampler = CpuSampler()
    sampler.start()
    results, profile, failed = [], None, []
    t_start = time.perf_counter()
    try:
        for i, (label, options) in enumerate(runs):
            try:
                result = run_one(config, options, os.path.join(out, f'run{i}'), args.domain_base + i, sampler)
            except Exception as exc:  # one failed run must not lose the others' figures
                print(f'bench_realtime: {label}: FAILED: {" ".join(str(exc).split())[:300]}', flush=True)
                failed.append(label)
                continue
            results.append((label, result))
            s = result['stats']
            print(f'bench_realtime: {label}: {s["ticks"]} ticks, {s["deadline_misses"]} misses '
                  f'({result["wall"]:.1f} s)', flush=True)
        if args.py_spy:
            profile = profile_run(config, RealtimeOptions(decimation=10), os.path.join(out, 'profile'),
                                  args.domain_base + len(runs), sampler, args.py_spy)
    finally:
        sampler.stop()
        if tmp is not None:
            tmp.cleanup()

    print('\n## Real-time graph, regular case 4 (simulator ticks from its first command to its last on-time one)\n')
    headers = ['configuration', 'Ts ms', 'load', 'ticks', 'rate Hz', 'p50 ms', 'p99 ms', 'max ms',
               'deadline misses', 'skipped', 'reply p50/p99 ms', 'CPU us/sample by process', 'CPU us/sample', 'other load, cores']
    print(table(headers, [row(label, config.sample_time, r) for label, r in results],
                ['<', '>', '>', '>', '>', '>', '>', '>', '>', '>', '>', '<', '>', '>']))
    print('(load: 1-min load average before the run; other load: cores the rest of the machine used meanwhile. '
          'A miss: the tick\'s command did not answer the previous joint_states, so the plant integrated a '
          'stale or missing one; skipped: whole periods the tick loop overran; reply: tick -> arrival of the '
          'command answering it, must be < Ts.)')
    for label, r in results:
        if r['lambda_dot'] is not None:
            lo, hi = r['lambda_dot']
            print(f'  {label}: recorded lambda_dot in [{lo:.4f}, {hi:.4f}] (lambda_dot_d = {config.lambda_dot}), '
                  f'finished {r["finished"]}')
    if profile is not None:
        print('\n## py-spy (event dec10, recorder): share of each process\'s CPU-active samples in its loop\n')
        labels = [lb for lb, _ in PROFILE_CATEGORIES]
        prow = [[name, f'{p["samples"]}'] + [f'{p[lb] * 100:.0f} %' for lb in labels]
                for name, p in sorted(profile.items(), key=lambda kv: PROCESSES.index(kv[0]))]
        print(table(['process', 'samples'] + labels, prow))
    load = os.getloadavg()
    print(f'\nbench_realtime: {time.perf_counter() - t_start:.1f} s; load average {load[0]:.2f} {load[1]:.2f} '
          f'{load[2]:.2f} after' + (f'; FAILED: {", ".join(failed)}' if failed else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

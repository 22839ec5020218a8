"""The lean critical path, side by side in one run: bare rings, the lock-step graph, real time at 1 and 2 ms.

Shows, measured in one run on this machine (``paper_case('regular', 4)`` for the graphs):

* bare rings of three rclpy processes A -> B -> C -> A passing a sensor_msgs/JointState of 6 joints
  where every hop decodes what it takes and sends a new message, as a node of the graph does:
  ``objects`` = rclpy message objects (``ros_io.joint_state``), ``bytes`` = raw subscriptions and
  ``publish(bytes)`` through ``joint_state_cdr`` (what ``serialized_io`` selects); each spun by
  ``EventsExecutor.spin_once(timeout)`` or ``SingleThreadedExecutor.spin_once(timeout)``;
  cycles/s and CPU per cycle per process;
* the lock-step graph through ``graph.run_graph`` with the recorder (steady state from the bag's
  publish times, the recorder's receive times, and end to end: spawn to bag closed), with ``serialized_io``
  true (the default) and false, and without the recorder (first sample to done); each as a ratio
  to the objects ring with EventsExecutor (the issue's reference) measured in the same run;
* the real-time graph (event trigger; recorder on; ee_pose and supervisor_state every 10th sample)
  at Ts = 1 ms and 2 ms: ticks, deadline misses, period p50/p99/max, reply latency, CPU per sample
  by process;
* the CPU each process used in each timed window (/proc/<pid>/stat of the processes this script
  started) and what the rest of the machine used meanwhile (other load disturbs wall-clock figures).

Every process gets this run's own ROS_DOMAIN_ID (from the workspace's allocator) and localhost-only
discovery. Run through the workspace environment: ``tools/run python bench/bench_lean.py [--quick]``.
"""

import argparse
import dataclasses
import os
import sys
import tempfile
import time

from bench_core import table  # bench/ is on sys.path when run as a script
from bench_graph import CpuSampler, run_graph_case, run_without_recorder
from ring import EXPERIMENT_RINGS, RING_VARIANTS, ring_label, run_ring
from sm_launch import domains


def run_realtime(config, options, out_dir, domain_id, sampler):
    from bench_realtime import run_one
    return run_one(config, options, out_dir, domain_id, sampler)


def cpu_text(cpu, samples, order):
    names = [n for n in order if n in cpu] + sorted(n for n in cpu if n not in order)
    return ', '.join(f'{n} {cpu[n] / samples * 1e6:.0f}' for n in names)


def other_load(run, seconds):
    return max(0.0, run['machine'] - sum(run['cpu'].values())) / max(seconds, 1e-9)


GRAPH_ORDER = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor', 'sm_record')
RING_ORDER = ('ring-A', 'ring-B', 'ring-C')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0],
                                     epilog='Prints Markdown tables; about 4 min (--quick about 2 min).')
    parser.add_argument('--quick', action='store_true', help='2000 ring cycles instead of 5000; no 2 ms run')
    parser.add_argument('--cycles', type=int, default=None, help='timed ring cycles')
    parser.add_argument('--warmup', type=int, default=200, help='untimed ring cycles first (default 200)')
    parser.add_argument('--skip', action='append', default=[], choices=('rings', 'lockstep', 'realtime'),
                        help='leave a part out (repeatable)')
    parser.add_argument('--experiments', action='store_true', help='more rings: gc.freeze(), gc.disable(), '
                        'Fast DDS on shared memory only (FASTDDS_BUILTIN_TRANSPORTS=SHM)')
    args = parser.parse_args(argv)

    from bringup_scripts.experiments.graph import RealtimeOptions
    from bringup_scripts.experiments.scenarios import paper_case
    cycles = args.cycles or (2000 if args.quick else 5000)
    config = paper_case('regular', 4)
    base = domains.claim(10)
    cores = os.cpu_count()
    load = os.getloadavg()
    print(f'bench_lean: {cores} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} before the run; '
          f'ROS_DOMAIN_ID {base}..{base + 9}', flush=True)
    t_start = time.perf_counter()
    tmp = tempfile.TemporaryDirectory(prefix='bench_lean_')
    out = tmp.name
    sampler = CpuSampler()
    sampler.start()
    rings, graphs, realtime = {}, {}, {}
    try:
        if 'rings' not in args.skip:
            for i, variant in enumerate(RING_VARIANTS + (EXPERIMENT_RINGS if args.experiments else ())):
                rings[variant] = run_ring(os.path.join(out, f'ring{i}'), base + (i % 4), variant, cycles,
                                          args.warmup, sampler)
                print(f'bench_lean: ring {ring_label(variant)}: {cycles / rings[variant]["seconds"]:,.0f} cycles/s',
                      flush=True)
        if 'lockstep' not in args.skip:
            import bringup_scripts.experiments.graph as graph_module
            original = graph_module.run_graph
            for i, serialized in enumerate((True, False)):
                graph_module.run_graph = lambda *a, serialized=serialized, **k: original(*a, serialized_io=serialized, **k)
                try:
                    graphs[serialized] = run_graph_case(config, os.path.join(out, f'graph_{serialized}'), base + 4 + i,
                                                        sampler)
                finally:
                    graph_module.run_graph = original
                print(f'bench_lean: lock-step graph, serialized_io {serialized}: {graphs[serialized]["wall"]:.1f} s',
                      flush=True)
            graphs['norec'] = run_without_recorder(config, graphs[True]['params'], os.path.join(out, 'norec'),
                                                   base + 6, sampler)
        if 'realtime' not in args.skip:
            for i, ts in enumerate((0.001,) if args.quick else (0.001, 0.002)):
                rt_config = dataclasses.replace(config, sample_time=ts)
                realtime[ts] = run_realtime(rt_config, RealtimeOptions(decimation=10), os.path.join(out, f'rt{i}'),
                                            base + 7 + i, sampler)
                print(f'bench_lean: real time at {ts * 1e3:g} ms: {realtime[ts]["stats"]["deadline_misses"]} misses',
                      flush=True)
    finally:
        sampler.stop()
        tmp.cleanup()

    reference = rings.get(RING_VARIANTS[0])
    ref_rate = reference['cycles'] / reference['seconds'] if reference else None

    def ratio(rate):
        return f'{rate / ref_rate:.2f}' if ref_rate else '-'

    if rings:
        print('\n## Bare rings, 3 processes, JointState(6), each hop decodes and sends a new message\n')
        rows = []
        for variant, r in rings.items():
            rate = r['cycles'] / r['seconds']
            rows.append([ring_label(variant), f'{r["cycles"]:,}', f'{rate:,.0f}', f'{1e6 / rate / 3:.0f}', ratio(rate),
                         cpu_text(r['cpu'], r['cycles'], RING_ORDER), f'{other_load(r, r["seconds"]):.2f}'])
        print(table(['io, executor (, gc, environment)', 'cycles', 'cycles/s', 'us per hop', 'ratio', 'CPU us/cycle by process',
                     'other load, cores'], rows, ['<', '>', '>', '>', '>', '<', '>']))
    if graphs:
        print(f'\n## Lock-step graph, {config.name} (ratio: to the objects/events ring above)\n')
        rows = []
        for serialized in (True, False):
            g = graphs.get(serialized)
            if g is None:
                continue
            steady = g['steady'][1] - g['steady'][0]
            rows.append([f'recorder, serialized_io {str(serialized).lower()}: steady state', f'{g["samples"]:,}',
                         f'{steady:.2f}', f'{g["samples"] / steady:,.0f}', ratio(g['samples'] / steady),
                         cpu_text(g['cpu'], g['samples'], GRAPH_ORDER), f'{other_load(g, steady):.2f}'])
            rows.append(['  same run, end to end (spawn .. bag closed)', f'{g["samples"]:,}',
                         f'{g["closed"]:.2f}', f'{g["samples"] / g["closed"]:,.0f}', ratio(g['samples'] / g['closed']),
                         '', ''])
        n = graphs.get('norec')
        if n:
            seconds = n['t1'] - n['t0']
            rows.append(['no recorder, serialized_io true: first sample .. done', f'{n["samples"]:,}',
                         f'{seconds:.2f}', f'{n["samples"] / seconds:,.0f}', ratio(n['samples'] / seconds),
                         cpu_text(n['cpu'], n['samples'], GRAPH_ORDER), f'{other_load(n, seconds):.2f}'])
        print(table(['configuration', 'samples', 'seconds', 'samples/s', 'ratio', 'CPU us/sample by process',
                     'other load, cores'], rows, ['<', '>', '>', '>', '>', '<', '>']))
        g = graphs.get(True)
        if g:
            print('\nWhere one lock-step sample goes (serialized_io true, recorder; bag publish times: the recorder\'s '
                  'receive times, shifted by its lag):\n')
            print(table(['stage', 'mean us', 'median us'],
                        [[label, f'{mean:.0f}', f'{med:.0f}'] for label, mean, med in g['stages']]))
    if realtime:
        print(f'\n## Real time, {config.name}, event trigger, recorder, ee_pose/supervisor_state every 10th\n')
        rows = []
        for ts, r in realtime.items():
            s, n = r['stats'], max(1, r['stats']['ticks'])
            rows.append([f'{ts * 1e3:g}', f'{s["ticks"]:,}', f'{s["deadline_misses"] / n * 100:.1f} %',
                         f'{s.get("period_p50_s", 0) * 1e3:.2f}', f'{s.get("period_p99_s", 0) * 1e3:.2f}',
                         f'{s.get("period_max_s", 0) * 1e3:.1f}',
                         f'{s.get("command_latency_p50_s", 0) * 1e3:.2f}/{s.get("command_latency_p99_s", 0) * 1e3:.2f}',
                         cpu_text(r['cpu'], n, GRAPH_ORDER), f'{sum(r["cpu"].values()) / n * 1e6:.0f}',
                         f'{other_load(r, r["seconds"]):.2f}'])
        print(table(['Ts ms', 'ticks', 'misses', 'p50 ms', 'p99 ms', 'max ms', 'reply p50/p99 ms',
                     'CPU us/sample by process', 'CPU us/sample', 'other load, cores'], rows,
                    ['>', '>', '>', '>', '>', '>', '>', '<', '>', '>']))
    load = os.getloadavg()
    print(f'\nbench_lean: {time.perf_counter() - t_start:.1f} s; load average {load[0]:.2f} {load[1]:.2f} '
          f'{load[2]:.2f} after')
    return 0


if __name__ == '__main__':
    sys.exit(main())

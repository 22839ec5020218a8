"""Run every benchmark of the workspace and print their tables.

Shows, in this order: ``bench_core.py`` (per-call cost of the numerical cores against
roboticstoolbox, and the batch engine's wall time per regular case), ``bench_graph.py`` (samples/s
of the lock-step ROS 2 graph with and without the recorder against a bare three-process rclpy ring,
CPU per process, and where one lock-step sample's time goes), ``bench_recorder.py`` (the
recorder's cost per message: writer per chunk size and flush period, the recorder process),
``bench_realtime.py`` (the real-time graph at Ts = 1 ms: rate, period p50/p99/max, deadline
misses, CPU per sample) and ``bench_optimal.py`` (the supervisor's moving time and the best
constant speeds over the minimum time T*, chattering against eq. 23) and ``bench_beyond.py``
(acceleration limits and the smooth switching law) and ``bench_lean.py`` (the lean critical path
side by side: rings on message objects and on CDR bytes, the lock-step graph with ``serialized_io``
true and false, real time at 1 and 2 ms) and ``bench_supervisor_cost.py`` (the real-time supervisor
beside a minimal controller at 250 Hz and 1 kHz against a bare rclpy node: CPU per pair, answer
latency, and a profile). Each runs in a process of
its own, one after the other, so none disturbs another's timings. About 25 min (``--quick``:
about 6 min).

Run through the workspace environment: ``tools/run python bench/run_all.py [--quick]``
(``make bench`` does this).
"""

import argparse
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
BENCHES = ('core', 'graph', 'recorder', 'realtime', 'optimal', 'beyond', 'lean', 'cost')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repetitions in every benchmark')
    parser.add_argument('--domain-base', type=int, default=None,
                        help="bench_graph's first ROS_DOMAIN_ID (it uses up to four from here; default: free ones "
                        "from the workspace's allocator)")
    parser.add_argument('--py-spy', metavar='BIN', help='passed to bench_graph: profile the graph with this py-spy')
    parser.add_argument('--only', choices=BENCHES, help='run one of them')
    args = parser.parse_args(argv)

    common = ['--quick'] if args.quick else []
    runs = []
    if args.only in (None, 'core'):
        runs.append(('bench_core.py', common))
    if args.only in (None, 'graph'):
        extra = (['--domain-base', str(args.domain_base)] if args.domain_base is not None else []) + (
            ['--py-spy', args.py_spy] if args.py_spy else [])
        runs.append(('bench_graph.py', common + extra))
    if args.only in (None, 'recorder'):
        runs.append(('bench_recorder.py', common))
    if args.only in (None, 'realtime'):
        runs.append(('bench_realtime.py', common))
    if args.only in (None, 'optimal'):
        runs.append(('bench_optimal.py', common))
    if args.only in (None, 'beyond'):
        runs.append(('bench_beyond.py', common + ['--out', os.path.join('out', 'bench')]))
    if args.only in (None, 'lean'):
        runs.append(('bench_lean.py', common))
    if args.only in (None, 'cost'):
        runs.append(('bench_supervisor_cost.py', common + ['--profile']))

    t0 = time.perf_counter()
    failed = []
    for script, script_args in runs:
        cmd = [sys.executable, os.path.join(HERE, script)] + script_args
        print(f'\n# {script} {" ".join(script_args)}\n', flush=True)
        code = subprocess.call(cmd, stdin=subprocess.DEVNULL)
        if code != 0:
            failed.append(f'{script} (exit code {code})')
    print(f'\nrun_all: {time.perf_counter() - t0:.1f} s' + (f'; FAILED: {", ".join(failed)}' if failed else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

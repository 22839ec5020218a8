"""``sm_paper``: run the paper's scenarios (§4) and compare with its Table 1.

Engines: ``graph`` (default) runs each case through the three real ROS 2 nodes in lock-step,
recorded to MCAP and analysed from the bag alone; ``batch`` runs the same cores in one loop.
"""

import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np
from sm_launch.runner import DEFAULT_STALL_TIMEOUT
from sm_runtime.process import interruptible
from sm_speed_supervisor.supervisor import SWITCHING_LAWS

from . import report
from .bag_analysis import EXIT_INCOMPLETE, describe_incomplete
from .scenarios import CASES, SCENARIOS, select
from .trace import summarize


def stop_intervals(trace, threshold=1e-3):
    """Intervals after the first motion where the supervisor held lambda (lambda_dot below
    ``threshold`` * its peak): ``[(t_start, t_end, lambda, joint_travel (n,))]``."""
    lambda_dot = trace['lambda_dot']
    moving = np.flatnonzero(lambda_dot > 0.0)
    if not moving.size:
        return []
    stopped = lambda_dot < threshold * np.max(lambda_dot)
    stopped[:moving[0]] = False
    out = []
    k, n = 0, len(stopped)
    while k < n:
        if stopped[k]:
            j = k
            while j + 1 < n and stopped[j + 1]:
                j += 1
            travel = trace['q'][j] - trace['q'][k]
            out.append((float(trace['t'][k]), float(trace['t'][j]), float(trace['lam'][k]), travel))
            k = j + 1
        else:
            k += 1
    return out


def describe_singular(traces):
    """What §4.3 describes, in numbers: where case 4 stops and what the others leave behind."""
    lines = ['Scenario 2 (wrist singularity at lambda = pi):']
    for case in sorted(traces):
        tr = traces[case]
        err = np.linalg.norm(tr['error'], axis=1)
        second_half = tr['lam'] > np.pi + 0.2
        lasting = float(np.mean(err[second_half])) if np.any(second_half) else float('nan')
        line = f'  case {case}: mean ||e|| after the singularity {lasting:.4f}, max {np.max(err):.4f}'
        if case == 4:
            long_stops = [s for s in stop_intervals(tr) if s[1] - s[0] > 0.05]
            for t0, t1, lam, travel in long_stops:
                line += (f'\n    lambda held at {lam:.4f} from t={t0:.3f} s to {t1:.3f} s; joints moved '
                         f'{np.array2string(travel, precision=2)} rad meanwhile (4th and 6th reorient)')
            if not long_stops:
                line += '\n    (no stop of lambda found)'
        lines.append(line)
    return '\n'.join(lines)


def write_report(results, traces, out_dir, plots=True, configs=None):
    """results.json, the printed tables and the figures.

    :param traces: ``{scenario: {case: Trace}}``
    :param configs: ``{scenario: {case: CaseConfig}}`` of the runs (their limits and a_f are drawn; default the paper's)
    """
    with open(os.path.join(out_dir, 'results.json'), 'w') as f:
        json.dump(results, f, indent=2)
    print(report.format_runs(results))
    partial = [f'{r["scenario"]}-{r["case"]}' for r in results if r.get('incomplete_samples', {}).get('count')]
    if partial:
        print(f'(incomplete samples in {", ".join(partial)}: its figures are over the measured samples only)')
    table = report.format_table1(results)
    if table:
        print()
        print(table)
    if 'singular' in traces:
        print()
        print(describe_singular(traces['singular']))
    if plots:
        for scenario, by_case in traces.items():
            for path in report.plot_scenario(scenario, by_case, out_dir, (configs or {}).get(scenario)):
                print(f'plot: {path}', file=sys.stderr)
    print(f'\nresults: {os.path.join(out_dir, "results.json")}')


def describe_realtime(stats, sample_time):
    """One line of the real-time simulator's figures (rate, periods, deadline misses, skipped samples)."""
    if not stats.get('ticks'):
        return 'real time: the simulator reported no commanded tick'
    ms = lambda key: f'{stats.get(key, float("nan")) * 1e3:.2f}'  # noqa: E731
    return (f'real time at Ts = {sample_time * 1e3:g} ms: {stats["ticks"]} ticks, {stats.get("rate_hz", 0):.0f} Hz, '
            f'period p50/p99/max {ms("period_p50_s")}/{ms("period_p99_s")}/{ms("period_max_s")} ms, deadline misses '
            f'{stats["deadline_misses"]} ({stats["deadline_misses"] / stats["ticks"] * 100:.1f} %), skipped samples '
            f'{stats["skipped_samples"]}')


def run_case(config, engine, out_dir, mode='lockstep', realtime=None, stall_timeout=DEFAULT_STALL_TIMEOUT):
    """One case with the chosen engine: ``(trace, extra)``."""
    if engine == 'batch':
        from .batch import run_batch
        return run_batch(config), {}
    from .graph import run_graph  # ROS only needed for this engine
    return run_graph(config, out_dir, mode=mode, realtime=realtime, stall_timeout=stall_timeout)


#: The file naming the selection whose outputs a folder holds (written before the first case runs).
RUN_FILE = 'run.json'
SELECTION_KEYS = ('scenario', 'case', 'engine', 'mode', 'qddot_max', 'switching', 'a_f', 'sigma_boundary')
#: A run.json without them ran with these (None: the case's own value).
SELECTION_DEFAULTS = {'qddot_max': None, 'switching': 'paper', 'a_f': None, 'sigma_boundary': None}


def selection_of(args):
    """What a run is: ``{'scenario', 'case', 'engine', 'mode', 'qddot_max', 'switching', 'a_f', 'sigma_boundary'}``
    as given."""
    return {key: getattr(args, key) for key in SELECTION_KEYS}


def default_out(selection):
    """``out/paper`` for everything (graph, lock-step); a folder of its own for any other selection,
    e.g. ``out/paper-regular-case4`` or ``out/paper-batch``."""
    parts = ['paper']
    if selection['scenario'] != 'all':
        parts.append(selection['scenario'])
    if selection['case'] != 'all':
        parts.append(f'case{selection["case"]}')
    if selection['engine'] != 'graph':
        parts.append(selection['engine'])
    if selection['mode'] != 'lockstep':
        parts.append(selection['mode'])
    if selection['qddot_max'] is not None:
        parts.append(f'qddot{selection["qddot_max"]:g}')
    if selection['switching'] != 'paper':
        parts.append(selection['switching'])
    if selection['a_f'] is not None:
        parts.append(f'af{selection["a_f"]:g}')
    if selection['sigma_boundary'] is not None:
        parts.append(f'delta{selection["sigma_boundary"]:g}')
    return os.path.join('out', '-'.join(parts))


def describe_selection(selection):
    return ', '.join(f'{key} {selection[key]}' for key in SELECTION_KEYS)


def run_outputs(out_dir):
    """The files and folders sm_paper writes that exist in ``out_dir``."""
    import glob
    found = [os.path.join(out_dir, name) for name in (RUN_FILE, 'results.json', 'bags', 'runs')]
    for scenario in SCENARIOS:
        found += glob.glob(os.path.join(glob.escape(out_dir), f'{scenario}-case[0-9].npz'))
        for ext in report.FORMATS:
            found += glob.glob(os.path.join(glob.escape(out_dir), f'{scenario}_*.{ext}'))
    return sorted(p for p in found if os.path.lexists(p))


def previous_selection(out_dir, selection, configs):
    """The selection whose outputs ``out_dir`` holds: its run.json, else read from results.json; None if unknown."""
    try:
        with open(os.path.join(out_dir, RUN_FILE)) as f:
            recorded = json.load(f)
        return {key: recorded.get(key, SELECTION_DEFAULTS.get(key)) for key in SELECTION_KEYS}
    except (OSError, ValueError):
        pass
    try:
        with open(os.path.join(out_dir, 'results.json')) as f:
            results = json.load(f)
        runs = {f'{r["scenario"]}-case{r["case"]}' for r in results}
        engines = {r.get('engine') for r in results}
        modes = {r.get('mode', 'lockstep') for r in results}
    except (OSError, ValueError, TypeError, KeyError):
        return None
    defaults = all(selection[key] == value for key, value in SELECTION_DEFAULTS.items())
    if runs == {c.name for c in configs} and engines == {selection['engine']} and modes == {selection['mode']} \
            and defaults:
        return dict(selection)
    return None


def prepare_out(out_dir, selection, configs, force):
    """Make ``out_dir`` ready for this run; returns an error text if it holds another run's outputs.

    The outputs of a run of the same selection (or, with ``force``, of any run) are removed first,
    so that the folder never mixes two runs; files sm_paper does not write are left alone.
    """
    import shutil
    outputs = run_outputs(out_dir)
    if outputs and not force and previous_selection(out_dir, selection, configs) != selection:
        previous = previous_selection(out_dir, selection, configs)
        what = f'another run ({describe_selection(previous)})' if previous else 'another run'
        return (f'{out_dir} holds the results of {what}; choose another --out (default for this selection: '
                f'{default_out(selection)}) or pass --force to replace them')
    for path in outputs:
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        else:
            os.unlink(path)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, RUN_FILE), 'w') as f:
        json.dump(dict(selection, runs=[c.name for c in configs]), f, indent=2)
    return None


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='sm_paper', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--engine', choices=('graph', 'batch'), default='graph',
                        help='graph: three ROS 2 processes recorded to MCAP (default); batch: the cores in one loop')
    parser.add_argument('--scenario', choices=SCENARIOS + ('all',), default='all')
    parser.add_argument('--case', choices=[str(c) for c in CASES] + ['all'], default='all')
    parser.add_argument('--out', help='output directory (results.json, plots, bags); default out/paper for '
                        'every case, a folder of its own for a subset (e.g. out/paper-regular-case4). A folder '
                        "holding another selection's results is refused; a rerun of the same selection replaces it")
    parser.add_argument('--force', action='store_true',
                        help="replace the results of another run in --out (its outputs are removed first)")
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help='graph engine only: lock-step on /clock (default, deterministic) or real time (the '
                        'simulator ticks on the wall clock)')
    parser.add_argument('--decimation', type=int, default=1, metavar='N',
                        help='realtime: publish ee_pose and supervisor_state every N-th sample only (default 1)')
    parser.add_argument('--fifo', type=int, metavar='PRIO',
                        help='realtime: run the three nodes under SCHED_FIFO at this priority (1-99, needs root)')
    parser.add_argument('--qddot-max', type=float, metavar='A',
                        help='beyond the paper: limit every joint\'s acceleration to A rad/s^2 too (the '
                        'acceleration-limited saturation stage, cases 2-4; see docs/acceleration_limits.md)')
    parser.add_argument('--switching', choices=SWITCHING_LAWS, default='paper',
                        help="case 4's switching law: 'paper' (eq. 17, default) or 'smooth' (a boundary layer "
                        'of width sigma_boundary, docs/smooth_switching.md)')
    parser.add_argument('--a-f', type=float, metavar='F',
                        help="case 4's filter bandwidth a_f of eq. (22), rad/s, instead of the paper's (a_f Ts < 1)")
    parser.add_argument('--sigma-boundary', type=float, metavar='D',
                        help="--switching smooth: the boundary layer's width, rad/s (default 0.01; the width rule "
                        'D = 3 a_f Ts q_dot_max of docs/smooth_switching.md)')
    parser.add_argument('--allow-incomplete', action='store_true',
                        help='graph engine: go on with a run whose bag misses samples (NaN there in the .npz, '
                        'counted in results.json as incomplete_samples); without it such a run stops sm_paper '
                        f'with exit status {EXIT_INCOMPLETE}')
    parser.add_argument('--stall-timeout', type=float, default=DEFAULT_STALL_TIMEOUT, metavar='S',
                        help='graph engine: abort a run whose controller has recorded no new sample for S '
                        'seconds (default %(default)g); there is no limit on the whole run\'s time')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    return parser.parse_args(argv)


def tuned(config, a_f, sigma_boundary):
    """``config`` with case 4's a_f and/or smooth-law width replaced (None: kept)."""
    changes = {}
    if a_f is not None and config.case == 4:
        changes['a_f'] = a_f
    if sigma_boundary is not None:
        changes['sigma_boundary'] = sigma_boundary
    return dataclasses.replace(config, **changes)


def option_error(args):
    """The one-line error for --a-f / --sigma-boundary, or None."""
    for flag, value in (('--a-f', args.a_f), ('--sigma-boundary', args.sigma_boundary)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            return f'{flag} must be a finite number > 0, got {value}'
    if args.sigma_boundary is not None and args.switching != 'smooth':
        return '--sigma-boundary needs --switching smooth'
    if args.a_f is not None:
        for config in select(args.scenario, args.case):
            if config.case == 4 and args.a_f * config.sample_time >= 1.0:
                return (f'--a-f {args.a_f:g}: a_f * Ts must be < 1 (Ts = {config.sample_time:g} s on '
                        f'{config.name})')
    return None


def main(argv=None):
    """sm_paper; SIGTERM is Ctrl-C: the run's processes are stopped (the bag closed) before it exits 130."""
    return interruptible(lambda: _main(argv), "sm_paper: interrupted: the run's processes were stopped")


def _main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.decimation < 1 or (args.fifo is not None and not 1 <= args.fifo <= 99):
        print('sm_paper: error: --decimation must be >= 1 and --fifo in 1..99', file=sys.stderr)
        return 2
    if not (math.isfinite(args.stall_timeout) and args.stall_timeout > 0.0):
        print(f'sm_paper: error: --stall-timeout must be a finite number > 0 s, got {args.stall_timeout}',
              file=sys.stderr)
        return 2
    if args.qddot_max is not None and not (math.isfinite(args.qddot_max) and args.qddot_max > 0.0):
        print(f'sm_paper: error: --qddot-max must be a finite number > 0 rad/s^2, got {args.qddot_max}',
              file=sys.stderr)
        return 2
    realtime = None
    if args.mode == 'realtime':
        from .graph import RealtimeOptions
        realtime = RealtimeOptions(decimation=args.decimation, fifo=args.fifo)
    problem = option_error(args)
    if problem:
        print(f'sm_paper: error: {problem}', file=sys.stderr)
        return 2
    configs = [tuned(c.with_options(args.qddot_max, args.switching), args.a_f, args.sigma_boundary)
               for c in select(args.scenario, args.case)]
    selection = selection_of(args)
    args.out = args.out or default_out(selection)
    problem = prepare_out(args.out, selection, configs, args.force)
    if problem:
        print(f'sm_paper: error: {problem}', file=sys.stderr)
        return 2
    results, traces, run_configs = [], {}, {}
    for config in configs:
        start = time.perf_counter()
        try:
            trace, extra = run_case(config, args.engine, args.out, args.mode, realtime, args.stall_timeout)
        except Exception as exc:  # report which case failed, then stop with a non-zero exit
            print(f'sm_paper: {config.name} failed: {exc}', file=sys.stderr)
            return 1
        wall = time.perf_counter() - start
        incomplete = describe_incomplete(trace)
        if incomplete and not args.allow_incomplete:
            print(f'sm_paper: error: {config.name}: {incomplete}: not in its bag {extra.get("bag")}; '
                  '--allow-incomplete goes on with NaN there (or sm_analyze --allow-incomplete BAG)', file=sys.stderr)
            return EXIT_INCOMPLETE
        if incomplete:
            print(f'sm_paper: warning: {config.name}: {incomplete}: NaN in the .npz, counted in results.json',
                  file=sys.stderr)
        summary = summarize(trace, config)
        summary.update(engine=args.engine, wall_time_s=wall, **extra)
        results.append(summary)
        traces.setdefault(config.scenario, {})[config.case] = trace
        run_configs.setdefault(config.scenario, {})[config.case] = config
        trace.save_npz(os.path.join(args.out, f'{config.name}.npz'))
        print(f'{config.name}: {len(trace)} samples in {wall:.2f} s ({args.engine})', file=sys.stderr)
        if extra.get('realtime'):
            print(f'{config.name}: {describe_realtime(extra["realtime"], config.sample_time)}', file=sys.stderr)

    write_report(results, traces, args.out, plots=not args.no_plots, configs=run_configs)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Fleet engine: up to three paper graphs (case 4) at once, in the namespaces /robot_1 ... /robot_N on one ROS domain.

``bringup_scripts/launch/fleet.launch.yaml`` describes the processes (each robot's recorder,
simulator, supervisor and controller); each robot gets its own per-run params file
(``runs/robot_<i>/params.yaml``, keyed ``/robot_<i>/<node>``, start barrier included) and its own bag
(``bags/robot_<i>``). Each simulator owns its robot's clock (``/clock`` remapped to ``<robot>/clock``),
so the robots share nothing but the domain and ``/diagnostics``: in lock-step each robot's numbers
are those of its batch run, whatever the others do, also while one of them is stopped.

The launch ends robot by robot: when a robot's controller exits 0 (the end of its path), that
robot's other processes are stopped, its recorder last; the fleet is done when every robot is.
Any other exit fails the fleet (every process is then stopped), as does a stall: no robot's bag
gained a controller sample for ``stall_timeout`` s.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np
import yaml

from sm_launch import yaml_launch
from sm_launch.domains import domain_for_run, release
from sm_launch.process import LaunchError, ProcessGroup, graph_environment
from sm_launch.runner import DEFAULT_STALL_TIMEOUT, StallWatchdog, start_all, stopped_processes
from sm_launch.yaml_launch import find_launch_file
from sm_runtime.process import interruptible

from .bag_analysis import describe_incomplete, trace_from_bag
from .graph import RECORD_DEPTH, launch_arguments, node_parameters, start_barrier
from .scenarios import SCENARIOS, paper_case

#: Robots fleet.launch.yaml can start.
MAX_ROBOTS = 3
#: Each robot's scenario unless given (case 4 of each): robot i takes the i-th.
DEFAULT_SCENARIOS = ('regular', 'singular', 'regular')


@dataclass(frozen=True)
class Robot:
    """One robot of the fleet: its namespace (``robot_<i>``), case and files."""

    name: str
    config: object      #: its CaseConfig (case 4)
    run_dir: str        #: runs/<name>: params.yaml
    bag_dir: str        #: bags/<name>

    def label(self, node):
        """The launch's process label for this robot's ``node`` (fleet.launch.yaml's exec_name)."""
        return f'{self.name}.{node}'


#: Each robot's processes, in start order (fleet.launch.yaml).
NODES = ('sm_record', 'puma_sim', 'sm_speed_supervisor', 'kinematic_controller')


def fleet_launch_file():
    """``share/bringup_scripts/launch/fleet.launch.yaml`` through the ament index."""
    return find_launch_file('bringup_scripts', 'fleet.launch.yaml')


def prepare_fleet(configs, out_dir):
    """Write each robot's params file and evaluate fleet.launch.yaml; returns ``(robots, processes)``.

    :raises ValueError: more than :data:`MAX_ROBOTS` configs, or one without the supervisor
    """
    from .batch import initial_joints
    if not 1 <= len(configs) <= MAX_ROBOTS:
        raise ValueError(f'a fleet has 1 to {MAX_ROBOTS} robots, got {len(configs)}')
    robots, arguments = [], {'robots': str(len(configs)), 'mode': 'lockstep', 'record': 'true',
                              'bag': os.path.abspath(os.path.join(out_dir, 'bags')),
                              'record_depth': str(RECORD_DEPTH)}
    for i, config in enumerate(configs, start=1):
        if not config.supervised:
            raise ValueError(f'{config.name}: every robot of a fleet runs the supervisor (case 4)')
        robot = Robot(f'robot_{i}', config, os.path.join(out_dir, 'runs', f'robot_{i}'),
                      os.path.join(out_dir, 'bags', f'robot_{i}'))
        os.makedirs(robot.run_dir, exist_ok=True)
        if os.path.exists(robot.bag_dir):
            shutil.rmtree(robot.bag_dir)
        params = node_parameters(config, initial_joints(config))
        for node_params in params.values():  # each node's writers wait for their readers, the recorder's included
            node_params['start_barrier'] = start_barrier(config)
        params_file = os.path.join(robot.run_dir, 'params.yaml')
        with open(params_file, 'w') as f:  # keyed with the namespace: a bare node key matches only '/'
            yaml.safe_dump({f'/{robot.name}/{node}': {'ros__parameters': values} for node, values in params.items()},
                           f, sort_keys=False)
        graph = launch_arguments(config, 'lockstep', params_file, robot.bag_dir, True)
        arguments.update({f'{robot.name}_scenario': config.scenario, f'{robot.name}_params_file': graph['params_file'],
                          f'{robot.name}_metadata': graph['record_metadata'],
                          'record_topics': graph['record_topics']})
        robots.append(robot)
    processes = yaml_launch.load(fleet_launch_file()).evaluate(arguments, params_dir=os.path.join(out_dir, 'runs'))
    expected = [robot.label(node) for robot in robots for node in NODES]
    if [p.name for p in processes] != expected:  # the launch file and this module must agree
        raise LaunchError(f'fleet.launch.yaml starts {[p.name for p in processes]}, expected {expected}')
    return robots, processes


def fleet_watchdog(robots, stall_timeout):
    """A watchdog on the newest controller sample in any robot's bag: a stall is no robot advancing."""
    from sm_bag import BagProgress
    progress = [BagProgress(r.bag_dir, f'/{r.name}/controller_state') for r in robots]
    return StallWatchdog(lambda: tuple(p.poll() for p in progress), stall_timeout,
                         "every robot's controller samples (<robot>/controller_state in each bag)",
                         describe=lambda stamps: ', '.join(
                             f'{r.name}: {"none" if ns is None else f"{ns / 1e9:.3f} s"}'
                             for r, ns in zip(robots, stamps)))


def supervise_fleet(group, robots, watchdog, while_running=None, poll=0.05):
    """Watch the started fleet until every robot's controller has exited 0 (see the module docstring).

    :param while_running: called with ``group`` on every poll (fault injection in tests)
    :raises LaunchError: a process failed, or the watchdog saw no progress
    """
    pending = list(robots)
    try:
        while pending:
            group.note_shm()
            if while_running is not None:
                while_running(group)
            for robot in list(pending):
                controller = robot.label('kinematic_controller')
                for label in (robot.label(node) for node in NODES):
                    proc = group.procs[label]
                    if proc.poll() is None:
                        continue
                    if label != controller:
                        raise group.failure(label, f'exited while waiting for {controller}')
                    if proc.returncode != 0:
                        raise group.failure(label, 'failed')
                    # Its publishers were flushed before it exited; the recorder is stopped last.
                    group.stop_all([robot.label(node) for node in NODES[::-1]], timeout=5.0)
                    pending.remove(robot)
                    break
            stall = watchdog.stalled(time.monotonic())
            if stall:
                held = stopped_processes(group)
                raise LaunchError(stall + (f'; stopped by a signal: {", ".join(held)}' if held else ''))
            if pending:  # returns when the first pending controller exits; poll only paces the other checks
                try:
                    group.procs[pending[0].label('kinematic_controller')].wait(timeout=poll)
                except subprocess.TimeoutExpired:
                    pass
    except LaunchError as exc:
        group.stop_all(list(group.procs)[::-1], timeout=3.0)
        raise LaunchError(f'fleet aborted: {exc}\nlogs in {group.log_dir}') from None


def run_fleet(configs, out_dir, stall_timeout=DEFAULT_STALL_TIMEOUT, domain_id=None, while_running=None):
    """Run ``configs`` (case 4 each) as robot_1 ... robot_N at once; returns ``{robot name: (robot, trace)}``.

    :param while_running: see :func:`supervise_fleet`
    """
    robots, processes = prepare_fleet(configs, out_dir)
    claimed = False
    if domain_id is None:
        domain_id, claimed = domain_for_run()
    group = ProcessGroup(os.path.join(out_dir, 'logs'), graph_environment(domain_id))
    try:
        start_all(group, processes)
        supervise_fleet(group, robots, fleet_watchdog(robots, stall_timeout), while_running)
    finally:
        group.stop_all([p.name for p in processes][::-1], timeout=3.0)
        if claimed:
            release(domain_id)
        group.cleanup_shm()
    results = {}
    for robot in robots:
        recorder = robot.label('sm_record')
        if group.procs[recorder].returncode != 0:
            raise group.failure(recorder, 'did not close the bag cleanly')
        results[robot.name] = robot, trace_from_bag(robot.bag_dir, namespace=f'/{robot.name}')
    return results


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='sm_fleet', description='Run up to three paper graphs (case 4) at once, in the namespaces /robot_1 ... '
        '/robot_N on one ROS domain, lock-step, each recorded to its own bag; compare each with its batch run.')
    parser.add_argument('--robots', type=int, default=MAX_ROBOTS, metavar='N', help=f'1 to {MAX_ROBOTS} (default %(default)s)')
    parser.add_argument('--scenario', action='append', choices=SCENARIOS, metavar='SCENARIO',
                        help=f"robot i's scenario, once per robot in order ({', '.join(SCENARIOS)}; "
                        f"default {', '.join(DEFAULT_SCENARIOS)})")
    parser.add_argument('--out', default='out/fleet', help='output directory: results.json, bags/, runs/, logs/ '
                        '(default %(default)s)')
    parser.add_argument('--force', action='store_true', help='replace the results of an earlier run in --out')
    parser.add_argument('--stall-timeout', type=float, default=DEFAULT_STALL_TIMEOUT, metavar='S',
                        help='abort once no robot has advanced for S s (default %(default)s; no limit on the total time)')
    return parser.parse_args(argv)


def main(argv=None):
    """sm_fleet; SIGTERM is Ctrl-C: the fleet's processes are stopped before it exits 130."""
    return interruptible(lambda: _main(sys.argv[1:] if argv is None else argv), "sm_fleet: interrupted: the fleet's processes were stopped")


def _main(argv):
    from .batch import run_batch
    from .trace import FIELDS, summarize
    args = parse_args(argv)
    scenarios = args.scenario or list(DEFAULT_SCENARIOS[:args.robots])
    problem = None
    if not 1 <= args.robots <= MAX_ROBOTS:
        problem = f'--robots must be 1 to {MAX_ROBOTS}, got {args.robots}'
    elif len(scenarios) != args.robots:
        problem = f'--scenario given {len(scenarios)} times for {args.robots} robots (once per robot, or not at all)'
    elif not (np.isfinite(args.stall_timeout) and args.stall_timeout > 0.0):
        problem = f'--stall-timeout must be a finite number > 0 s, got {args.stall_timeout}'
    elif os.path.exists(os.path.join(args.out, 'results.json')) and not args.force:
        problem = f'{args.out} holds the results of an earlier run (--force replaces them)'
    if problem:
        print(f'sm_fleet: error: {problem}', file=sys.stderr)
        return 2
    configs = [paper_case(scenario, 4) for scenario in scenarios]
    os.makedirs(args.out, exist_ok=True)
    try:
        runs = run_fleet(configs, args.out, args.stall_timeout)
    except LaunchError as exc:
        print(f'sm_fleet: {exc}', file=sys.stderr)
        return 1
    results = {}
    print(f'{"robot":8} {"case":18} {"samples":>8} {"completion s":>12} {"max |graph - batch|":>20}')
    for name, (robot, trace) in runs.items():
        batch = run_batch(robot.config)
        incomplete = describe_incomplete(trace)
        same_length = len(trace) == len(batch)
        difference = max(float(np.nanmax(np.abs(np.asarray(trace[f]) - np.asarray(batch[f])))) for f in FIELDS) \
            if same_length else None
        summary = summarize(trace, robot.config)
        results[name] = {'config': robot.config.to_dict(), 'bag': robot.bag_dir, 'summary': summary,
                         'batch_samples': len(batch), 'max_abs_difference_from_batch': difference,
                         'incomplete': incomplete or None}
        shown = f'{difference:.1e}' if difference is not None else f'{len(batch)} batch samples'
        completion = summary['completion_time_s']
        print(f'{name:8} {robot.config.name:18} {len(trace):8d} '
              f'{"-" if completion is None else f"{completion:.3f}":>12} {shown:>20}')
        if incomplete:
            print(f'sm_fleet: warning: {name}: {incomplete}', file=sys.stderr)
    with open(os.path.join(args.out, 'results.json'), 'w') as f:
        json.dump(results, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())

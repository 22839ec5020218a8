"""``sm_launch``: run a ROS 2 YAML launch file (``*.launch.yaml``) as ``ros2 launch`` does.

Usage::

    sm_launch PACKAGE FILE [NAME:=VALUE ...] [--show-args] [--print]
    sm_launch PATH [NAME:=VALUE ...] [--show-args] [--print]

PACKAGE FILE is found through the ament index (``share/PACKAGE/launch/FILE``, else anywhere under
``share/PACKAGE``). Executables are ``<prefix of pkg>/lib/<pkg>/<exec>``, as ``ros2 run`` finds them.
The processes run on the caller's ``ROS_DOMAIN_ID`` (else a free one from the domain allocator,
printed at start), with localhost-only discovery unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise. Output of ``output: screen``/``both`` nodes is printed with a ``[name]`` prefix; every
process's output is in ``LOG_DIR/<name>.log``.

The launch ends when a node with ``on_exit: shutdown`` exits 0, when all processes have exited 0,
or on Ctrl-C / SIGTERM; the processes still running are then stopped in reverse start order
(SIGINT, then SIGKILL after ``--sigkill-timeout`` without progress), and the exit code is 0. A process that exits
non-zero or is killed stops the launch the same way with a report (which one, how, the end of its
log, how the others were stopped) and exit code 1. A bad launch file or argument: one line
``error: ...``, exit code 2.
"""

import argparse
import os
import shlex
import sys
import time

from sm_runtime.process import StopSignals

from sm_launch.domains import DomainsExhausted, domain_for_run, release
from sm_launch.process import LaunchError, ProcessGroup, graph_environment
from sm_launch.runner import start_all, supervise
from sm_launch.yaml_launch import LaunchFileError, find_launch_file, load, parse_launch_arguments


def build_parser():
    parser = argparse.ArgumentParser(
        prog='sm_launch', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('package_or_path', metavar='PACKAGE|PATH',
                        help='package whose share/ holds FILE, or the path of a launch file')
    parser.add_argument('rest', nargs='*', metavar='FILE|NAME:=VALUE',
                        help='the launch file name (after PACKAGE), then launch arguments NAME:=VALUE')
    parser.add_argument('--show-args', '-s', action='store_true', help='list the launch arguments and exit')
    parser.add_argument('--print', '-p', action='store_true', dest='print_only',
                        help="print each process's command line and exit")
    parser.add_argument('--log-dir', metavar='DIR',
                        help='where the processes\' logs (and generated params files) go (default: '
                             '$ROS_LOG_DIR or ~/.ros/log, in sm_launch-<time>-<pid>)')
    parser.add_argument('--sigkill-timeout', type=float, default=5.0, metavar='S',
                        help='SIGKILL a process that has not exited after SIGINT and used no CPU for this long (default 5)')
    return parser


def resolve(package_or_path, rest):
    """``(launch file path, [NAME:=VALUE ...])`` from the positional words (ros2 launch's rules)."""
    if os.path.isfile(package_or_path):
        return package_or_path, rest
    if not rest or ':=' in rest[0]:
        if package_or_path.endswith(('.launch.yaml', '.launch.yml', '.yaml')):
            raise LaunchFileError(f'{package_or_path}: no such file')
        raise LaunchFileError(f"package '{package_or_path}' given without a launch file name")
    return find_launch_file(package_or_path, rest[0]), rest[1:]


def default_log_dir():
    base = os.environ.get('ROS_LOG_DIR') or os.path.join(
        os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros'), 'log')
    return os.path.join(base, f'sm_launch-{time.strftime("%Y-%m-%d-%H-%M-%S")}-{os.getpid()}')


def format_arguments(launch_file):
    """``--show-args``' listing, in ros2 launch's layout."""
    declared = launch_file.declared_arguments()
    if not declared:
        return 'No arguments.'
    lines = ["Arguments (pass arguments as '<name>:=<value>'):", '']
    for arg in declared:
        description = arg.description or 'no description given'
        if arg.choices:
            description += ('' if description.endswith('.') else '.') + f' Valid choices are: {arg.choices}'
        lines += [f"    '{arg.name}':", f'        {description}',
                  f"        (default: '{arg.default}')" if arg.default is not None else '        (required)', '']
    return '\n'.join(lines).rstrip()


def main(argv=None):
    parser = build_parser()
    args = parser.parse_intermixed_args(sys.argv[1:] if argv is None else argv)

    def error(text, code=2):
        print(f'sm_launch: error: {text}', file=sys.stderr)
        return code

    if not args.sigkill_timeout > 0:
        return error('--sigkill-timeout must be positive')
    try:
        path, words = resolve(args.package_or_path, args.rest)
        launch_file = load(path)
        if args.show_args:
            print(format_arguments(launch_file))
            return 0
        arguments = parse_launch_arguments(words)
        log_dir = os.path.abspath(args.log_dir or default_log_dir())
        processes = launch_file.evaluate(arguments, params_dir=os.path.join(log_dir, 'params'))
    except LaunchFileError as exc:
        return error(exc)
    if args.print_only:
        for p in processes:
            env = ''.join(f'{k}={shlex.quote(v)} ' for k, v in p.env.items())
            print(f'{p.name}: {env}{shlex.join(p.argv)}')
        return 0
    if not processes:
        print('sm_launch: the launch file starts no process', file=sys.stderr)
        return 0

    try:
        domain_id, claimed = domain_for_run()
    except DomainsExhausted as exc:
        return error(exc, 1)
    env = graph_environment(domain_id)
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']
    group = ProcessGroup(log_dir, env)
    with StopSignals(repeat_exits=False) as stop:
        return _run(args, processes, path, log_dir, group, domain_id, claimed, stop, error)


def _run(args, processes, path, log_dir, group, domain_id, claimed, stop, error):
    print(f'sm_launch: {os.path.basename(path)}: {len(processes)} processes on ROS domain {domain_id}; '
          f'logs in {log_dir}', file=sys.stderr, flush=True)
    code = 0
    try:
        start_all(group, processes, echo=sys.stdout, own_process_group=True)
        end = supervise(group, processes, stop_requested=lambda: bool(stop), stop_timeout=args.sigkill_timeout,
                        abort_stop_timeout=args.sigkill_timeout,
                        report=lambda line: print(f'sm_launch: {line}', file=sys.stderr, flush=True))
        how = {'shutdown': f'{end.by} exited (on_exit: shutdown); the others were stopped',
               'all exited': 'every process exited',
               'stopped': f'{stop.name or "stop"} received; every process was stopped'}
        print(f'sm_launch: {how[end.reason]}', file=sys.stderr)
    except LaunchError as exc:
        code = error(exc, 1)
    finally:
        group.stop_all(timeout=args.sigkill_timeout)
        group.flush_output()
        removed = group.cleanup_shm()
        if removed:
            print(f'sm_launch: removed {len(removed)} Fast DDS shared-memory files left by dead processes',
                  file=sys.stderr)
        if claimed:
            release(domain_id)
    return code


if __name__ == '__main__':
    sys.exit(main())

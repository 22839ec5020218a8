"""Check the launch vocabulary and the shipped launch files against ROS 2 Jazzy's real launch (a manual check).

  names --launch-git DIR --launch-ros-git DIR   every name of sm_launch.jazzy_names is
        in the Jazzy source file it cites (``@expose_action``/``@expose_substitution``, ``get_attr``),
        and every name Jazzy exposes is in the table; the git directories of ros2/launch and
        ros2/launch_ros, read at branch --ref (default jazzy). Exit 1 on a mismatch.
  substitutions   the same substitution texts performed by Jazzy's launch and by sm_launch's
        evaluator ($(if), $(equals), $(var), $(env), $(dirname), escapes); exit 1 if one differs.
  run FILE [NAME:=VALUE ...]   run FILE under Jazzy's ``launch.LaunchService`` as ``ros2 launch`` does
        (launch, launch_yaml, launch_ros importable: PYTHONPATH), on the caller's ROS_DOMAIN_ID
        or a free one of the workspace's allocator; exit code: the launch's.

docs/launch.md says how to install Jazzy's launch into a scratch directory for ``run``.
"""

import argparse
import os
import re
import signal
import subprocess
import sys

from sm_launch import domains, jazzy_names


def git_show(git_dir, ref, path):
    proc = subprocess.run(['git', '--git-dir', git_dir, 'show', f'{ref}:{path}'], capture_output=True, text=True)
    if proc.returncode != 0:
        raise LookupError(f'{path} not at {ref} in {git_dir}')
    return proc.stdout


def git_grep(git_dir, ref, pattern):
    """``{name: path}`` of every ``pattern`` match (group 1) in the tree at ``ref``."""
    proc = subprocess.run(['git', '--git-dir', git_dir, 'grep', '-E', '-o', pattern, ref],
                          capture_output=True, text=True)
    found = {}
    for line in proc.stdout.splitlines():
        _ref, path, text = line.split(':', 2)
        if '/test' not in path:
            found[re.search(pattern, text).group(1)] = path
    return found


def check_names(launch_git, launch_ros_git, ref):
    """Mismatches between jazzy_names and the sources, one line each."""
    repos = {'launch/': launch_git, 'launch_yaml/': launch_git, 'launch_ros/': launch_ros_git}
    cache = {}

    def source(path):
        if path not in cache:
            cache[path] = git_show(next(g for p, g in repos.items() if path.startswith(p)), ref, path)
        return cache[path]

    problems = []

    def expect(path, needle, what):
        try:
            if needle not in source(path):
                problems.append(f'{what}: {needle!r} not in {path}')
        except LookupError as exc:
            problems.append(f'{what}: {needle!r}: {exc}')

    subs = {**{n: s.source for n, s in jazzy_names.SUBSTITUTIONS.items()}, **jazzy_names.JAZZY_ONLY_SUBSTITUTIONS}
    tags = {**{n: t.source for n, t in jazzy_names.TAGS.items()}, **jazzy_names.JAZZY_ONLY_TAGS}
    for name, path in subs.items():
        expect(path, f"@expose_substitution('{name}')", 'substitution')
    for name, path in tags.items():
        expect(path, f"@expose_action('{name}')", 'tag')
    entities = {**jazzy_names.TAGS, **jazzy_names.SUB_ENTITIES,
                'launch': jazzy_names.ROOT, 'param (from)': jazzy_names.PARAM_FILE,
                'param (name)': jazzy_names.PARAM_VALUE}
    for tag, names in entities.items():
        for attribute, path in {**names.attributes, **names.jazzy_only}.items():
            needle = f"'{attribute}'" if attribute == 'children' else f"get_attr('{attribute}'"
            expect(path, needle, f'{tag} attribute')
    exposed = ((r"@expose_substitution\('([^']+)'\)", subs, 'substitution'),
               (r"@expose_action\('([^']+)'\)", tags, 'tag'))
    for pattern, known, kind in exposed:
        for git in (launch_git, launch_ros_git):
            for name, path in sorted(git_grep(git, ref, pattern).items()):
                if name not in known:
                    problems.append(f"{kind} '{name}' ({path}) is missing from jazzy_names")
    for repo, git in (('ros2/launch', launch_git), ('ros2/launch_ros', launch_ros_git)):
        package = repo.split('/')[1]
        version = re.search(r'<version>([^<]+)</version>', git_show(git, ref, f'{package}/package.xml')).group(1)
        if version != jazzy_names.JAZZY_RELEASES[repo]:
            problems.append(f'{repo} at {ref} is {version}, jazzy_names cites {jazzy_names.JAZZY_RELEASES[repo]}')
    return problems


#: Texts whose values must be the same under both launchers (launch configuration s = 'false', file /d/f).
SUBSTITUTION_TEXTS = [
    '$(if true a b)', '$(if 0 a b)', '$(if False a)', '$(if 1 a)', '$(if yes a b)', '$(if $(var s) topic constant)',
    '$(equals 1 true)', '$(equals 2.0 2)', '$(equals a b)', '$(equals $(var s) false)', '$(var s)', '$(var nope d)',
    "$(env NOPE_UNSET 'x y')", '$(env HOME)', 'a\\$(b)', '$(dirname)']


def compare_substitutions():
    """``[(text, Jazzy's value, sm_launch's value)]`` for :data:`SUBSTITUTION_TEXTS`."""
    from launch import LaunchContext
    from launch.frontend import Parser
    from launch.utilities import perform_substitutions

    # the launcher's own evaluator, so that the comparison is of the code sm_launch runs
    from sm_launch.evaluate import Evaluation
    from sm_launch.yaml_launch import LaunchFile, parse_substitutions

    context = LaunchContext()
    context.launch_configurations['s'] = 'false'
    context.extend_locals({'current_launch_file_directory': '/d'})
    ours = Evaluation(LaunchFile('/d/f.launch.yaml', []), os.environ, None, None, None)
    return [(text, perform_substitutions(context, Parser().parse_substitution(text)),
             ours.sub(parse_substitutions(text), {'s': 'false'})) for text in SUBSTITUTION_TEXTS]


def run_launch(path, arguments):
    """``ros2 launch``'s own steps (ros2launch.api.launch_a_launch_file) with Jazzy's launch."""
    import launch
    from launch.launch_description_sources import AnyLaunchDescriptionSource

    domain_id, _claimed = domains.domain_for_run()  # held until this process ends
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    # Ctrl-C as in a terminal, also when started in the background (where SIGINT is ignored and
    # the processes launch starts would inherit that)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    service = launch.LaunchService(argv=arguments)
    pairs = [tuple(a.split(':=', 1)) for a in arguments]
    service.include_launch_description(launch.LaunchDescription([launch.actions.IncludeLaunchDescription(
        AnyLaunchDescriptionSource(os.path.abspath(path)), launch_arguments=pairs)]))
    print(f'jazzy_launch_check: launch {launch.__file__}, ROS_DOMAIN_ID={domain_id}', file=sys.stderr)
    return service.run()


def main(argv=None):
    parser = argparse.ArgumentParser(prog='jazzy_launch_check', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest='verb', required=True)
    names = verbs.add_parser('names', help='compare jazzy_names with the Jazzy sources')
    names.add_argument('--launch-git', required=True, metavar='DIR', help='git directory of ros2/launch')
    names.add_argument('--launch-ros-git', required=True, metavar='DIR', help='git directory of ros2/launch_ros')
    names.add_argument('--ref', default='jazzy', help='branch or commit to read (default jazzy)')
    verbs.add_parser('substitutions', help="perform the same substitutions with Jazzy's launch and sm_launch's")
    run = verbs.add_parser('run', help='run a launch file under Jazzy\'s launch')
    run.add_argument('file', help='the launch file')
    run.add_argument('arguments', nargs='*', metavar='NAME:=VALUE')
    args = parser.parse_args(argv)
    if args.verb == 'names':
        for git in (args.launch_git, args.launch_ros_git):
            if not os.path.isdir(git):
                parser.error(f'{git}: not a directory')
        try:
            problems = check_names(args.launch_git, args.launch_ros_git, args.ref)
        except LookupError as exc:
            parser.error(str(exc))
        for line in problems:
            print(line)
        print(f'{len(problems)} mismatch(es) between jazzy_names and {args.ref}')
        return 1 if problems else 0
    try:
        from launch import LaunchService  # noqa: F401 (src/<pkg>/launch/ folders read as a namespace "launch")
    except ImportError:
        parser.error("Jazzy's launch is not importable: put its install directory on PYTHONPATH")
    if args.verb == 'substitutions':
        rows = compare_substitutions()
        for text, jazzy, ours in rows:
            print(f'{text!r:36} jazzy {jazzy!r:12} sm_launch {ours!r:12} {"same" if jazzy == ours else "DIFFERENT"}')
        print(f'{sum(j == o for _t, j, o in rows)}/{len(rows)} the same')
        return 0 if all(j == o for _t, j, o in rows) else 1
    if not os.path.isfile(args.file):
        parser.error(f'{args.file}: no such file')
    if any(':=' not in a for a in args.arguments):
        parser.error('launch arguments are NAME:=VALUE')
    return run_launch(args.file, args.arguments)


if __name__ == '__main__':
    sys.exit(main())

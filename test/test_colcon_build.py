"""``colcon build`` of the workspace: the ``ros2 run`` layout, and ``install/setup.bash`` that finds it.

After sourcing ``install/setup.bash`` (colcon-bash), every executable of every package is looked up
through the ament index as ``ros2 run`` does (``get_package_prefix(pkg)/lib/pkg/exe``) and run
with ``--help``. colcon's setup.bash puts only the workspace's install prefixes on
``AMENT_PREFIX_PATH``, not the venv that holds the message packages of the PyPI wheels; the bag
library adds the interpreter's prefix itself (``sm_bag.ament``), checked here from
the same shell.
"""

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))


def console_scripts(pkg):
    """Executable names of ``pkg`` from the ``console_scripts`` of its setup.py."""
    tree = ast.parse((SRC / pkg / 'setup.py').read_text(encoding='utf-8'))
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'setup')
    entry_points = next(ast.literal_eval(kw.value) for kw in call.keywords if kw.arg == 'entry_points')
    return [spec.split('=')[0].strip() for spec in entry_points.get('console_scripts', [])]


EXECUTABLES = {pkg: console_scripts(pkg) for pkg in PACKAGES}


def test_every_executable_is_known():
    assert sorted(exe for exes in EXECUTABLES.values() for exe in exes) == sorted([
        'puma_sim', 'kinematic_controller', 'sm_speed_supervisor', 'sm_speed_supervisor_managed',
        'sm_paper', 'sm_fleet', 'sm_record', 'sm_replay', 'sm_bag_recover', 'sm_info', 'sm_analyze', 'sm_view',
        'sm_launch'])


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """The install base of one ``colcon build`` of src/ (build, install, log in a temp dir)."""
    colcon = shutil.which('colcon')
    assert colcon, 'colcon is installed by tools/bootstrap.sh (requirements/dev.txt)'
    base = tmp_path_factory.mktemp('colcon')
    proc = subprocess.run(
        [colcon, '--log-base', str(base / 'log'), 'build', '--base-paths', str(SRC),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install'),
         '--event-handlers', 'console_direct-'],
        cwd=base, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return base / 'install'


@pytest.mark.slow   # the install fixture builds the workspace with colcon
def test_colcon_build_installs_ros2_run_layout(install):
    for pkg, exes in EXECUTABLES.items():
        for exe in exes:
            path = install / pkg / 'lib' / pkg / exe
            assert path.is_file() and os.access(path, os.X_OK), f'{path} missing'
        assert (install / pkg / 'share' / pkg / 'package.xml').is_file()
        assert (install / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).is_file()
    for pkg in ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor'):
        configs = sorted(p.name for p in (install / pkg / 'share' / pkg / 'config').iterdir())
        assert configs == ['regular.yaml', 'singular.yaml']
    assert (install / 'bringup_scripts' / 'share' / 'bringup_scripts' / 'launch' / 'paper.launch.yaml').is_file()
    assert (install / 'bringup_scripts' / 'share' / 'bringup_scripts' / 'config' / 'no_overrides.yaml').is_file()
    assert (install / 'sm_speed_supervisor' / 'share' / 'sm_speed_supervisor' / 'launch' /
            'supervisor.launch.yaml').is_file()
    urdf = install / 'puma_description' / 'share' / 'puma_description' / 'urdf' / 'puma560.urdf'
    assert urdf.is_file()
    site = next((install / 'puma_description' / 'lib').glob('python3*/site-packages'))
    found = subprocess.run([sys.executable, '-c', 'import puma_description; print(puma_description.urdf_path())'],
                           env={**os.environ, 'PYTHONPATH': str(site)}, capture_output=True, text=True, timeout=60)
    assert found.stdout.strip() == str(urdf), found.stderr


def _clean_environment():
    """This environment without the workspace's: no AMENT_PREFIX_PATH, no venv on PATH or PYTHONPATH."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'VIRTUAL_ENV', 'COLCON_PREFIX_PATH')}
    venv_bin = str(Path(sys.prefix) / 'bin')
    env['PATH'] = os.pathsep.join(p for p in env.get('PATH', '').split(os.pathsep) if p != venv_bin)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


#: Runs in the sourced shell: prints the executable ``ros2 run PKG EXE`` would start.
_ROS2_RUN_LOOKUP = '''
import os, sys
from ament_index_python.packages import get_package_prefix
pkg, exe = sys.argv[1:]
path = os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)
assert os.path.isfile(path) and os.access(path, os.X_OK), path
print(path)
'''


@pytest.mark.slow   # the install fixture builds the workspace with colcon
def test_setup_bash_finds_every_executable_through_the_ament_index(install):
    script = ['set -e', f'source {install}/setup.bash']
    for pkg, exes in EXECUTABLES.items():
        for exe in exes:
            script += [f'path=$("{sys.executable}" -c "$LOOKUP" {pkg} {exe})',
                       'echo "found $path"',
                       '"$path" --help > /dev/null',
                       f'echo "ok {pkg} {exe}"']
    env = dict(_clean_environment(), LOOKUP=_ROS2_RUN_LOOKUP)
    proc = subprocess.run(['bash', '-c', '\n'.join(script)], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    found = [line.split()[1:] for line in proc.stdout.splitlines() if line.startswith('ok ')]
    assert found == [[pkg, exe] for pkg, exes in EXECUTABLES.items() for exe in exes]
    for line in proc.stdout.splitlines():
        if line.startswith('found '):
            assert line.split()[1].startswith(str(install) + '/'), line   # the install tree, not .venv


_DEFINITION_CHECK = '''
import json, os
import ament_index_python.packages as index
import bringup_scripts
import sm_bag as bag
before = os.environ['AMENT_PREFIX_PATH']
try:
    index.get_package_prefix('sensor_msgs')
    plain = 'found'
except index.PackageNotFoundError:
    plain = 'not found'
text = bag.message_definition('sensor_msgs/msg/JointState')
print(json.dumps({'before': before, 'plain': plain, 'module': bringup_scripts.__file__,
                  'header': 'MSG: std_msgs/Header' in text, 'prefix': index.get_package_prefix('sensor_msgs')}))
'''


@pytest.mark.slow   # the install fixture builds the workspace with colcon
def test_setup_bash_shell_finds_message_definitions_for_the_bag_library(install):
    """colcon's AMENT_PREFIX_PATH lacks the venv; the bag library completes it with sys.prefix."""
    script = f'source {install}/setup.bash && "{sys.executable}" -c "$CHECK"'
    env = dict(_clean_environment(), CHECK=_DEFINITION_CHECK)
    proc = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    prefixes = result['before'].split(os.pathsep)
    assert prefixes and all(p.startswith(str(install)) for p in prefixes), prefixes
    assert result['plain'] == 'not found'          # what ament_index_python sees from setup.bash alone
    assert result['module'].startswith(str(install))
    assert result['header']
    assert os.path.realpath(result['prefix']) == os.path.realpath(sys.prefix)

"""The product installs and runs alone: ``sm_speed_supervisor`` in an empty venv beside a foreign controller.

A fresh venv (``python -m venv``) gets only the pinned wheels that ``sm_speed_supervisor``'s
package.xml asks for (each ``exec_depend`` -> its line of requirements/), the RMW, and the
package itself, installed from a copy of ``src/sm_speed_supervisor`` (non-editable; its setup.py
lists no ROS dependencies, hence ``--no-deps``), with the two workspace packages it depends on,
the numpy-only codec ``joint_state_cdr`` and the node runtime ``sm_runtime``, installed the same way
(their own exec_depends' wheels too). No other workspace package may
be importable there. Its console script then serves the planar arm of ``examples/planar_arm_node.py``, a
process of the main venv on the same domain, which must get one path speed per sample, each in
``[0, lambda_dot_d]``, and the same numbers as the in-process loop of ``use_from_python.py``.
"""

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from sm_launch.process import ProcessGroup, graph_environment
from catkin_pkg.package import parse_package

from support.paths import load_script

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = 'sm_speed_supervisor'
#: Workspace packages the product exec_depends on (installed from copies of their sources too).
PRODUCT_WORKSPACE_DEPENDS = ('joint_state_cdr', 'sm_runtime')
OTHER_PACKAGES = sorted(p.parent.name for p in (ROOT / 'src').glob('*/package.xml')
                        if p.parent.name not in (PRODUCT, *PRODUCT_WORKSPACE_DEPENDS))
#: The only RMW available as wheels; rclpy needs one but package.xml names none (any RMW will do).
RMW = 'ros-rmw-fastrtps-cpp'
#: rosdep keys of third-party Python packages -> their pip names.
PIP_NAMES = {'python3-numpy': 'numpy', 'python3-yaml': 'pyyaml'}
LAMBDA_DOT_D = 1.0       # examples/supervisor.yaml
INSTALL_TIMEOUT = 300


def pinned_requirements():
    """{pip name (lower case): 'name==version'} of every pinned line of requirements/*.txt."""
    pins = {}
    for path in sorted((ROOT / 'requirements').glob('*.txt')):
        for line in path.read_text().splitlines():
            match = re.match(r'^([A-Za-z0-9_.-]+)==(\S+)', line.strip())
            if match:
                pins[match.group(1).lower()] = match.group(0)
    return pins


def product_requirements():
    """The pinned wheels the exec_depends of the product and of the workspace packages it installs with
    map to (ROS 'pkg' -> 'ros-pkg')."""
    pins = pinned_requirements()
    names = [RMW]
    for package in (PRODUCT, *PRODUCT_WORKSPACE_DEPENDS):
        for dep in parse_package(str(ROOT / 'src' / package / 'package.xml')).exec_depends:
            name = PIP_NAMES.get(dep.name) or 'ros-' + dep.name.replace('_', '-')
            if dep.name not in PRODUCT_WORKSPACE_DEPENDS and name not in names:
                names.append(name)
    missing = [n for n in names if n not in pins]
    assert not missing, f'{PRODUCT} exec_depends without a pinned wheel in requirements/: {missing}'
    return [pins[n] for n in names]


def clean_environment(venv):
    """Nothing of the workspace: no PYTHONPATH, AMENT_PREFIX_PATH or main venv; ``venv`` first on PATH."""
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'VIRTUAL_ENV')}
    main_bin = str(Path(sys.prefix) / 'bin')
    path = [p for p in env.get('PATH', '').split(os.pathsep) if p and p != main_bin]
    env['PATH'] = os.pathsep.join([str(venv / 'bin'), *path])
    env['VIRTUAL_ENV'] = str(venv)
    return env


def run(argv, env, cwd, timeout=INSTALL_TIMEOUT):
    proc = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f'{argv[:6]}...: {proc.stdout[-2000:]}{proc.stderr[-3000:]}'
    return proc


@pytest.fixture(scope='module')
def standalone_venv(tmp_path_factory):
    base = tmp_path_factory.mktemp('standalone')
    venv = base / 'venv'
    env = clean_environment(venv)
    run([sys.executable, '-m', 'venv', str(venv)], env, base)
    pip = [str(venv / 'bin' / 'python'), '-m', 'pip', '--disable-pip-version-check', '-q']
    run([*pip, 'install', *product_requirements()], env, base)
    for package in (*PRODUCT_WORKSPACE_DEPENDS, PRODUCT):
        source = base / package     # a copy: the build leaves build/ and *.egg-info beside setup.py
        shutil.copytree(ROOT / 'src' / package, source, ignore=shutil.ignore_patterns('__pycache__', 'test'))
        run([*pip, 'install', '--no-deps', str(source)], env, base)
    return venv, env, base


@pytest.mark.slow
def test_standalone_venv_holds_the_product_and_no_other_workspace_package(standalone_venv):
    venv, env, cwd = standalone_venv
    probe = (
        'import importlib, importlib.util, json, pkgutil, sys\n'
        f'import {PRODUCT}\n'
        f'modules = [m.name for m in pkgutil.iter_modules({PRODUCT}.__path__)]\n'
        f'for m in modules: importlib.import_module("{PRODUCT}." + m)\n'
        f'others = {OTHER_PACKAGES!r}\n'
        'print(json.dumps({"file": ' + PRODUCT + '.__file__, "modules": modules,\n'
        '    "importable": [o for o in others if importlib.util.find_spec(o) is not None],\n'
        '    "loaded": sorted(n for n in sys.modules if n.split(".")[0] in others)}))\n')
    proc = run([str(venv / 'bin' / 'python'), '-c', probe], env, cwd, timeout=120)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(result['file']).resolve().is_relative_to(venv.resolve()), result['file']
    assert {'node', 'supervisor', 'supervision', 'modes', 'parameters'} <= set(result['modules'])
    assert result['importable'] == [] and result['loaded'] == []
    assert (venv / 'bin' / PRODUCT).is_file()
    # The wheel's data_files: the ament index marker, package.xml and the params files.
    assert (venv / 'share' / 'ament_index' / 'resource_index' / 'packages' / PRODUCT).is_file()
    assert sorted(p.name for p in (venv / 'share' / PRODUCT / 'config').iterdir()) == ['regular.yaml', 'singular.yaml']
    proc = run([str(venv / 'bin' / PRODUCT), '--help'], env, cwd, timeout=120)
    assert 'path_speed' in proc.stdout


def _spin_until(executor, condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'{what} not within {timeout:.0f} s'
        executor.spin_once(timeout_sec=0.05)


@pytest.mark.slow
@pytest.mark.graph
def test_standalone_supervisor_serves_a_foreign_controller(standalone_venv, tmp_path, ros_domain):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    example = load_script(ROOT / 'examples' / 'use_from_python.py')
    run_in_process, summary = example.run, example.summary

    venv, env, cwd = standalone_venv
    supervisor_argv = [str(venv / 'bin' / PRODUCT), '--ros-args',
                       '--params-file', str(ROOT / 'examples' / 'supervisor.yaml'), '-r', '__ns:=/arm',
                       '-r', 'joint_speed_desired:=qd_desired', '-r', 'joint_speed_saturated:=qd_clipped',
                       '-r', 'path_speed:=lambda_rate']
    # The supervisor from the standalone venv; the controller from the main one, same domain.
    standalone = ProcessGroup(str(tmp_path / 'standalone'), graph_environment(ros_domain, env))
    workspace = ProcessGroup(str(tmp_path / 'workspace'), graph_environment(ros_domain))
    context = rclpy.Context()   # the listener, in this process (tools/run: localhost discovery)
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node('path_speed_listener', namespace='/arm', context=context)
    answers = []
    # Deep enough for every answer of the run: this process only spins between its checks.
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                     history=HistoryPolicy.KEEP_LAST, depth=10000)
    sub = node.create_subscription(Float64, 'lambda_rate', lambda msg: answers.append(msg.data), qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        standalone.start(PRODUCT, supervisor_argv)
        _spin_until(executor, lambda: sub.get_publisher_count() >= 1, 60, 'the supervisor publishing path_speed')
        arm = workspace.start('planar_arm', [sys.executable, str(ROOT / 'examples' / 'planar_arm_node.py'),
                                             '--json', '--ros-args', '-r', '__ns:=/arm'])
        _spin_until(executor, lambda: arm.poll() is not None or standalone.procs[PRODUCT].poll() is not None,
                    120, 'the planar arm reaching the end of its path')
        assert arm.returncode == 0, workspace.log_tail('planar_arm', 30)
        assert standalone.procs[PRODUCT].poll() is None, standalone.log_tail(PRODUCT, 30)
        _spin_until(executor, lambda: len(answers) >= 1, 10, 'path speed answers')
    finally:
        workspace.stop_all()
        standalone.stop_all()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    line = [ln for ln in workspace.log_tail('planar_arm', 50).splitlines() if ln.startswith('{')][-1]
    over_ros = json.loads(line)
    assert len(answers) == over_ros['samples']                         # one answer per sample
    assert all(0.0 <= a <= LAMBDA_DOT_D for a in answers)              # lambda_dot in [0, lambda_dot_d]
    assert max(answers) > 0.5 * LAMBDA_DOT_D and min(answers) < LAMBDA_DOT_D   # it moved, and it slowed
    in_process = summary(run_in_process(LAMBDA_DOT_D))
    for key, value in in_process.items():
        np.testing.assert_allclose(over_ros[key], value, rtol=0, atol=1e-12, err_msg=key)

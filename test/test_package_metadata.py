"""Each package's package.xml declares what its modules import, and nothing they do not.

Every module of ``src/<pkg>/<pkg>/`` and ``src/<pkg>/test/`` is parsed with ``ast`` (imports at
any depth, also inside functions); each imported top-level name is mapped to its rosdep key by
:data:`ROSDEP_KEYS` (the workspace's own packages by their names, the standard library ignored).
A module naming a message type as a string (``'diagnostic_msgs/msg/DiagnosticArray'``) uses that
package at run time too: the recorder and the bag library import it and read its definition
through the ament index (tests name made-up types on purpose: only their imports count). Run-time imports must be ``exec_depend``; test imports ``exec_depend`` or
``test_depend``; every declared key must be used. Imports without a rosdep key
(:data:`NO_ROSDEP_KEY`) cannot be declared: docs/packaging.md names them with their pip names.
"""

import ast
import re
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))

#: Import name -> rosdep key (keys as in ros/rosdistro rosdep/python.yaml and Jazzy's distribution).
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'mcap_ros2': 'mcap-ros2-support',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'rosbags': 'python3-rosbags-pip',
    'zstandard': 'python3-zstandard',
    'rclpy': 'rclpy',
    'ament_index_python': 'ament_index_python',
    'diagnostic_msgs': 'diagnostic_msgs',
    'visualization_msgs': 'visualization_msgs',
    'geometry_msgs': 'geometry_msgs',
    'rcl_interfaces': 'rcl_interfaces',
    'rosgraph_msgs': 'rosgraph_msgs',
    'sensor_msgs': 'sensor_msgs',
    'std_msgs': 'std_msgs',
    'std_srvs': 'std_srvs',
    'control_msgs': 'control_msgs',
    **{pkg: pkg for pkg in PACKAGES},
}
#: rosdep key -> why a module may use it without declaring it: used only where it is installed.
OPTIONAL_EXEC_DEPENDS = {
    'control_msgs': "sm_speed_supervisor's override_type: control_msgs/msg/SpeedScalingFactor (docs/override.md)",
}
#: Import name -> pip name, for imports that have no rosdep key (listed in docs/packaging.md).
NO_ROSDEP_KEY = {
    'foxglove': 'foxglove-sdk',
    'mcap': 'mcap',
    'roboticstoolbox': 'roboticstoolbox-python',
    'spatialmath': 'spatialmath-python',
}
#: Runs every package's tests without being imported by all of them.
TEST_RUNNER = 'python3-pytest'
_MESSAGE_TYPE = re.compile(r'([a-z][a-z0-9_]*)/msg/[A-Z][A-Za-z0-9]*')


def used_names(files, message_types=True):
    """{top-level name: sorted module file names} of what ``files`` import (or name as a message type)."""
    uses = {}
    for path in files:
        tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            elif message_types and isinstance(node, ast.Constant) and isinstance(node.value, str):
                match = _MESSAGE_TYPE.fullmatch(node.value)
                names = [match.group(1)] if match else []
            for name in names:
                uses.setdefault(name.split('.')[0], set()).add(str(path.relative_to(SRC)))
    return {name: sorted(where) for name, where in uses.items() if name not in sys.stdlib_module_names}


def keys_of(pkg, uses):
    """{rosdep key: modules} of ``uses``; fails on a name that is in neither table."""
    keys = {}
    for name, where in sorted(uses.items()):
        if name == pkg or name in NO_ROSDEP_KEY:
            continue
        assert name in ROSDEP_KEYS, (
            f'{pkg}: {where[0]} imports {name!r}, which has no entry in ROSDEP_KEYS or NO_ROSDEP_KEY '
            f'of {Path(__file__).name}: look up its rosdep key (ros/rosdistro rosdep/python.yaml)')
        keys.setdefault(ROSDEP_KEYS[name], []).extend(where)
    return keys


def runtime_modules(pkg):
    return sorted((SRC / pkg / pkg).rglob('*.py'))


def unit_test_modules(pkg):
    return sorted((SRC / pkg / 'test').rglob('*.py'))


@pytest.fixture(scope='module', params=PACKAGES)
def package(request):
    return request.param, parse_package(str(SRC / request.param / 'package.xml'))


def test_every_package_is_checked():
    assert {'sm_speed_supervisor', 'kinematic_controller', 'puma_sim', 'puma_description', 'joint_state_cdr',
            'sm_ros_common', 'bringup_scripts'} <= set(PACKAGES)


def test_package_xml_is_valid_format_3(package):
    name, manifest = package
    assert manifest.package_format == 3
    assert manifest.name == name
    manifest.validate()     # catkin_pkg's own checks: name, version, maintainers, licenses, dependencies
    assert manifest.licenses == ['Apache-2.0']
    assert [e.tagname for e in manifest.exports if e.tagname == 'build_type'] == ['build_type']
    assert next(e.content for e in manifest.exports if e.tagname == 'build_type') == 'ament_python'


def _setup_keywords(pkg):
    """The keyword arguments of ``setup(...)`` in setup.py that are literals (package_name resolved)."""
    tree = ast.parse((SRC / pkg / 'setup.py').read_text(encoding='utf-8'))
    constants = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
                 for t in n.targets if isinstance(t, ast.Name) and isinstance(n.value, ast.Constant)}
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'setup')
    keywords = {}
    for kw in call.keywords:
        if isinstance(kw.value, ast.Constant):
            keywords[kw.arg] = kw.value.value
        elif isinstance(kw.value, ast.Name) and kw.value.id in constants:
            keywords[kw.arg] = constants[kw.value.id]
    return keywords


def test_setup_py_agrees_with_package_xml(package):
    name, manifest = package
    setup = _setup_keywords(name)
    assert setup['name'] == name
    assert setup['version'] == manifest.version, f'{name}: setup.py version != package.xml version'
    assert setup['license'] == manifest.licenses[0]
    assert setup['description'] == manifest.description
    cfg = (SRC / name / 'setup.cfg').read_text(encoding='utf-8')
    # Executables in lib/<pkg>/, where `ros2 run` looks (not bin/).
    assert f'script_dir=$base/lib/{name}' in cfg and f'install_scripts=$base/lib/{name}' in cfg


def test_runtime_imports_are_exec_depends_and_every_exec_depend_is_used(package):
    name, manifest = package
    used = keys_of(name, used_names(runtime_modules(name)))
    declared = {d.name for d in manifest.exec_depends}
    missing = {key: where for key, where in used.items() if key not in declared | set(OPTIONAL_EXEC_DEPENDS)}
    assert not missing, '\n'.join(
        f'{name}: {where[0]} uses {key!r}, which package.xml does not declare: add '
        f'<exec_depend>{key}</exec_depend>' for key, where in sorted(missing.items()))
    unused = sorted(declared - set(used))
    assert not unused, f'{name}: package.xml declares exec_depend {unused}, which no module of src/{name}/{name}/ uses'


def test_test_imports_are_declared_and_every_test_depend_is_used(package):
    name, manifest = package
    used = keys_of(name, used_names(unit_test_modules(name), message_types=False))
    if unit_test_modules(name):
        used.setdefault(TEST_RUNNER, ['(the test runner)'])
    run = {d.name for d in manifest.exec_depends}
    declared = {d.name for d in manifest.test_depends}
    missing = {key: where for key, where in used.items() if key not in run | declared}
    assert not missing, '\n'.join(
        f'{name}: {where[0]} imports {key!r}, which package.xml does not declare: add '
        f'<test_depend>{key}</test_depend>' for key, where in sorted(missing.items()))
    unused = sorted(declared - set(used))
    assert not unused, f'{name}: package.xml declares test_depend {unused}, which no module of src/{name}/test/ imports'
    redundant = sorted(declared & run)
    assert not redundant, f'{name}: {redundant} are exec_depend already; drop the test_depend'


def test_imports_without_rosdep_key_are_documented_with_their_pip_names():
    text = (ROOT / 'docs' / 'packaging.md').read_text(encoding='utf-8')
    requirements = '\n'.join(p.read_text() for p in (ROOT / 'requirements').glob('*.txt')).lower()
    for name, pip_name in NO_ROSDEP_KEY.items():
        assert f'`{pip_name}`' in text, f'docs/packaging.md does not name `{pip_name}` (import {name})'
        assert re.search(rf'^{re.escape(pip_name)}==', requirements, re.M), f'{pip_name} is not pinned in requirements/'


def test_the_tables_hold_no_stale_entries():
    """Every entry of the two tables is used by some module (or is a workspace package)."""
    used = {}
    for pkg in PACKAGES:
        used.update(used_names(runtime_modules(pkg)))
        used.update(used_names(unit_test_modules(pkg), message_types=False))
    stale = sorted(n for n in [*ROSDEP_KEYS, *NO_ROSDEP_KEY] if n not in used and n not in PACKAGES)
    assert not stale, f'table entries no package module uses: {stale}'


def test_license_file_is_the_apache_2_0_text():
    """Every package.xml and setup.py says Apache-2.0; the repository root carries the full text."""
    text = (ROOT / 'LICENSE').read_text(encoding='utf-8')
    assert 'Apache License\n                           Version 2.0, January 2004' in text
    assert 'END OF TERMS AND CONDITIONS' in text and 'APPENDIX: How to apply the Apache License' in text
    assert len(text.split()) > 1500     # the whole license, not a stub

"""The workspace's shape: one job per package, dependencies pointing down, no cycles, small files.

Read from the sources with ``ast`` (imports at any depth, also inside functions), so a function-level
import cannot hide a cycle. The layers are the architecture of docs/packaging.md: runtime and format
libraries at the bottom, the product and the robot packages above, tools and experiments on top.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))

#: Package -> layer; a package imports only packages of its own layer or below.
LAYERS = {
    'sm_runtime': 0,            # runtime and format libraries
    'joint_state_cdr': 0,
    'sm_bag': 0,
    'puma_description': 0,
    'sm_speed_supervisor': 1,   # the product
    'sm_ros_common': 2,         # the robot side
    'puma_sim': 2,
    'kinematic_controller': 2,
    'sm_bag_transport': 3,      # tools
    'sm_launch': 3,
    'sm_view': 3,
    'bringup_scripts': 4,       # the paper's experiments
}
#: What the product may import from the workspace: the libraries it installs with.
PRODUCT = 'sm_speed_supervisor'
PRODUCT_MAY_IMPORT = {'sm_runtime', 'joint_state_cdr'}
MAX_SHARE = 0.30      # of the code lines (non-blank, tests excluded)
MAX_FILE_LINES = 500


def code_files(pkg):
    return sorted((SRC / pkg / pkg).rglob('*.py'))


def module_name(pkg, path):
    parts = list(path.relative_to(SRC / pkg).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imports_of(pkg, path):
    """Absolute names of the modules ``path`` imports (relative imports resolved)."""
    module = module_name(pkg, path)
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            found.add(base)
            found |= {f'{base}.{alias.name}' for alias in node.names}   # `from pkg import module`
    return found


def workspace_imports(pkg):
    """{workspace package: modules of ``pkg`` importing it}, ``pkg`` itself left out."""
    used = {}
    for path in code_files(pkg):
        for name in imports_of(pkg, path):
            top = name.split('.')[0]
            if top in LAYERS and top != pkg:
                used.setdefault(top, set()).add(module_name(pkg, path))
    return used


def test_every_package_has_a_layer():
    assert set(PACKAGES) == set(LAYERS), 'a package under src/ without a layer here (or a stale entry)'


@pytest.mark.parametrize('pkg', sorted(LAYERS))
def test_no_package_imports_upward(pkg):
    upward = {dep: sorted(where) for dep, where in workspace_imports(pkg).items() if LAYERS[dep] > LAYERS[pkg]}
    assert not upward, f'{pkg} (layer {LAYERS[pkg]}) imports packages above it: {upward}'


def test_the_product_imports_only_the_libraries_it_installs_with():
    extra = set(workspace_imports(PRODUCT)) - PRODUCT_MAY_IMPORT
    assert not extra, f'{PRODUCT} imports {sorted(extra)}'


def _cycle(graph):
    """One cycle of ``graph`` ({node: successors}) as a list, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 'open':
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 'done'
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_no_import_cycle_between_packages():
    graph = {pkg: set(workspace_imports(pkg)) for pkg in PACKAGES}
    assert _cycle(graph) is None, ' -> '.join(_cycle(graph))


@pytest.mark.parametrize('pkg', sorted(LAYERS))
def test_no_import_cycle_between_modules(pkg):
    modules = {module_name(pkg, p): p for p in code_files(pkg)}
    graph = {}
    for name, path in modules.items():
        graph[name] = {m for m in imports_of(pkg, path) if m in modules and m != name
                       and not name.startswith(m + '.')}   # a module's own package __init__ is not a cycle
    cycle = _cycle(graph)
    assert cycle is None, f'{pkg}: ' + ' -> '.join(cycle)


def _code_lines(path):
    return sum(1 for line in path.read_text(encoding='utf-8').splitlines() if line.strip())


def test_no_package_holds_more_than_its_share_of_the_code():
    lines = {pkg: sum(_code_lines(p) for p in code_files(pkg)) for pkg in PACKAGES}
    total = sum(lines.values())
    large = {pkg: f'{n / total:.0%}' for pkg, n in lines.items() if n > MAX_SHARE * total}
    assert not large, f'of {total} code lines: {large}'


def test_no_source_file_is_longer_than_500_lines():
    long = {str(p.relative_to(SRC)): n for pkg in PACKAGES for p in code_files(pkg)
            if (n := len(p.read_text(encoding='utf-8').splitlines())) > MAX_FILE_LINES}
    assert not long, long

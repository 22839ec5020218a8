"""Print the topic and parameter tables of the nodes from their specs (``<package>.parameters``: one source of truth).

Usage: tools/run python tools/param_tables.py [NODE ...]

Each node's tables live in one file (``HOMES``): the supervisor's in README.md, the simulator's
and the controller's in docs/nodes.md. test/test_configs.py checks that each file holds them;
``--write`` puts the current ones in place (the tables of a file, in ``HOMES`` order).
"""

from kinematic_controller import parameters as controller_node
from puma_sim import parameters as sim_node
from sm_speed_supervisor import parameters as supervisor_node

NODES = {'puma_sim': sim_node, 'kinematic_controller': controller_node, 'sm_speed_supervisor': supervisor_node}
#: Where each node's tables are, relative to the workspace root.
HOMES = {'puma_sim': 'docs/nodes.md', 'kinematic_controller': 'docs/nodes.md', 'sm_speed_supervisor': 'README.md'}


def parameter_table(module):
    """The parameter table of a node's ``SPEC`` (``params_check.ParamSpec.table``)."""
    return module.SPEC.table()


#: The tables' word for each TOPICS direction (a service is served by the node).
DIRECTIONS = {'sub': 'in', 'pub': 'out', 'srv': 'service'}


def topic_table(module):
    """``TOPICS`` entries ``(sub|pub|srv, name, 'pkg/msg/Type (content)')`` as a table."""
    lines = ['| direction | topic | type | content |', '|---|---|---|---|']
    for direction, name, text in module.TOPICS:
        msg_type, _, content = text.partition(' ')
        content = content.strip().removeprefix('(').removesuffix(')').replace('|', '\\|')
        lines.append(f'| {DIRECTIONS[direction]} | `{name}` | `{msg_type}` | {content or "—"} |')
    return '\n'.join(lines)


def tables(name):
    """The topic table, then the parameter table, of node ``name`` (what its home file holds)."""
    return [topic_table(NODES[name]), parameter_table(NODES[name])]


def missing_tables(root):
    """``[(node, home file)]`` for every table its home file under ``root`` does not hold verbatim."""
    import os
    missing = []
    for name, home in HOMES.items():
        with open(os.path.join(root, home)) as f:
            text = f.read()
        missing += [(name, home) for table in tables(name) if table not in text]
    return missing


TABLE_HEADERS = ('| direction | topic |', '| parameter | default |')


def write_tables(root):
    """Replace every topic and parameter table of each home file by the generated ones, in order."""
    import os
    for home in dict.fromkeys(HOMES.values()):
        path = os.path.join(root, home)
        with open(path) as f:
            lines = f.read().split('\n')
        fresh = [table for name, h in HOMES.items() if h == home for table in tables(name)]
        out, i, used = [], 0, 0
        while i < len(lines):
            if lines[i].startswith(TABLE_HEADERS):
                while i < len(lines) and lines[i].startswith('|'):
                    i += 1
                out.append(fresh[used])
                used += 1
                continue
            out.append(lines[i])
            i += 1
        if used != len(fresh):
            raise SystemExit(f'{home}: {used} tables found, {len(fresh)} expected')
        with open(path, 'w') as f:
            f.write('\n'.join(out))


if __name__ == '__main__':
    import argparse
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('nodes', nargs='*', metavar='NODE', help=f'one of {", ".join(NODES)} (default: all)')
    parser.add_argument('--write', action='store_true', help='write the tables into their home files instead')
    args = parser.parse_args()
    if args.write:
        import os
        write_tables(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        raise SystemExit(0)
    unknown = [n for n in args.nodes if n not in NODES]
    if unknown:
        parser.error(f'unknown node {unknown[0]!r}; choose from {", ".join(NODES)}')
    for node_name in args.nodes or NODES:
        topics, params = tables(node_name)
        print(f'<!-- {node_name}: in {HOMES[node_name]} -->\n\nTopics:\n\n{topics}\n\nParameters:\n\n{params}\n')

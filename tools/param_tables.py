"""Print the README's parameter tables from the nodes' own declarations (one source of truth).

Usage: tools/run python tools/param_tables.py   (test/test_configs.py checks the README holds them)
"""

from kinematic_controller import node as controller_node
from puma_sim import node as sim_node
from sm_speed_supervisor import node as supervisor_node

NODES = (('puma_sim', sim_node), ('kinematic_controller', controller_node),
         ('sm_speed_supervisor', supervisor_node))


def value_text(value):
    if isinstance(value, list):
        return '[' + ', '.join(value_text(v) for v in value) + ']'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value)


def table(module):
    live = set(getattr(module, 'LIVE', ()))
    lines = ['| parameter | default | description |', '|---|---|---|']
    for p in module.PARAMETERS:
        notes = []
        if 'float_range' in p.kwargs:
            lo, hi = p.kwargs['float_range']
            notes.append(f'range [{lo:g}, {hi:g}]')
        if 'int_range' in p.kwargs:
            lo, hi = p.kwargs['int_range']
            notes.append(f'range [{lo}, {hi}]')
        if p.kwargs.get('read_only'):
            notes.append('read-only')
        elif p.name in live:
            notes.append('live')
        tail = f' ({", ".join(notes)})' if notes else ''
        description = p.description.replace('|', '\\|')
        lines.append(f'| `{p.name}` | `{value_text(p.default)}` | {description}{tail} |')
    return '\n'.join(lines)


def all_tables():
    return '\n\n'.join(f'#### `{name}`\n\n{table(module)}' for name, module in NODES)


if __name__ == '__main__':
    import argparse
    argparse.ArgumentParser(description=__doc__.strip().splitlines()[0]).parse_args()
    print(all_tables())

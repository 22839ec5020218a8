"""The shipped config/*.yaml params files match the scenario definitions and load into the nodes."""

import os
import subprocess
import sys

import yaml

from support.paths import TOOLS, load_script

write_configs = load_script(TOOLS / 'write_configs.py')
config_key, expected_files = write_configs.config_key, write_configs.expected_files


def test_shipped_configs_are_current():
    for path, text in expected_files().items():
        with open(path) as f:
            assert f.read() == text, f'{path} is stale: run tools/run python tools/write_configs.py'


def test_every_node_prints_help_with_its_parameters():
    for module, config_node in (('puma_sim.node', 'puma_sim'), ('kinematic_controller.node', 'kinematic_controller'),
                                ('sm_speed_supervisor.node', 'sm_speed_supervisor')):
        proc = subprocess.run([sys.executable, '-m', module, '--help'], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        pkg = module.split('.')[0]
        with open(os.path.join(root, 'src', pkg, 'config', 'regular.yaml')) as f:
            params = yaml.safe_load(f)[config_key(config_node)]['ros__parameters']
        for name in params:
            assert f'  {name} = ' in proc.stdout, f'{module} --help does not document {name}'


def test_topic_and_parameter_tables_match_the_nodes():
    """README.md (the supervisor) and docs/nodes.md (simulator, controller) hold the generated tables."""
    missing_tables = load_script(TOOLS / 'param_tables.py').missing_tables
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    assert not missing_tables(root), (f'stale tables {missing_tables(root)}: paste the output of '
                                      'tools/run python tools/param_tables.py NODE')

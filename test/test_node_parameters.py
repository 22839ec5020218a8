"""Each node's declared parameters, as rclpy reports them, equal its spec and the committed tables.

In-process nodes on a private Context: ``describe_parameters`` gives type, range, read-only, description
and choices (``additional_constraints``) as any ROS tool sees them; a table rebuilt from those
descriptors and the declared values must be the one README.md / docs/nodes.md hold.
"""

import ast
import os

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context

from kinematic_controller.node import KinematicControllerNode
from kinematic_controller.parameters import SPEC as CONTROLLER_SPEC
from puma_sim.node import PumaSimNode
from puma_sim.parameters import SPEC as SIM_SPEC
from sm_speed_supervisor.node import SupervisorNode
from sm_runtime.params_check import MODE, Param, ParamSpec
from sm_speed_supervisor.parameters import SPEC as SUPERVISOR_SPEC

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = {'sm_speed_supervisor': (SupervisorNode, SUPERVISOR_SPEC, 'README.md'),
         'kinematic_controller': (KinematicControllerNode, CONTROLLER_SPEC, 'docs/nodes.md'),
         'puma_sim': (PumaSimNode, SIM_SPEC, 'docs/nodes.md')}
TYPE_NAMES = {getattr(ParameterType, n): n.removeprefix('PARAMETER_').lower() for n in dir(ParameterType)
              if n.startswith('PARAMETER_')}


@pytest.fixture(scope='module')
def context(module_ros_domain):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=module_ros_domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def declared(node, names):
    """``[Param]`` rebuilt from what rclpy reports: descriptor and current value of each name."""
    out = []
    for desc, name in zip(node.describe_parameters(names), names):
        value = node.get_parameter(name).value
        rng = None
        if desc.floating_point_range:
            rng = (desc.floating_point_range[0].from_value, desc.floating_point_range[0].to_value)
        elif desc.integer_range:
            rng = (desc.integer_range[0].from_value, desc.integer_range[0].to_value)
        choices = (ast.literal_eval(desc.additional_constraints.removeprefix('one of '))
                   if desc.additional_constraints else None)
        param = Param(desc.name, list(value) if isinstance(value, (list, tuple)) else value, desc.description,
                      range=rng, choices=choices, read_only=desc.read_only)
        assert TYPE_NAMES[desc.type] == param.type, name
        out.append(param)
    return out


@pytest.mark.parametrize('name', NODES)
def test_declared_parameters_equal_the_spec_and_the_committed_table(context, name):
    factory, spec, home = NODES[name]
    node = factory(context=context)
    try:
        rclpy_own = {'use_sim_time', 'start_type_description_service'}
        names = [n for n in node.list_parameters([], 0).names if n not in rclpy_own]
        assert sorted(names) == sorted(spec.names)
        rebuilt = declared(node, list(spec.names))
    finally:
        node.destroy_node()
    for got, want in zip(rebuilt, spec.params):
        assert (got.name, got.type, got.default, got.range, got.choices, got.read_only, got.description) == (
            want.name, want.type, want.default, want.range, want.choices, want.read_only, want.description)
    with open(os.path.join(ROOT, home)) as f:
        assert ParamSpec(rebuilt).table() in f.read(), f'{home}: run tools/run python tools/param_tables.py --write'


@pytest.mark.parametrize('spec', [SUPERVISOR_SPEC, CONTROLLER_SPEC, SIM_SPEC])
def test_every_node_shares_one_mode_parameter_and_its_defaults_pass(spec):
    assert spec.by_name['mode'] is MODE
    spec.check(spec.defaults())


@pytest.mark.parametrize('spec, values, says', [
    (CONTROLLER_SPEC, {'mode': 'fast'}, "mode must be one of ('lockstep', 'realtime')"),
    (SIM_SPEC, {'mode': 'fast'}, "mode must be one of ('lockstep', 'realtime')"),
    (CONTROLLER_SPEC, {'saturation': 'none', 'joint_acceleration_max': [1.0]}, 'needs a saturation stage'),
    (CONTROLLER_SPEC, {'joint_speed_max': [0.5]}, 'joint_speed_max needs 6 values'),
    (CONTROLLER_SPEC, {'path_speed_source': 'file'}, 'path_speed_source must be one of'),
    (SIM_SPEC, {'initial_joint_positions': [0.0, 1.0]}, 'initial_joint_positions needs 6 values'),
    (SIM_SPEC, {'joint_names': ['a']}, 'joint_names must be 6 distinct non-empty names'),
])
def test_the_robot_nodes_specs_refuse_with_what_is_allowed(spec, values, says):
    with pytest.raises(ValueError) as info:
        spec.check(dict(spec.defaults(), **values))
    assert says in str(info.value)

"""The names of the YAML launch format, as ROS 2 Jazzy's launch 3.4 and launch_ros 0.26 define them.

The one list of every tag, attribute and substitution :mod:`.yaml_launch` accepts, each with the
Jazzy source file that defines it (paths in ros2/launch and ros2/launch_ros, branch ``jazzy``:
launch 3.4.3, launch_ros 0.26.6). Beside them, the names Jazzy has that ``sm_launch`` does not
implement, so that a refusal can tell "Jazzy's, not supported here" from "unknown to Jazzy".
Nothing outside Jazzy is accepted: a file ``sm_launch`` runs loads under ``ros2 launch`` too.
"""

import difflib
from dataclasses import dataclass, field

#: The Jazzy releases the names were read from (``git show jazzy:PATH`` of each repository).
JAZZY_RELEASES = {'ros2/launch': '3.4.3', 'ros2/launch_ros': '0.26.6'}

_ACTION = 'launch/launch/action.py'                        # Action.parse: if, unless
_EXECUTE_PROCESS = 'launch/launch/actions/execute_process.py'
_NODE = 'launch_ros/launch_ros/actions/node.py'
_GROUP = 'launch/launch/actions/group_action.py'
_ARG = 'launch/launch/actions/declare_launch_argument.py'


@dataclass(frozen=True)
class Tag:
    """A tag (or a sub-entity such as ``remap``): its attributes, each with the file that reads it."""

    source: str
    attributes: dict             #: supported attribute -> Jazzy source file
    required: frozenset = frozenset()
    jazzy_only: dict = field(default_factory=dict)  #: Jazzy's other attributes -> source file


_CONDITIONS = {'if': _ACTION, 'unless': _ACTION}

#: The root entity (launch/launch/frontend/parser.py, Parser.parse_description).
ROOT = Tag('launch/launch/frontend/parser.py', {'children': 'launch_yaml/launch_yaml/entity.py'},
           jazzy_only={'deprecated': 'launch/launch/frontend/parser.py'})

#: The actions sm_launch runs.
TAGS = {
    'arg': Tag(_ARG, {'name': _ARG, 'default': _ARG, 'description': _ARG, 'choice': _ARG, **_CONDITIONS},
               frozenset({'name'})),
    'let': Tag('launch/launch/actions/set_launch_configuration.py',
               {'name': 'launch/launch/actions/set_launch_configuration.py',
                'value': 'launch/launch/actions/set_launch_configuration.py', **_CONDITIONS},
               frozenset({'name', 'value'})),
    'group': Tag(_GROUP, {'scoped': _GROUP, 'forwarding': _GROUP, 'keep': _GROUP,
                          'children': 'launch_yaml/launch_yaml/entity.py', **_CONDITIONS}),
    'node': Tag(_NODE, {'pkg': _NODE, 'exec': _NODE, 'exec_name': _NODE, 'name': _NODE, 'namespace': _NODE,
                        'param': _NODE, 'remap': _NODE, 'args': _NODE, 'ros_args': _NODE,
                        'env': _EXECUTE_PROCESS, 'output': _EXECUTE_PROCESS, 'launch-prefix': _EXECUTE_PROCESS,
                        'on_exit': _EXECUTE_PROCESS, **_CONDITIONS},
                frozenset({'exec'}),
                jazzy_only={name: _EXECUTE_PROCESS for name in (
                    'cwd', 'respawn', 'respawn_max_retries', 'respawn_delay', 'sigkill_timeout',
                    'sigterm_timeout', 'shell', 'emulate_tty')} | {'node-name': _NODE}),
}

#: Attributes holding a list of sub-entities, and those sub-entities' attributes.
SUB_ENTITIES = {
    'choice': Tag(_ARG, {'value': _ARG}, frozenset({'value'})),
    'remap': Tag(_NODE, {'from': _NODE, 'to': _NODE}, frozenset({'from', 'to'})),
    'env': Tag(_EXECUTE_PROCESS, {'name': _EXECUTE_PROCESS, 'value': _EXECUTE_PROCESS},
               frozenset({'name', 'value'})),
    'keep': Tag(_GROUP, {'name': _GROUP, 'value': _GROUP}, frozenset({'name', 'value'})),
}

#: ``param`` entries of a node (Node.parse_nested_parameters): ``from`` alone, or ``name`` with
#: ``value`` (and ``type``) or nested ``param``.
PARAM_FILE = Tag(_NODE, {'from': _NODE}, frozenset({'from'}), jazzy_only={'allow_substs': _NODE})
PARAM_VALUE = Tag(_NODE, {'name': _NODE, 'value': _NODE, 'type': _NODE, 'param': _NODE}, frozenset({'name'}),
                  jazzy_only={'allow_substs': _NODE})

#: Jazzy's other actions (``expose_action``), refused by sm_launch.
JAZZY_ONLY_TAGS = {
    'append_env': 'launch/launch/actions/append_environment_variable.py',
    'executable': _EXECUTE_PROCESS,
    'include': 'launch/launch/actions/include_launch_description.py',
    'log': 'launch/launch/actions/log_info.py',
    'reset_env': 'launch/launch/actions/reset_environment.py',
    'reset': 'launch/launch/actions/reset_launch_configurations.py',
    'set_env': 'launch/launch/actions/set_environment_variable.py',
    'shutdown': 'launch/launch/actions/shutdown_action.py',
    'timer': 'launch/launch/actions/timer_action.py',
    'unset_env': 'launch/launch/actions/unset_environment_variable.py',
    'node_container': 'launch_ros/launch_ros/actions/composable_node_container.py',
    'load_composable_node': 'launch_ros/launch_ros/actions/load_composable_nodes.py',
    'push_ros_namespace': 'launch_ros/launch_ros/actions/push_ros_namespace.py',
    'push-ros-namespace': 'launch_ros/launch_ros/actions/push_ros_namespace.py',
    'ros_timer': 'launch_ros/launch_ros/actions/ros_timer.py',
    'set_parameter': 'launch_ros/launch_ros/actions/set_parameter.py',
    'set_parameters_from_file': 'launch_ros/launch_ros/actions/set_parameters_from_file.py',
    'set_remap': 'launch_ros/launch_ros/actions/set_remap.py',
    'set_ros_log_dir': 'launch_ros/launch_ros/actions/set_ros_log_dir.py',
    'set_use_sim_time': 'launch_ros/launch_ros/actions/set_use_sim_time.py',
}


@dataclass(frozen=True)
class SubstitutionName:
    """An ``expose_substitution`` name: how many arguments its ``parse`` takes, and where it is."""

    least: int
    most: int
    source: str


#: The substitutions sm_launch performs.
SUBSTITUTIONS = {
    'var': SubstitutionName(1, 2, 'launch/launch/substitutions/launch_configuration.py'),
    'env': SubstitutionName(1, 2, 'launch/launch/substitutions/environment_variable.py'),
    'find-pkg-share': SubstitutionName(1, 1, 'launch_ros/launch_ros/substitutions/find_package.py'),
    'dirname': SubstitutionName(0, 0, 'launch/launch/substitutions/this_launch_file_dir.py'),
    'equals': SubstitutionName(2, 2, 'launch/launch/substitutions/equals_substitution.py'),
    'if': SubstitutionName(2, 3, 'launch/launch/substitutions/if_else_substitution.py'),  # IfElseSubstitution
}

#: Jazzy's other substitutions, refused by sm_launch.
JAZZY_ONLY_SUBSTITUTIONS = {
    'anon': 'launch/launch/substitutions/anon_name.py',
    'not': 'launch/launch/substitutions/boolean_substitution.py',
    'and': 'launch/launch/substitutions/boolean_substitution.py',
    'or': 'launch/launch/substitutions/boolean_substitution.py',
    'any': 'launch/launch/substitutions/boolean_substitution.py',
    'all': 'launch/launch/substitutions/boolean_substitution.py',
    'command': 'launch/launch/substitutions/command.py',
    'file-content': 'launch/launch/substitutions/file_content.py',
    'find-exec': 'launch/launch/substitutions/find_executable.py',
    'launch_log_dir': 'launch/launch/substitutions/launch_log_dir.py',
    'log_dir': 'launch/launch/substitutions/launch_log_dir.py',
    'not-equals': 'launch/launch/substitutions/not_equals_substitution.py',
    'eval': 'launch/launch/substitutions/python_expression.py',
    'filename': 'launch/launch/substitutions/this_launch_file.py',
    'exec-in-pkg': 'launch_ros/launch_ros/substitutions/executable_in_package.py',
    'find-pkg-prefix': 'launch_ros/launch_ros/substitutions/find_package.py',
    'param': 'launch_ros/launch_ros/substitutions/parameter.py',
}

#: Values of attributes whose meaning is a fixed word (the subset of Jazzy's words sm_launch implements).
OUTPUTS = ('screen', 'log', 'both')        # launch/launch/logging/__init__.py (get_output_loggers)
ON_EXIT = ('shutdown',)                    # launch/launch/actions/execute_process.py (the only one)
#: ``param type:`` identifiers and their Python types (None: YAML rules), as
#: launch/launch/frontend/type_utils.py's get_data_type_from_identifier maps them.
PARAM_TYPES = {'str': str, 'bool': bool, 'int': int, 'float': float, 'list_of_str': (list, str),
               'list_of_bool': (list, bool), 'list_of_int': (list, int), 'list_of_float': (list, float),
               'yaml': None}

#: Spellings written for names Jazzy spells otherwise: ROS 1's ``$(arg)``, ``$(optenv)``, ``$(find)``;
#: ``$(if-else)`` after the class name IfElseSubstitution; the Python API's keyword names of Node.
JAZZY_SPELLING = {'if-else': 'if', 'arg': 'var', 'optenv': 'env', 'find': 'find-pkg-share',
                  'parameters': 'param', 'remappings': 'remap', 'executable': 'exec', 'package': 'pkg'}


def refusal(kind, name, supported, jazzy_only):
    """One clause saying why ``name`` (a ``kind``: tag, attribute, substitution) is refused.

    ``FILE:LINE: unknown substitution 'if-else' (Jazzy's launch has 'if')`` names Jazzy's word for
    it; a name of Jazzy's that sm_launch does not implement is said to be one, with its source file.
    """
    if name in jazzy_only:
        return (f"{kind} '{name}' is Jazzy's ({jazzy_only[name]}) but not in sm_launch's subset "
                f"(supported: {', '.join(sorted(supported))})")
    jazzy = sorted(set(supported) | set(jazzy_only))
    hint = JAZZY_SPELLING.get(name)
    if hint not in jazzy:
        close = difflib.get_close_matches(name, jazzy, n=1, cutoff=0.75)
        hint = close[0] if close else None
    if hint is not None:
        return f"unknown {kind} '{name}' (Jazzy's launch has '{hint}')"
    return f"unknown {kind} '{name}', not one of Jazzy's launch (supported: {', '.join(sorted(supported))})"


def all_jazzy_names():
    """``{'tag': {...}, 'attribute': {tag: {...}}, 'substitution': {...}}``: every name above, Jazzy's only."""
    attributes = {tag: set(t.attributes) | set(t.jazzy_only) for tag, t in TAGS.items()}
    attributes['launch'] = set(ROOT.attributes) | set(ROOT.jazzy_only)
    attributes.update({key: set(t.attributes) for key, t in SUB_ENTITIES.items()})
    attributes['param'] = (set(PARAM_FILE.attributes) | set(PARAM_VALUE.attributes) | set(PARAM_FILE.jazzy_only))
    return {'tag': set(TAGS) | set(JAZZY_ONLY_TAGS), 'attribute': attributes,
            'substitution': set(SUBSTITUTIONS) | set(JAZZY_ONLY_SUBSTITUTIONS)}

"""The nodes' parameter specs, and the command-line checks: ROS arguments, params files, ``-p`` rules (no rclpy).

:class:`Param` is the one source of each parameter: ``ros_io`` declares it from there (descriptor,
start-up and live-update checks), and ``--help`` and the README/docs tables are generated from it.

rcl applies a params file entry to a node when its key matches the node's fully qualified name
and ignores the rest; rclpy then ignores every value the node does not declare. A typo'd key or
parameter name therefore leaves a node on its defaults without a word. These helpers read the
same files with PyYAML, following rcl's rules (nested keys join with ``/``, a leading ``/`` is
implied, ``/*`` matches one name token, ``/**`` any number), so that ``ros_io.run_node`` can stop
with one ``error: ...`` line before rcl prints a traceback, and compare what applies to the node
with what it declares.
"""

import dataclasses
import difflib
import re
from typing import Callable, Optional

import yaml

from .start_gate import parse_barrier

PARAMS_KEY = 'ros__parameters'
ROS_ARGS_FLAG, ROS_ARGS_END = '--ros-args', '--'
#: rcl's flags that take the next token as their value; the ``--enable-*``/``--disable-*`` ones take none.
VALUE_FLAGS = frozenset({'-p', '--param', '-r', '--remap', '--params-file', '-e', '--enclave', '--log-level',
                         '--log-config-file'})
HELP_FLAGS = frozenset({'-h', '--help'})


class ParamsError(ValueError):
    """A params file or rule rcl would refuse, or a parameter the node does not have; one-line message."""


class RosArgs:
    """What a command line asks of rcl: params files, ``-p`` rules (in order), and whether it asks for help."""

    def __init__(self, params_files=(), param_rules=(), wants_help=False):
        self.params_files = list(params_files)
        self.param_rules = list(param_rules)
        self.wants_help = wants_help


def split_ros_args(argv):
    """Read ``argv`` (without the program name) as rcl does: ``--ros-args ... [--]`` sections, repeatable.

    ``-h``/``--help`` counts anywhere it stands as an argument of its own, in or out of a ROS section
    (rcl knows no help flag of its own). A flag missing its value is left for rcl to report.
    """
    result = RosArgs()
    in_ros = False
    tokens = list(argv)
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if token == ROS_ARGS_FLAG:
            in_ros = True
        elif in_ros and token == ROS_ARGS_END:
            in_ros = False
        elif token in HELP_FLAGS:
            result.wants_help = True
        elif in_ros and token in VALUE_FLAGS and i + 1 < len(tokens):
            value = tokens[i + 1]
            if token == '--params-file':
                result.params_files.append(value)
            elif token in ('-p', '--param'):
                result.param_rules.append(value)
            i += 1
        i += 1
    return result


# ---------------------------------------------------------------------------------------------
# parameter specs
# ---------------------------------------------------------------------------------------------

#: rclpy's parameter type names (``rclpy.Parameter.Type``) by the Python type of a default.
_TYPES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


def type_of(value):
    """The ROS parameter type of ``value``: 'double', 'string_array', ... (bool before int: bool is an int)."""
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError('an empty list has no ROS parameter type: give one element')
        return _TYPES[type(value[0])] + '_array'
    return _TYPES[type(value)]


def value_text(value):
    """A value as --help and the docs tables show it: lists with their strings quoted (``['']``)."""
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(repr(v) if isinstance(v, str) else value_text(v) for v in value) + ']'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value)


@dataclasses.dataclass(frozen=True)
class Param:
    """One node parameter: type (that of ``default``), default, description, range or choices, read-only, validator.

    :param range: ``(from, to)`` inclusive, of a 'double' or 'integer' parameter (rclpy enforces it too)
    :param choices: the allowed values of a 'string' parameter
    :param read_only: set at start-up only; every other parameter may change while the node runs (live)
    :param validator: ``validator(value)`` raises ValueError saying what is allowed (rules beyond range and choices)
    """
    name: str
    default: object
    description: str
    range: Optional[tuple] = None
    choices: Optional[tuple] = None
    read_only: bool = False
    validator: Optional[Callable] = None

    def __post_init__(self):
        if self.range is not None and self.type not in ('double', 'integer'):
            raise TypeError(f'{self.name}: a range needs a double or integer parameter, not {self.type}')
        if self.choices is not None and self.default not in self.choices:
            raise ValueError(f'{self.name}: default {self.default!r} is not one of {self.choices}')

    @property
    def type(self):
        return type_of(self.default)

    def with_default(self, default):
        """The same parameter with another default (a node whose usual value differs)."""
        return dataclasses.replace(self, default=default)

    def check(self, value):
        """ValueError (saying what is allowed) unless ``value`` is in range, one of the choices and valid."""
        if self.choices is not None and value not in self.choices:
            raise ValueError(f'{self.name} must be one of {self.choices}, got {value!r}')
        if self.range is not None:
            low, high = self.range
            if not low <= value <= high:  # NaN is in no range
                raise ValueError(f'{self.name} must be in [{low:g}, {high:g}], got {value!r}')
        if self.validator is not None:
            self.validator(value)

    def notes(self):
        """'range [a, b]', 'one of ...' and 'read-only' or 'live', as --help and the tables say them."""
        notes = []
        if self.range is not None:
            text = '{:g}' if self.type == 'double' else '{}'
            notes.append('range [' + ', '.join(text.format(v) for v in self.range) + ']')
        if self.choices is not None:
            notes.append('one of ' + ', '.join(f"'{c}'" for c in self.choices))
        notes.append('read-only' if self.read_only else 'live')
        return notes


class ParamSpec:
    """A node's parameters, in declaration order, and an optional rule across them.

    :param check: ``check(values)`` with ``values`` = ``{name: value}`` of every parameter; raises
        ValueError saying what is allowed (e.g. ``a_f * sample_time < 1``)
    """

    def __init__(self, params, check=None):
        self.params = tuple(params)
        self.by_name = {p.name: p for p in self.params}
        if len(self.by_name) != len(self.params):
            raise ValueError('a parameter is listed twice')
        self.cross_check = check

    @property
    def names(self):
        return tuple(self.by_name)

    @property
    def live(self):
        """The parameters that may change while the node runs."""
        return tuple(p.name for p in self.params if not p.read_only)

    def defaults(self):
        return {p.name: p.default for p in self.params}

    def check(self, values):
        """Every parameter's own rules, then the rule across them; ValueError names the first broken one."""
        for p in self.params:
            p.check(values[p.name])
        if self.cross_check is not None:
            self.cross_check(values)

    def help_lines(self):
        """``--help``'s parameter lines."""
        return [f'  {p.name} = {p.default!r} ({", ".join(p.notes())})\n      {p.description}'
                for p in self.params]

    def table(self):
        """The README/docs parameter table (Markdown)."""
        lines = ['| parameter | default | description |', '|---|---|---|']
        for p in self.params:
            description = p.description.replace('|', '\\|')
            lines.append(f'| `{p.name}` | `{value_text(p.default)}` | {description} ({", ".join(p.notes())}) |')
        return '\n'.join(lines)


#: The two protocols of every node (docs/protocol.md).
MODES = ('lockstep', 'realtime')
#: Real time: answer each input at once ('event') or on an own wall-clock timer ('timer').
TRIGGERS = ('event', 'timer')

# The parameters several nodes declare: one spec each, imported by the nodes.
MODE = Param('mode', 'lockstep', "'lockstep': one sample per message of the loop, the simulator owns /clock (the same "
             "numbers every run); 'realtime': the wall clock (docs/protocol.md)", choices=MODES, read_only=True)
SAMPLE_TIME = Param('sample_time', 0.001, 'Ts: the sample time of the loop, s', range=(1e-6, 1.0), read_only=True)
LOCKSTEP_STALE_TIMEOUT = Param('lockstep_stale_timeout', 1.0, 'lockstep: no input for this long (wall clock, s) is '
                               'reported stale in /diagnostics (the loop is paused, nothing moves)',
                               range=(1e-3, 3600.0))
DIAGNOSTICS_PERIOD = Param('diagnostics_period', 1.0, 'period of /diagnostics (wall clock), s', range=(0.01, 60.0),
                           read_only=True)
REALTIME_TRIGGER = Param('realtime_trigger', 'event', "realtime: 'event' (answer each input at once) or 'timer' "
                         '(own wall-clock timer at sample_time)', choices=TRIGGERS, read_only=True)
SERIALIZED_IO = Param('serialized_io', True, "the loop's streams in and out as CDR bytes (joint_state_cdr, raw "
                      'subscriptions); false: rclpy message objects (the reference path, same bytes on the wire)',
                      read_only=True)
START_BARRIER = Param('start_barrier', [''], "lockstep: 'topic:N' entries: the first message on this node's output "
                      'topic waits until its writer has matched N subscribers (the simulator holds sample 0 until the '
                      "other entries' topics have N subscribers in the graph; the other nodes ignore them)",
                      read_only=True, validator=parse_barrier)


# ---------------------------------------------------------------------------------------------
# params files
# ---------------------------------------------------------------------------------------------

class NodeEntry:
    """One ``<node key>: {ros__parameters: {...}}`` entry: ``key`` as rcl spells it (``/ns/node``)."""

    def __init__(self, key, params):
        self.key, self.params = key, params  # params: {dotted name: value}

    def __repr__(self):
        return f'NodeEntry({self.key!r}, {self.params!r})'


def _type_name(value):
    return {list: 'a list', dict: 'a mapping', type(None): 'nothing'}.get(type(value), f'the value {value!r}')


def _flatten(params, prefix, out):
    """Nested mappings under ros__parameters are dotted parameter names, as in rcl."""
    for name, value in params.items():
        full = f'{prefix}{name}'
        if isinstance(value, dict) and value:
            _flatten(value, full + '.', out)
        else:
            out[full] = value


def _entries(mapping, prefix, where):
    """Walk node-name levels down to each ``ros__parameters``; raises ParamsError where rcl would fail."""
    entries = []
    if PARAMS_KEY in mapping:
        if not prefix:
            raise ParamsError(f'{where}: {PARAMS_KEY} needs a node name above it (NODE: {{{PARAMS_KEY}: ...}})')
        others = [str(k) for k in mapping if k != PARAMS_KEY]
        if others:
            raise ParamsError(f'{where}: node {prefix} has {PARAMS_KEY} and also {", ".join(others)} beside it')
        params = mapping[PARAMS_KEY]
        if not isinstance(params, dict):
            raise ParamsError(f'{where}: {PARAMS_KEY} of {prefix} must be a mapping of parameter names to '
                              f'values, got {_type_name(params)}')
        flat = {}
        _flatten({str(k): v for k, v in params.items()}, '', flat)
        return [NodeEntry(prefix if prefix.startswith('/') else '/' + prefix, flat)]
    for key, value in mapping.items():
        name = f'{prefix}/{key}' if prefix else str(key)
        if not isinstance(value, dict):
            place = f' under {prefix}' if prefix else ''
            raise ParamsError(f'{where}: {key}{place} holds {_type_name(value)} outside {PARAMS_KEY} (expected '
                              f'NODE: {{{PARAMS_KEY}: {{NAME: VALUE}}}})')
        entries += _entries(value, name, where)
    return entries


def read_params_file(path):
    """The node entries of a ``--params-file``; ParamsError (naming the file) if rcl could not use it."""
    where = f'params file {path}'
    try:
        with open(path, encoding='utf-8') as f:
            docs = list(yaml.safe_load_all(f))
    except OSError as exc:
        raise ParamsError(f'{where}: {exc.strerror or exc}') from None
    except UnicodeDecodeError as exc:
        raise ParamsError(f'{where}: not UTF-8 text ({exc.reason})') from None
    except yaml.YAMLError as exc:
        raise ParamsError(f'{where}: not valid YAML: {_yaml_problem(exc)}') from None
    entries = []
    for doc in docs:  # rcl reads every document of the file
        if doc is None:
            continue
        if not isinstance(doc, dict):
            raise ParamsError(f'{where}: expected node names as keys (NODE: {{{PARAMS_KEY}: {{NAME: VALUE}}}}), '
                              f'got {_type_name(doc)}')
        entries += _entries(doc, '', where)
    return entries


def _yaml_problem(exc):
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None) or str(exc)
    text = ' '.join(str(problem).split())
    return f'{text} (line {mark.line + 1}, column {mark.column + 1})' if mark is not None else text


# ---------------------------------------------------------------------------------------------
# -p rules
# ---------------------------------------------------------------------------------------------

class ParamRule:
    """``-p [NODE:]NAME:=VALUE``; ``key`` is ``/**`` (every node) without a node prefix."""

    def __init__(self, rule, key, name, value):
        self.rule, self.key, self.name, self.value = rule, key, name, value


def parse_param_rule(rule):
    """Parse a ``-p`` rule as rcl does (its value is YAML); ParamsError if rcl would refuse it."""
    head, sep, text = rule.partition(':=')
    if not sep or not head:
        raise ParamsError(f"-p {rule!r}: expected NAME:=VALUE, e.g. -p 'lambda_dot_d:=2.0'")
    node, _, name = head.rpartition(':')
    if not name:
        raise ParamsError(f"-p {rule!r}: expected NAME:=VALUE, e.g. -p 'lambda_dot_d:=2.0'")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParamsError(f'-p {rule!r}: the value is not valid YAML: {_yaml_problem(exc)}') from None
    key = ('/' + node.lstrip('/')) if node else '/**'
    return ParamRule(rule, key, name, value)


# ---------------------------------------------------------------------------------------------
# matching against the node
# ---------------------------------------------------------------------------------------------

def key_matches(key, fqn):
    """True if a params file key (``/ns/node``, ``/**``, ``/*/node`` ...) applies to the node ``fqn``.

    As rclpy: ``/*`` becomes ``(/\\w+)``, so ``/**`` becomes ``(/\\w+)*``, and the whole name must match.
    """
    key = key if key.startswith('/') else '/' + key
    try:
        return re.fullmatch(key.replace('/*', r'(/\w+)'), fqn) is not None
    except re.error:
        return False


def is_shared_key(key):
    """A key that names no node of its own (``/**``, ``/ns/*``): its values may be meant for other nodes."""
    return key.endswith('/*') or key.endswith('/**') or key in ('*', '**')


def _unknown_names(names, declared):
    parts = []
    for name in names:
        close = difflib.get_close_matches(name, declared, n=1)
        parts.append(f"{name!r} (did you mean {close[0]!r}?)" if close else repr(name))
    return ', '.join(parts)


def check_against_node(files, rules, fqn, declared):
    """Compare what applies to the node ``fqn`` with the parameters it ``declared``.

    :param files: ``[(path, [NodeEntry, ...]), ...]`` as :func:`read_params_file` returns them
    :param rules: ``[ParamRule, ...]`` from :func:`parse_param_rule`
    :returns: ``(errors, warnings)``, lists of one-line messages: an unknown parameter name under a key
        that names this node (or in a ``-p`` rule) is an error; a file with no entry for the node,
        and unknown names under a shared key (``/**``), are warnings
    """
    declared = sorted(declared)
    errors, warnings = [], []
    for path, entries in files:
        matching = [e for e in entries if key_matches(e.key, fqn)]
        if not matching:
            keys = ', '.join(e.key for e in entries) or 'none'
            hint = ''
            node_name = fqn.rsplit('/', 1)[-1]
            if any(e.key.rsplit('/', 1)[-1] == node_name for e in entries):
                hint = f' (/**/{node_name} matches it in any namespace)'
            warnings.append(f'params file {path} has no entry for {fqn} (its keys: {keys}){hint}: '
                            'none of its values apply to this node')
        for entry in matching:
            unknown = [name for name in entry.params if name not in declared]
            if not unknown:
                continue
            message = (f'params file {path}, key {entry.key}: {fqn} has no parameter '
                       f'{_unknown_names(unknown, declared)}')
            (warnings if is_shared_key(entry.key) else errors).append(message)
    for rule in rules:
        if not key_matches(rule.key, fqn):
            warnings.append(f'-p {rule.rule!r}: {rule.key} does not match {fqn}: not applied')
        elif rule.name not in declared:
            errors.append(f'-p {rule.rule!r}: {fqn} has no parameter {_unknown_names([rule.name], declared)}')
    return errors, warnings


def rcl_message(text):
    """rcl's error text on one line, without its source locations (``, at /project/src/parse.c:806``)."""
    text = ' '.join(str(text).split())
    text = re.sub(r',? at /\S+?:\d+', '', text)
    return re.sub(r'^failed to initialize rcl: ', '', text).strip().rstrip(',')

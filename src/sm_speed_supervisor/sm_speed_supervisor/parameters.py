"""The supervisor node's parameters and topics: the one spec its declaration, checks, --help and tables come from.

No rclpy: ``ros_io.declare_parameters`` declares ``SPEC`` on the node; ``tools/param_tables.py`` writes
the README's tables from it.
"""

import importlib.util

from sm_runtime import validation
from sm_runtime.liveness import DEFAULT_STALE_SAMPLES, DEFAULT_STOP_SAMPLES, MIN_STALE_SAMPLES, resolve_stale_timeout
from .pairing import JUMP_SAMPLES
from sm_runtime.params_check import (DIAGNOSTICS_PERIOD, LOCKSTEP_STALE_TIMEOUT, MODE, REALTIME_TRIGGER, SAMPLE_TIME,
                           START_BARRIER, Param, ParamSpec)
from .supervision import DEFAULT_OVERRIDE_RISE_S
from .supervisor import DEFAULT_SIGMA_BOUNDARY, DEFAULT_SIGMA_TOLERANCE, SWITCHING_LAWS, check_parameters


def check_joint_names(names):
    """[''] (or []): learnt from the first pair; else distinct non-empty names (an empty or repeated one
    could never match a pair)."""
    if list(names) not in ([], ['']):
        validation.check_names('joint_names', names)


#: ``override_type``: the message types ``speed_override`` takes, and the field that holds s.
OVERRIDE_TYPES = {'std_msgs/msg/Float64': 'data', 'control_msgs/msg/SpeedScalingFactor': 'factor'}


def check_override_type(value):
    """control_msgs is optional (a system ROS 2 has it, the PyPI wheels do not)."""
    if value.startswith('control_msgs/') and importlib.util.find_spec('control_msgs') is None:
        raise ValueError(f'override_type {value} needs control_msgs, which is not installed here')


def check_supervisor(values):
    """The rules across parameters: the core's (``a_f * sample_time < 1``, ...) and the stale timeout's (> 2 Ts)."""
    check_parameters(values['a_f'], values['sample_time'], values['lambda_dot_d'], values['sigma_tolerance'])
    resolve_stale_timeout(values['stale_timeout'], values['sample_time'])


SPEC = ParamSpec([
    MODE,
    SAMPLE_TIME,
    Param('a_f', 5.0, 'filter bandwidth of eq. (19)/(22), rad/s (> 0; a_f * sample_time < 1)', range=(1e-9, 1e6)),
    Param('lambda_dot_d', 5.0, 'desired path speed lambda_dot_d, 1/s (> 0)', range=(1e-9, 1e6)),
    Param('sigma_tolerance', DEFAULT_SIGMA_TOLERANCE, 'what counts as sigma = 0 in eq. (17), rad/s', range=(0.0, 1e3)),
    Param('switching', 'paper', "switching law: 'paper' (eq. 17) or 'smooth' (u = sat(1 - |sigma|_inf / "
          'sigma_boundary), docs/smooth_switching.md)', choices=SWITCHING_LAWS, read_only=True),
    Param('sigma_boundary', DEFAULT_SIGMA_BOUNDARY, "switching 'smooth': the boundary layer's width, rad/s",
          range=(1e-12, 1e3), read_only=True),
    Param('stale_timeout', 0.0, 'realtime: no pair for this long (s) is stale: the path speed ramps to 0 '
          f'(max_deceleration); 0 means {DEFAULT_STALE_SAMPLES} x sample_time; else must be > '
          f'{MIN_STALE_SAMPLES} x sample_time', range=(0.0, 60.0)),
    Param('max_deceleration', 0.0, 'the path speed falls at most this fast when the node stops it (realtime: '
          'stale input, shutdown; both modes: the speed override and ~/pause), path units/s^2; 0 means lambda_dot_d / '
          f'({DEFAULT_STOP_SAMPLES} x sample_time) (a stop in {DEFAULT_STOP_SAMPLES} samples)', range=(0.0, 1e12)),
    Param('override_acceleration', 0.0, 'the speed override raises lambda_dot_d * s at most this fast, path '
          f'units/s^2 (docs/override.md); 0 means lambda_dot_d / {DEFAULT_OVERRIDE_RISE_S:g} s', range=(0.0, 1e12)),
    Param('override_type', 'std_msgs/msg/Float64', 'the message type of speed_override; '
          "'control_msgs/msg/SpeedScalingFactor' (its factor) where control_msgs is installed (untested here)",
          choices=tuple(OVERRIDE_TYPES), read_only=True, validator=check_override_type),
    LOCKSTEP_STALE_TIMEOUT,
    Param('stamp_window', 0.0, 'realtime, opt-in: inputs stamped farther than this (s) from the steady, the '
          'system and the ROS clock are rejected (stamp_window), the WARN says which time base the stamps seem '
          'to use; 0: no check (stamps are judged by their own rhythm only)', range=(0.0, 1e9)),
    Param('stamp_jump', JUMP_SAMPLES, 'a stamp more than this many median periods of the recent pair stamps '
          'after the last pair is held as suspect: discarded (counted) if the next pair continues the '
          'earlier rhythm, followed if the next pair continues from it', range=(2, 10**9), read_only=True),
    Param('stamp_jump_time', 0.0, 'the jump window as stamp time, s, instead of stamp_jump (0: stamp_jump '
          'median periods)', range=(0.0, 1e9), read_only=True),
    Param('joint_names', [''], "joint names both inputs must carry, in order; [''] means: those of the "
          'first accepted pair', read_only=True, validator=check_joint_names),
    Param('input_limit', 1e6, 'inputs with a |joint speed| above this (rad/s) are rejected as absurd',
          range=(1e-6, 1e300)),
    DIAGNOSTICS_PERIOD,
    REALTIME_TRIGGER,
    Param('consumer_settle_time', 0.3, 'realtime: after a new consumer (a path_speed subscriber that also '
          'publishes joint_speed_desired: the controller) matches, hold the path speed at 0 this long (s; its '
          'side of the match may lag), then ramp f_SM from 0; monitors are not consumers',
          range=(0.0, 10.0), read_only=True),
    Param('state_decimation', 1, 'realtime: publish supervisor_state every N-th pair only (lock-step: '
          'every one)', range=(1, 1000000), read_only=True),
    START_BARRIER,
], check=check_supervisor)

TOPICS = [('sub', 'joint_speed_desired', 'sensor_msgs/msg/JointState (velocity = q_dot_d)'),
          ('sub', 'joint_speed_saturated', 'sensor_msgs/msg/JointState (velocity = q_dot_ds)'),
          ('sub', 'speed_override', "std_msgs/msg/Float64 (the operator's s in [0, 1]; override_type)"),
          ('sub', 'speed_override_stamped', "sensor_msgs/msg/JointState (name ['speed_override'], position = [s], "
           'in force from the pair of its stamp)'),
          ('srv', '~/pause', 'std_srvs/srv/SetBool (true: s ramps to 0; false: back)'),
          ('pub', 'path_speed', 'std_msgs/msg/Float64 (lambda_dot, 1/s)'),
          ('pub', 'path_speed_stamped', "sensor_msgs/msg/JointState (stamp of the answered pair, name ['lambda'], "
           'velocity = [lambda_dot])'),
          ('pub', 'supervisor_state', 'sensor_msgs/msg/JointState (position = f_sm, u, lambda_dot, sigma/<joint>...)'),
          ('pub', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]

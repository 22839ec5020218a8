"""The controller node's parameters and topics: the one spec its declaration, checks, --help and tables come from.

No rclpy: ``ros_io.declare_parameters`` declares ``SPEC`` on the node; ``tools/param_tables.py`` writes
docs/nodes.md's tables from it.
"""

import math

from puma_description import kinematics
from sm_runtime import validation
from sm_runtime.params_check import (DIAGNOSTICS_PERIOD, LOCKSTEP_STALE_TIMEOUT, MODE, REALTIME_TRIGGER,
                                     SAMPLE_TIME, SERIALIZED_IO, START_BARRIER, Param, ParamSpec)

from .control import SATURATION_MODES
from .path import ORIENTATIONS
from .path_speed_input import DEFAULT_STOP_SAMPLES

PATH_SPEED_SOURCES = ('topic', 'constant')


def check_joint_names(names):
    validation.check_names('joint_names', names, kinematics.N_JOINTS)


def check_joint_speed_max(values):
    if len(values) != kinematics.N_JOINTS:
        raise ValueError(f'joint_speed_max needs {kinematics.N_JOINTS} values (one per joint, > 0), got {list(values)}')


def check_joint_speed_min(values):
    if list(values) != [0.0] and len(values) != kinematics.N_JOINTS:
        raise ValueError(f'joint_speed_min needs {kinematics.N_JOINTS} values (one per joint, < 0) or [0.0], '
                         f'got {list(values)}')


def check_joint_acceleration_max(values):
    accel = list(values)
    if accel != [0.0] and (len(accel) not in (1, kinematics.N_JOINTS) or not all(
            math.isfinite(a) and a > 0.0 for a in accel)):
        raise ValueError(f'joint_acceleration_max needs 1 or {kinematics.N_JOINTS} values > 0 rad/s^2, or [0.0] '
                         f'(no acceleration limit), got {accel}')


def check_controller(values):
    """The rule across parameters: an acceleration limit needs a saturation stage."""
    if list(values['joint_acceleration_max']) != [0.0] and values['saturation'] == 'none':
        raise ValueError("joint_acceleration_max needs a saturation stage: saturation 'direct' or 'directional'")


SPEC = ParamSpec([
    MODE,
    SAMPLE_TIME,
    Param('path_start', [0.58, -0.15, 0.14, 0.0, math.pi, 0.0],
          'p_ref(0) = [x y z alpha beta gamma] of the helix (eq. 25), m and rad', read_only=True),
    Param('path_orientation', 'constant', 'orientation profile (eq. 26)', choices=ORIENTATIONS, read_only=True),
    Param('lambda_end', 2.0 * math.pi, 'lambda at the end of the path', range=(1e-6, 1e6), read_only=True),
    Param('gain', 10.0, 'Kp of the position loop C_p, 1/s', range=(0.0, 1e4), read_only=True),
    Param('eps', 1e-5, "eq. (24)'s determinant bound", range=(1e-15, 1.0), read_only=True),
    Param('saturation', 'directional', 'saturation stage', choices=SATURATION_MODES, read_only=True),
    Param('joint_speed_max', [0.5] * 6, 'per-joint maximum speed, rad/s (> 0)', read_only=True,
          validator=check_joint_speed_max),
    Param('joint_speed_min', [0.0], 'per-joint minimum speed, rad/s (< 0); [0.0] means -joint_speed_max',
          read_only=True, validator=check_joint_speed_min),
    Param('joint_acceleration_max', [0.0], 'per-joint acceleration limit, rad/s^2 (> 0), one value for '
          'every joint or one per joint; [0.0]: speed limits only (docs/acceleration_limits.md)', read_only=True,
          validator=check_joint_acceleration_max),
    Param('path_speed_source', 'topic', "'topic': lambda_dot from path_speed (the supervisor); "
          "'constant': constant_path_speed (cases 1-3)", choices=PATH_SPEED_SOURCES, read_only=True),
    Param('constant_path_speed', 2.0 * math.pi / 5.0, 'lambda_dot when path_speed_source is constant, 1/s',
          range=(0.0, 1e3), read_only=True),
    Param('joint_names', list(kinematics.JOINT_NAMES), 'names joint_states must carry (in order); '
          'also the names of the joint speed outputs', read_only=True, validator=check_joint_names),
    Param('position_limit', 1e3, 'joint_states with a |position| above this (rad) are rejected as absurd',
          range=(1e-6, 1e300)),
    Param('path_speed_limit', 1e3, 'path_speed outside [0, this] (1/s) is rejected (lambda held)',
          range=(1e-6, 1e300)),
    Param('stale_timeout', 0.01, 'realtime: joint_states older than this (s) -> zero joint speed command; '
          'path_speed older than this -> lambda_dot ramps to 0 (max_deceleration)', range=(1e-4, 60.0)),
    Param('path_speed_stamped', True, "realtime: lambda_dot from path_speed_stamped (JointState stamped with "
          "the pair it answers; late and missing answers counted in /diagnostics) instead of path_speed "
          '(Float64); lock-step always uses path_speed', read_only=True),
    Param('max_deceleration', 0.0, 'realtime: the lambda_dot in use falls at most this fast (stale or '
          f'falling path speed), 1/s^2; 0: to 0 in {DEFAULT_STOP_SAMPLES} samples from where it starts '
          'falling', range=(0.0, 1e12), read_only=True),
    LOCKSTEP_STALE_TIMEOUT,
    DIAGNOSTICS_PERIOD,
    REALTIME_TRIGGER.with_default('timer'),
    SERIALIZED_IO,
    Param('marker_decimation', 20, 'publish reference_markers (the reference path and the point f(lambda) it '
          'is at, frame base_shoulder) every N-th sample; 0: never', range=(0, 1000000), read_only=True),
    Param('state_decimation', 1, 'realtime: publish controller_state every N-th sample only (lock-step: '
          'every one)', range=(1, 1000000), read_only=True),
    START_BARRIER,
], check=check_controller)

TOPICS = [('sub', 'joint_states', 'sensor_msgs/msg/JointState (position)'),
          ('sub', 'path_speed', 'std_msgs/msg/Float64 (lambda_dot, 1/s; lock-step, or path_speed_stamped false)'),
          ('sub', 'path_speed_stamped', "sensor_msgs/msg/JointState (real time: name ['lambda'], velocity = "
           '[lambda_dot], the stamp of the answered pair)'),
          ('pub', 'joint_speed_desired', 'sensor_msgs/msg/JointState (velocity = q_dot_d)'),
          ('pub', 'joint_speed_saturated', 'sensor_msgs/msg/JointState (velocity = q_dot_ds)'),
          ('pub', 'controller_state', 'sensor_msgs/msg/JointState (position = named values, see STATE_NAMES)'),
          ('pub', 'reference_markers', 'visualization_msgs/msg/MarkerArray (reference path and point, every '
                                       'marker_decimation-th sample)'),
          ('pub', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]

"""The simulator node's parameters and topics: the one spec its declaration, checks, --help and tables come from.

No rclpy: ``ros_io.declare_parameters`` declares ``SPEC`` on the node; ``tools/param_tables.py`` writes
docs/nodes.md's tables from it.
"""

import math

from puma_description import kinematics
from sm_runtime import validation
from sm_runtime.params_check import (DIAGNOSTICS_PERIOD, LOCKSTEP_STALE_TIMEOUT, MODE, SAMPLE_TIME,
                                     SERIALIZED_IO, START_BARRIER, Param, ParamSpec)


def check_joint_names(names):
    validation.check_names('joint_names', names, kinematics.N_JOINTS)


def check_initial_joint_positions(values):
    if len(values) not in (1, kinematics.N_JOINTS):
        raise ValueError(f'initial_joint_positions needs {kinematics.N_JOINTS} values, got {list(values)}')


SPEC = ParamSpec([
    MODE,
    SAMPLE_TIME,
    Param('joint_names', list(kinematics.JOINT_NAMES), 'names in joint_states, one per joint', read_only=True,
          validator=check_joint_names),
    Param('initial_joint_positions', [0.0], 'q(0), rad; [0.0] (one value) means: solve initial_pose '
          'by inverse kinematics instead', read_only=True, validator=check_initial_joint_positions),
    Param('initial_pose', [0.68, -0.25, 0.19, 0.2, math.pi - 0.2, 0.1],
          'p(0) = [x y z alpha beta gamma] (m, rad, roll-pitch-yaw) in the shoulder-height base frame',
          read_only=True),
    Param('ik_config', 'run', 'IK configuration letters: l/r arm, u/d elbow, n/f wrist', read_only=True),
    START_BARRIER,
    Param('start_settle_time', 0.3, 'lockstep: wait this long (wall clock, s) after the barrier holds, '
          'for discovery to finish on the other side', range=(0.0, 10.0), read_only=True),
    Param('command_timeout', 0.01, 'realtime: a command older than this (s) is stale and the joints '
          'stop', range=(1e-4, 10.0)),
    Param('command_limit', 1e6, 'commands with a |joint speed| above this (rad/s) are rejected as absurd',
          range=(1e-6, 1e300)),
    LOCKSTEP_STALE_TIMEOUT,
    DIAGNOSTICS_PERIOD,
    Param('marker_decimation', 20, 'publish robot_markers (the arm and the end-effector path, frame '
          'base_shoulder) every N-th sample; 0: never', range=(0, 1000000), read_only=True),
    SERIALIZED_IO,
    Param('pose_decimation', 1, 'realtime: publish ee_pose every N-th sample only (lock-step: every one)',
          range=(1, 1000000), read_only=True),
])

TOPICS = [('sub', 'joint_speed_command', 'sensor_msgs/msg/JointState (velocity)'),
          ('pub', 'joint_states', 'sensor_msgs/msg/JointState (position, velocity)'),
          ('pub', 'ee_pose', 'geometry_msgs/msg/PoseStamped'),
          ('pub', 'robot_markers', 'visualization_msgs/msg/MarkerArray (arm and end-effector path, every '
                                   'marker_decimation-th sample)'),
          ('pub', '/clock', 'rosgraph_msgs/msg/Clock (lockstep only)'),
          ('pub', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]

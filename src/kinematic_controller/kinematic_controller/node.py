"""``kinematic_controller`` node: Fig. 1's 2-DOF path-tracking controller plus saturation on ROS 2.

Lock-step: sample k is computed when ``joint_states`` stamped k*Ts has arrived and, with
``path_speed_source: topic``, the k-th ``path_speed`` message (the supervisor answers each
sample's joint-speed pair with the path speed of the next sample; sample 0 uses 0, i.e. f_SM(0) = 0).
Real time: a wall-clock timer at ``sample_time`` uses the latest joint state and path speed.
When lambda reaches its end the node logs it, flushes its publishers and exits with code 0.
"""

import math
import sys
from collections import deque

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from puma_sim import kinematics
from sm_speed_supervisor import ros_io

from .control import SATURATION_MODES, KinematicController, Saturation
from .path import ORIENTATIONS, HelixPath

PARAMETERS = [
    ros_io.Param('mode', 'lockstep', "'lockstep' (one sample per joint_states message) or 'realtime' "
                 '(wall-clock timer)', read_only=True),
    ros_io.Param('sample_time', 0.001, 'Ts: controller period and lambda integration step, s',
                 float_range=(1e-6, 1.0), read_only=True),
    ros_io.Param('path_start', [0.58, -0.15, 0.14, 0.0, math.pi, 0.0],
                 'p_ref(0) = [x y z alpha beta gamma] of the helix (eq. 25), m and rad', read_only=True),
    ros_io.Param('path_orientation', 'constant', f'orientation profile: one of {ORIENTATIONS} (eq. 26)',
                 read_only=True),
    ros_io.Param('lambda_end', 2.0 * math.pi, 'lambda at the end of the path', float_range=(1e-6, 1e6),
                 read_only=True),
    ros_io.Param('gain', 10.0, 'Kp of the position loop C_p, 1/s', float_range=(0.0, 1e4), read_only=True),
    ros_io.Param('eps', 1e-5, "eq. (24)'s determinant bound", float_range=(1e-15, 1.0), read_only=True),
    ros_io.Param('saturation', 'directional', f'saturation stage: one of {SATURATION_MODES}', read_only=True),
    ros_io.Param('joint_speed_max', [0.5] * 6, 'per-joint maximum speed, rad/s (> 0)', read_only=True),
    ros_io.Param('joint_speed_min', [0.0], 'per-joint minimum speed, rad/s (< 0); [0.0] means -joint_speed_max',
                 read_only=True),
    ros_io.Param('path_speed_source', 'topic', "'topic': lambda_dot from path_speed (the supervisor); "
                 "'constant': constant_path_speed (cases 1-3)", read_only=True),
    ros_io.Param('constant_path_speed', 2.0 * math.pi / 5.0, 'lambda_dot when path_speed_source is constant, 1/s',
                 float_range=(0.0, 1e3), read_only=True),
]
TOPICS = [('sub', 'joint_states', 'sensor_msgs/msg/JointState (position)'),
          ('sub', 'path_speed', 'std_msgs/msg/Float64 (lambda_dot, 1/s)'),
          ('pub', 'joint_speed_desired', 'sensor_msgs/msg/JointState (velocity = q_dot_d)'),
          ('pub', 'joint_speed_saturated', 'sensor_msgs/msg/JointState (velocity = q_dot_ds)'),
          ('pub', 'controller_state', 'sensor_msgs/msg/JointState (position = named values, see STATE_NAMES)')]
#: Layout of controller_state's position vector.
STATE_NAMES = (['lambda', 'lambda_dot', 'f_dir', 'abs_det']
               + [f'{c}_ref' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')]
               + [f'e_{c}' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')])


class KinematicControllerNode(Node):
    def __init__(self):
        super().__init__('kinematic_controller')
        p = ros_io.declare_all(self, PARAMETERS)
        for key, allowed in (('mode', ros_io.MODES), ('path_speed_source', ('topic', 'constant'))):
            if p[key] not in allowed:
                raise ValueError(f'{key} must be one of {allowed}, got {p[key]!r}')
        self.mode = p['mode']
        q_dot_max = np.array(p['joint_speed_max'], dtype=float)
        q_dot_min = None if list(p['joint_speed_min']) == [0.0] else p['joint_speed_min']
        saturation = Saturation(p['saturation'], q_dot_max, q_dot_min)
        if saturation.q_dot_max.size != kinematics.N_JOINTS:
            raise ValueError(f'joint_speed_max needs {kinematics.N_JOINTS} values, got {q_dot_max.tolist()}')
        path = HelixPath(p['path_start'], p['path_orientation'], lambda_end=p['lambda_end'])
        self.core = KinematicController(path, kinematics, saturation, p['sample_time'], gain=p['gain'], eps=p['eps'])
        self.use_topic = p['path_speed_source'] == 'topic'
        self.constant_speed = p['constant_path_speed']

        self.desired_pub = self.create_publisher(JointState, 'joint_speed_desired', ros_io.STREAM_QOS)
        self.saturated_pub = self.create_publisher(JointState, 'joint_speed_saturated', ros_io.STREAM_QOS)
        self.state_pub = self.create_publisher(JointState, 'controller_state', ros_io.STREAM_QOS)
        self.create_subscription(JointState, 'joint_states', self.on_joint_states, ros_io.STREAM_QOS)
        if self.use_topic:
            self.create_subscription(Float64, 'path_speed', self.on_path_speed, ros_io.STREAM_QOS)
        self.pending_state = None       # lockstep: joint_states waiting for its path speed
        self.path_speeds = deque()      # lockstep: path speeds not yet used, in arrival order
        self.latest_state = None        # realtime
        self.latest_speed = 0.0         # realtime / sample 0
        self.samples = 0
        self.done = False
        self.rejected = 0
        if self.mode == 'realtime':
            self.steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(p['sample_time'], self.on_tick, clock=self.steady)
        self.get_logger().info(f'{self.mode}, saturation {p["saturation"]}, path speed from '
                               f'{"path_speed" if self.use_topic else f"constant {self.constant_speed}"}')

    def on_joint_states(self, msg):
        q = np.asarray(msg.position, dtype=float)
        if q.shape != (kinematics.N_JOINTS,) or not np.all(np.isfinite(q)):
            self.rejected += 1
            self.get_logger().warning(f'joint_states rejected: need {kinematics.N_JOINTS} finite positions, '
                                      f'got {list(msg.position)}', throttle_duration_sec=1.0)
            return
        if self.mode == 'realtime':
            self.latest_state = (ros_io.stamp_to_ns(msg.header.stamp), q)
            return
        self.pending_state = (ros_io.stamp_to_ns(msg.header.stamp), q)
        self.try_step()

    def on_path_speed(self, msg):
        value = float(msg.data)
        if not math.isfinite(value) or value < 0.0:
            self.rejected += 1
            self.get_logger().warning(f'path_speed {value} rejected: must be finite and >= 0', throttle_duration_sec=1.0)
            value = 0.0  # keep the sample count aligned, hold the path
        if self.mode == 'realtime':
            self.latest_speed = value
            return
        self.path_speeds.append(value)
        self.try_step()

    def try_step(self):
        if self.pending_state is None or self.done:
            return
        if not self.use_topic:
            speed = self.constant_speed
        elif self.samples == 0:
            speed = 0.0
        elif self.path_speeds:
            speed = self.path_speeds.popleft()
        else:
            return  # the supervisor's answer for this sample is not here yet
        stamp_ns, q = self.pending_state
        self.pending_state = None
        self.step(stamp_ns, q, speed)

    def on_tick(self):
        if self.latest_state is None or self.done:
            return
        speed = self.latest_speed if self.use_topic else self.constant_speed
        self.step(self.latest_state[0], self.latest_state[1], speed)

    def step(self, stamp_ns, q, lambda_dot):
        if self.core.finished:
            self.finish()
            return
        out = self.core.step(q, lambda_dot)
        self.samples += 1
        self.desired_pub.publish(ros_io.joint_state(stamp_ns, kinematics.JOINT_NAMES, velocity=out.q_dot_d))
        self.saturated_pub.publish(ros_io.joint_state(stamp_ns, kinematics.JOINT_NAMES, velocity=out.q_dot_ds))
        values = np.concatenate([[out.lam, out.lambda_dot, out.f_dir, out.abs_det], out.p_ref, out.error])
        self.state_pub.publish(ros_io.joint_state(stamp_ns, STATE_NAMES, position=values))

    def finish(self):
        self.get_logger().info(f'lambda reached {self.core.lam:.6f} after {self.samples} samples: done')
        for pub in (self.desired_pub, self.saturated_pub, self.state_pub):
            pub.wait_for_all_acked(Duration(seconds=2.0))
        self.done = True


HELP = ros_io.help_text('kinematic_controller', __doc__.strip().splitlines()[0], TOPICS, PARAMETERS)


def main(args=None):
    sys.exit(ros_io.run_node(KinematicControllerNode, args, HELP))


if __name__ == '__main__':
    main()

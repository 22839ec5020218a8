"""An independent joint-speed controller process beside the real supervisor (robot-side tests; not a test module).

Each sample k it publishes ``joint_speed_desired`` q_dot_d = GAIN * lambda_dot (the newest path_speed) and
``joint_speed_saturated`` q_dot_ds = min(q_dot_d, LIMIT), one joint, stamped k * Ts (``--lockstep``) or
with CLOCK_MONOTONIC (real time). So the path speed rides on ``LIMIT / GAIN`` once the supervisor slides.
Real time: an own wall-clock timer at ``--sample-time``. Lock-step: pair k+1 is sent when the answer to
pair k arrived (the first once the supervisor subscribes), ``--samples`` pairs, then it exits 0.
"""

import argparse
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from sm_runtime import ros_io

GAIN = 1.0
LIMIT = 0.8


def pair(lambda_dot):
    """(q_dot_d, q_dot_ds) for the path speed the controller uses this sample."""
    q_dot_d = GAIN * lambda_dot
    return [q_dot_d], [min(q_dot_d, LIMIT)]


def main(argv=None):
    parser = argparse.ArgumentParser(prog='robot_controller', description=__doc__)
    parser.add_argument('--sample-time', type=float, default=0.004)
    parser.add_argument('--lockstep', action='store_true')
    parser.add_argument('--samples', type=int, default=3000)
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('robot_controller')
    pubs = [node.create_publisher(JointState, t, ros_io.STREAM_QOS)
            for t in ('joint_speed_desired', 'joint_speed_saturated')]
    state = {'lambda_dot': 0.0, 'k': 0, 'answers': 0}

    def send():
        desired, saturated = pair(state['lambda_dot'])
        stamp = state['k'] * ros_io.seconds_to_ns(args.sample_time) if args.lockstep else time.monotonic_ns()
        pubs[0].publish(ros_io.joint_state(stamp, ['j1'], velocity=desired))
        pubs[1].publish(ros_io.joint_state(stamp, ['j1'], velocity=saturated))
        state['k'] += 1

    def on_speed(msg):
        state['lambda_dot'] = msg.data
        state['answers'] += 1
        if args.lockstep and state['k'] < args.samples:
            send()

    node.create_subscription(Float64, 'path_speed', on_speed, ros_io.STREAM_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    if args.lockstep:
        while not all(p.get_subscription_count() for p in pubs):
            executor.spin_once(timeout_sec=0.01)
        send()
        while state['answers'] < args.samples:
            executor.spin_once(timeout_sec=0.1)
    else:
        node.create_timer(args.sample_time, send, clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            executor.spin()
        except KeyboardInterrupt:
            pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

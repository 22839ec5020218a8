#!/usr/bin/env python3
"""The planar arm of use_from_python.py as a ROS 2 node, with the real sm_speed_supervisor node beside it.

The loop (arm, line, resolved rate, clipping, plant) is ``PlanarArmLoop`` of use_from_python.py;
only the path speed comes from elsewhere: each sample k it publishes q_dot_d and q_dot_ds as
sensor_msgs/JointState (velocity field, stamp k*Ts, names shoulder/elbow) on ``qd_desired`` and
``qd_clipped``, waits for the supervisor's k-th std_msgs/Float64 on ``lambda_rate`` (its
lambda_dot(k+1)), and goes on until lambda = 1. Sample 0 uses lambda_dot = 0. Then it prints the
same summary as use_from_python.py and exits 0 (1 if the supervisor stops answering).

Two terminals (see the README):
    tools/run python -m sm_speed_supervisor.node --ros-args --params-file examples/supervisor.yaml \\
        -r __ns:=/arm -r joint_speed_desired:=qd_desired -r joint_speed_saturated:=qd_clipped \\
        -r path_speed:=lambda_rate
    tools/run python examples/planar_arm_node.py --ros-args -r __ns:=/arm
"""

import argparse
import json
import sys
import time

import numpy as np

from use_from_python import TS, PlanarArmLoop, summary

JOINT_NAMES = ['shoulder', 'elbow']


def main(argv=None):
    import rclpy
    import rclpy.utilities
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--lambda-dot-d', type=float, default=1.0,
                        help="lambda_dot_d for the eq. (23) band in the summary; set the supervisor's to the same")
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='give up when the supervisor does not appear or answer for this long, s')
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    # The supervisor's QoS on every stream (reliable, volatile, keep last 100): nothing is lost.
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                     history=HistoryPolicy.KEEP_LAST, depth=100)
    rclpy.init(args=argv)
    node = rclpy.create_node('planar_arm')
    pub_d = node.create_publisher(JointState, 'qd_desired', qos)
    pub_s = node.create_publisher(JointState, 'qd_clipped', qos)
    answers = []
    sub = node.create_subscription(Float64, 'lambda_rate', lambda msg: answers.append(msg.data), qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin_until(condition, timeout, what):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f'no {what} within {timeout:.0f} s: is sm_speed_supervisor running, '
                                   f'in the same namespace, with the topics remapped?')
            executor.spin_once(timeout_sec=0.01)

    def joint_state(k, velocity):
        msg = JointState(name=JOINT_NAMES, velocity=[float(v) for v in velocity])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * round(TS * 1e9), 1_000_000_000)
        return msg

    code = 0
    try:
        spin_until(lambda: pub_d.get_subscription_count() and pub_s.get_subscription_count()
                   and sub.get_publisher_count(), args.timeout, 'supervisor')
        arm = PlanarArmLoop(args.lambda_dot_d)
        lambda_dot, k = 0.0, 0          # f_SM(0) = 0: the path waits for the supervisor
        while not arm.finished:
            q_dot_d, q_dot_ds = arm.step(lambda_dot)
            pub_d.publish(joint_state(k, q_dot_d))   # a pair: same stamp, same names
            pub_s.publish(joint_state(k, q_dot_ds))
            spin_until(lambda: len(answers) > k, args.timeout, f'path speed for sample {k}')
            lambda_dot = answers[k]                  # lambda_dot(k+1)
            k += 1
        result = summary(arm.result())
        if args.json:
            print(json.dumps(result), flush=True)
        else:
            print(f"lambda reached {result['final_lambda']:.4f} in {result['time_s']:.3f} s "
                  f"(mean lambda_dot {result['mean_lambda_dot']:.3f} 1/s); peak |q_dot_ds| "
                  f"{np.round(result['max_abs_q_dot_ds'], 4).tolist()} rad/s, limits {result['limit']}; "
                  f"largest path error {result['max_path_error_m'] * 1000:.2f} mm", flush=True)
    except TimeoutError as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 1
    except KeyboardInterrupt:
        code = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())

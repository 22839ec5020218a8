#!/usr/bin/env python3
"""The foreign-robot test's controller process: Panda resolved-rate controller + integrator plant as an rclpy node.

Lock-step with the supervisor, one sample at a time: publish q_dot_d and q_dot_ds of sample k
(sensor_msgs/JointState, velocity field, stamp k*Ts, joint names panda_joint1..7) on
``desired_joint_velocity`` and ``limited_joint_velocity``, wait for the k-th std_msgs/Float64 on
``path_rate`` (the supervisor's lambda_dot(k+1)), integrate, repeat until lambda reaches 2 pi.
Sample 0 uses lambda_dot = 0. Then it writes every sample to ``--out`` (.npz) and exits 0; if the
supervisor stops answering it exits 1.

    python -m support.foreign_robot.panda_node --out FILE.npz [--sample-time TS] [--answer-timeout S]
        [--ros-args -r __ns:=/panda ...]
"""

import argparse
import sys

import numpy as np


def parse(argv):
    import rclpy.utilities
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--out', required=True, help='where to write the per-sample log (.npz)')
    parser.add_argument('--sample-time', type=float, default=0.002, help='Ts, s (default 0.002)')
    parser.add_argument('--answer-timeout', type=float, default=30.0,
                        help='give up when the supervisor does not answer for this long, s')
    return parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = parse(argv)
    if not args.sample_time > 0.0:
        print(f'error: --sample-time must be > 0 s, got {args.sample_time}', file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from sm_runtime import ros_io
    from support.foreign_robot.panda_core import JOINT_NAMES, PandaController, stack
    from support.waits import START_TIMEOUT, matched, spin_until

    controller = PandaController(args.sample_time)
    rclpy.init(args=argv)
    node = rclpy.create_node('panda_resolved_rate')
    pub_d = node.create_publisher(JointState, 'desired_joint_velocity', ros_io.STREAM_QOS)
    pub_s = node.create_publisher(JointState, 'limited_joint_velocity', ros_io.STREAM_QOS)
    answers = []
    sub = node.create_subscription(Float64, 'path_rate', lambda m: answers.append(m.data), ros_io.STREAM_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        spin_until(executor, matched([pub_d, pub_s], [sub]), START_TIMEOUT, 'matching the supervisor')
        samples, lambda_dot = [], 0.0
        ts_ns = ros_io.seconds_to_ns(args.sample_time)
        while not controller.finished:
            sample = controller.step(lambda_dot)
            samples.append(sample)
            k = len(samples) - 1
            for attempt in range(3 if k == 0 else 1):  # sample 0 again if discovery lost it (a repeat is ignored)
                pub_d.publish(ros_io.joint_state(k * ts_ns, JOINT_NAMES, velocity=sample['q_dot_d']))
                pub_s.publish(ros_io.joint_state(k * ts_ns, JOINT_NAMES, velocity=sample['q_dot_ds']))
                try:
                    spin_until(executor, lambda: len(answers) > k, args.answer_timeout if k else 2.0,
                               f'the answer to sample {k}')
                    break
                except TimeoutError:
                    if k or attempt == 2:
                        raise
            lambda_dot = answers[k]
        log = stack(samples)
        log['answers'] = np.array(answers)
        log['lambda_end'] = np.array(controller.lam)
        np.savez(args.out, **log)
        node.get_logger().info(f'{len(samples)} samples, lambda = {controller.lam:.6f}')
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

"""The supervisor node alone beside a controller of this test's own: 7 joints, other names, remapped topics."""

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from sm_runtime import ros_io
from support.processes import start_processes, supervisor_argv
from support.waits import matched, spin_until


NAMES = [f'arm/j{i}' for i in range(7)]
LIMIT = np.array([1.0, 1.0, 0.8, 1.2, 2.0, 2.0, 2.5])
LAMBDA_DOT_D = 4.0
TS = 0.002
A_F = 20.0


@pytest.fixture(scope='module')
def supervisor_process(tmp_path_factory, module_ros_domain):
    group = start_processes(tmp_path_factory.mktemp('dropin'), module_ros_domain)
    proc = group.start('sm_speed_supervisor', supervisor_argv(
        '/robot7', ['joint_speed_desired:=qd_cmd', 'joint_speed_saturated:=qd_limited', 'path_speed:=speed'],
        params={'sample_time': TS, 'a_f': A_F, 'lambda_dot_d': LAMBDA_DOT_D}))
    yield proc
    group.stop_all()


class ToyController:
    """q_dot_d = lambda_dot * tangent, directionality-preserving saturation, one sample per answer."""

    def __init__(self, domain_id):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('toy_controller', namespace='/robot7', context=self.context)
        self.pub_d = self.node.create_publisher(JointState, 'qd_cmd', ros_io.STREAM_QOS)
        self.pub_s = self.node.create_publisher(JointState, 'qd_limited', ros_io.STREAM_QOS)
        self.answers = []
        self.sub = self.node.create_subscription(Float64, 'speed', lambda m: self.answers.append(m.data),
                                                 ros_io.STREAM_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.k = 0

    def wait_until(self, condition, timeout=20.0):
        spin_until(self.executor, condition, timeout, 'an answer from the supervisor')

    def run(self, tangent, samples, lambda_dot=0.0):
        """Run ``samples`` lock-step samples; returns (lambda_dots, max |q_dot_ds_i| / limit_i per sample)."""
        speeds, usage = [], []
        for _ in range(samples):
            q_dot_d = lambda_dot * tangent
            peak = np.max(np.abs(q_dot_d) / LIMIT)
            q_dot_ds = q_dot_d / peak if peak > 1.0 else q_dot_d
            stamp = self.k * 1_000_000
            expected = len(self.answers) + 1
            self.pub_d.publish(ros_io.joint_state(stamp, NAMES, velocity=q_dot_d))
            self.pub_s.publish(ros_io.joint_state(stamp, NAMES, velocity=q_dot_ds))
            self.wait_until(lambda: len(self.answers) >= expected)
            lambda_dot = self.answers[-1]
            speeds.append(lambda_dot)
            usage.append(np.max(np.abs(q_dot_ds) / LIMIT))
            self.k += 1
        return np.array(speeds), np.array(usage)

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def test_slows_when_a_joint_saturates_and_returns_when_none_does(supervisor_process, module_ros_domain):
    toy = ToyController(module_ros_domain)
    try:
        toy.wait_until(matched([toy.pub_d, toy.pub_s], [toy.sub]), timeout=60.0)
        # Joint 3 (limit 0.8) would need 4 * 0.5 = 2 rad/s at lambda_dot_d: the path must slow to 1.6.
        tangent = np.array([0.1, -0.2, 0.5, 0.1, 0.3, -0.4, 0.2])
        speeds, usage = toy.run(tangent, 600)
        settled = speeds[300:]
        assert np.all((speeds >= 0.0) & (speeds <= LAMBDA_DOT_D))
        limit_speed = LIMIT[2] / abs(tangent[2])
        assert np.mean(settled) == pytest.approx(limit_speed, rel=0.03)
        assert np.max(settled) < LAMBDA_DOT_D * 0.5
        # A gentle tangent never saturates: back to lambda_dot_d.
        speeds, usage = toy.run(tangent / 10.0, 600, lambda_dot=speeds[-1])
        assert speeds[-1] == pytest.approx(LAMBDA_DOT_D, rel=1e-3)
        assert np.all(usage <= 1.0 + 1e-12)
    finally:
        toy.close()
    assert supervisor_process.poll() is None, 'the supervisor died'

"""A test-side rclpy node for the whole-graph tests: publishers, recorded subscriptions (arrival time,
message), the latest /diagnostics status of a node, and parameter calls. Its own context, so its own
DDS participant on the test's domain."""

import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState

from sm_runtime import ros_io
from support.waits import spin_until_progress


class Probe:
    """``pub``/``sub`` create a publisher / a recorded subscription once; ``log[topic]`` holds
    (arrival monotonic ns, message)."""

    def __init__(self, domain_id, name='fault_probe', spin_timeout=0.005):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spin_timeout = spin_timeout
        self.pubs, self.log = {}, {}

    @staticmethod
    def qos(topic):
        return ros_io.DIAGNOSTICS_QOS if topic == '/diagnostics' else ros_io.STREAM_QOS

    def pub(self, topic, msg_type=JointState):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(msg_type, topic, self.qos(topic))
        return self.pubs[topic]

    def sub(self, topic, msg_type=JointState):
        self.log[topic] = []
        self.node.create_subscription(msg_type, topic, lambda m: self.log[topic].append((time.monotonic_ns(), m)),
                                      self.qos(topic))
        return self.log[topic]

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=self.spin_timeout)

    def wait_until(self, condition, timeout=30.0, what='condition', progress=None):
        """Spin until ``condition()``; fail after ``timeout`` s, or with ``progress`` (a function) after ``timeout``
        s in which ``progress()`` did not change: a slow run that advances is never cut off by a total."""
        spin_until_progress(self.executor, condition, timeout, what, progress, self.spin_timeout)

    def diagnostics(self, name_part):
        """Key values of the latest /diagnostics status whose name contains ``name_part``, plus
        'message' and 'level'; None if there is none yet."""
        for _, msg in reversed(self.log.get('/diagnostics', [])):
            for status in msg.status:
                if name_part in status.name:
                    return dict({kv.key: kv.value for kv in status.values}, message=status.message,
                                level=status.level)
        return None

    def messages(self, name_part, since=0):
        """The /diagnostics messages of statuses named like ``name_part``, received after ``since``."""
        return [s.message for t, msg in self.log.get('/diagnostics', []) if t > since
                for s in msg.status if name_part in s.name]

    def set_parameters(self, node_name, **values):
        client = AsyncParameterClient(self.node, node_name)
        self.wait_until(client.services_are_ready, what=f'{node_name} parameter services')
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.wait_until(future.done, what='set_parameters')
        return future.result().results

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

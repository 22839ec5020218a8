"""An in-test subscriber node for the replay and recording tests."""

import os
import time

import pytest

from support.processes import START_TIMEOUT


class Listener:
    """In-test node in a private Context: subscribes, counts matched publishers, keeps messages."""

    def __init__(self, domain, use_sim_time=False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        overrides = [Parameter('use_sim_time', Parameter.Type.BOOL, True)] if use_sim_time else []
        self.node = rclpy.create_node('replay_listener', context=self.context, parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages = {}     # topic -> [msg]
        self.now_at = {}       # topic -> [node clock ns when each message arrived]
        self.sent_at = {}      # topic -> [the publisher's source timestamp, ns (its wall clock when it published)]
        self.matched = {}

    def subscribe(self, topic, msg_type, qos=None, then=None):
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        qos = qos or QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
        self.messages[topic], self.now_at[topic], self.sent_at[topic] = [], [], []
        self.matched[topic] = 0

        def on_message(msg, info):
            self.messages[topic].append(msg)
            self.sent_at[topic].append(info['source_timestamp'])
            self.now_at[topic].append(self.node.get_clock().now().nanoseconds)
            if then is not None:
                then(msg)

        def on_matched(status):
            self.matched[topic] = status.current_count
        self.node.create_subscription(msg_type, topic, on_message, qos,
                                      event_callbacks=SubscriptionEventCallbacks(matched=on_matched))

    def received(self):
        """How many messages arrived so far, on every topic: the progress the waits follow."""
        return sum(len(m) for m in self.messages.values())

    def spin_until(self, predicate, timeout, what, proc=None):
        """Spin until ``predicate()``; fail after ``timeout`` s WITHOUT PROGRESS (no message arrived), so a
        slow but advancing run (e.g. thousands of replies on a loaded machine) is never cut off by a total."""
        seen = self.received()
        deadline = time.monotonic() + timeout
        while not predicate():
            if self.received() != seen:
                seen, deadline = self.received(), time.monotonic() + timeout
            elif time.monotonic() > deadline:
                extra = f'\nprocess output:\n{proc.output}' if proc is not None else ''
                pytest.fail(f'no progress for {timeout} s waiting for {what} ({self.received()} messages){extra}')
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def spin_until_quiet(self, quiet=0.5):
        """Spin until no message has arrived for ``quiet`` s: what is in flight is taken. (sm_replay waits for
        reliable readers' acknowledgements before it exits, so their messages are already here; the quiet
        period restarts with every arrival, it never cuts a delivery short.)"""
        seen, until = self.received(), time.monotonic() + quiet
        while time.monotonic() < until:
            self.executor.spin_once(timeout_sec=0.02)
            if self.received() != seen:
                seen, until = self.received(), time.monotonic() + quiet

    def spin_until_exit(self, proc, timeout=START_TIMEOUT):
        self.spin_until(lambda: proc.proc.poll() is not None, timeout, 'sm_replay to finish', proc)
        self.spin_until_quiet()
        return proc.proc.returncode

    def close(self):
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

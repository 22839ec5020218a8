"""Fuzz the supervisor node's input callback in-process, on a real rclpy node: whatever arrives,
every path_speed published (received by a real subscription) is finite and in [0, lambda_dot_d]."""

import math
import os
import time

import pytest
import rclpy
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from sm_runtime import ros_io, stream_io
from sm_speed_supervisor.node import SupervisorNode

NAMES = [f'j{i}' for i in range(6)]
LAMBDA_DOT_DS = (0.5, 2.0, 5.0)   # lambda_dot_d is changed live among these
MAX_LAMBDA_DOT_D = max(LAMBDA_DOT_DS)


class Harness:
    def __init__(self, mode, domain_id):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        overrides = [Parameter('mode', value=mode), Parameter('a_f', value=400.0),  # a_f*Ts = 0.4: f_SM moves fast
                     Parameter('sample_time', value=0.001), Parameter('lambda_dot_d', value=MAX_LAMBDA_DOT_D),
                     Parameter('stale_timeout', value=30.0), Parameter('joint_names', value=NAMES),
                     Parameter('realtime_trigger', value='timer')]  # real time: one path_speed per tick
        self.node = SupervisorNode(context=self.context, parameter_overrides=overrides)
        self.listener = rclpy.create_node('fuzz_listener', context=self.context)
        self.received = []
        self.listener.create_subscription(Float64, 'path_speed', lambda m: self.received.append(m.data),
                                          ros_io.STREAM_QOS)
        # The controller role of the lock-step start handshake: a path_speed subscriber that publishes q_dot_d.
        self.listener.create_publisher(JointState, 'joint_speed_desired', ros_io.STREAM_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.listener)  # the supervisor's own timers are not spun: callbacks are called here
        self.ticks = 0
        hold = self.node.start_hold  # lock-step only
        self.spin_until(lambda: self.node.speed_pub.get_subscription_count() >= 1
                        and (hold is None or not hold.waiting_for()))
        if hold is not None:
            hold.settle_ns = 0  # one process, discovery done; its timer is not spun here to settle
        self.stamp = 0  # a sample counter: no clock is compared with the stamps

    def spin_until(self, condition, timeout=20.0):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, 'timed out'
            self.executor.spin_once(timeout_sec=0.01)

    def drain(self, expected):
        self.spin_until(lambda: len(self.received) >= expected)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.listener.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope='module', params=['lockstep', 'realtime'])
def harness(request, module_ros_domain):
    h = Harness(request.param, module_ros_domain)
    yield h
    h.close()


floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, 1e-12, -1e-12, 1e6, -1e6, 1e7, 1e300, math.nan, math.inf, -math.inf]))
good_speeds = st.lists(st.floats(-10.0, 10.0), min_size=6, max_size=6)
any_speeds = st.one_of(good_speeds, good_speeds, st.lists(floats, max_size=9))
any_names = st.one_of(st.just(NAMES), st.just(NAMES), st.just(NAMES), st.just([]),
                      st.lists(st.sampled_from(NAMES + ['x']), max_size=7))
stamp_moves = st.sampled_from(['next'] * 6 + ['repeat', 'back', 'jump'])
# One op: (kind, payload). 'pair': both halves with the same stamp (sigma = 0 if equal, else not);
# 'half': one input only; 'param': a live lambda_dot_d change (or an invalid one, refused).
pair_op = st.tuples(st.just('pair'), st.tuples(stamp_moves, any_names, any_speeds, any_names, any_speeds,
                                               st.booleans()))
half_op = st.tuples(st.just('half'), st.tuples(stamp_moves, st.integers(0, 1), any_names, any_speeds))
# 'raw': bytes as a raw subscription hands them over: a valid JointState cut short, or garbage after a CDR header.
raw_op = st.tuples(st.just('raw'), st.tuples(st.integers(0, 1), st.binary(max_size=120), st.booleans()))
param_op = st.tuples(st.just('param'), st.sampled_from(LAMBDA_DOT_DS + (0.0, -1.0, math.nan)))
ops = st.lists(st.one_of(pair_op, pair_op, pair_op, half_op, param_op, raw_op), min_size=1, max_size=25)


def next_stamp(h, move):
    if move == 'next':
        h.stamp += 1_000_000
    elif move == 'back':
        h.stamp -= 3_000_000
    elif move == 'jump':
        if h.node.mode == 'realtime':
            return h.stamp + 10**12  # one far stamp, then the earlier rhythm again: discarded (stamp_jump)
        h.stamp += 10**12            # lock-step: the stream goes on from its jump (followed)
    return h.stamp


#: Kinds the random draws reach only now and then (a well-formed pair with a NaN or an absurd speed): every run.
RARE_KINDS = [('pair', ('next', NAMES, [math.nan] + [0.0] * 5, NAMES, [math.nan] + [0.0] * 5, True)),
              ('pair', ('next', NAMES, [1e7] + [0.0] * 5, NAMES, [1e7] + [0.0] * 5, True))]


@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops)
@example(sequence=RARE_KINDS)
def test_published_path_speed_is_always_finite_and_within_bounds(harness, sequence):
    h, node = harness, harness.node
    for kind, payload in sequence:
        if kind == 'param':
            result = node.set_parameters([Parameter('lambda_dot_d', value=payload)])[0]
            assert result.successful == (payload in LAMBDA_DOT_DS), result.reason
        elif kind == 'pair':
            move, names_d, speeds_d, names_s, speeds_s, equal = payload
            stamp = next_stamp(h, move)
            if equal:  # a well-formed pair with sigma = 0 most of the time: f_SM climbs
                names_s, speeds_s = names_d, speeds_d
            node.on_input(stream_io.from_message(ros_io.joint_state(stamp, names_d, velocity=speeds_d)), 0)
            node.on_input(stream_io.from_message(ros_io.joint_state(stamp, names_s, velocity=speeds_s)), 1)
        elif kind == 'raw':
            index, junk, cut = payload
            data = stream_io.JointStateEncoder(NAMES).encode(next_stamp(h, 'next'), velocity=[0.0] * 6)
            node.on_raw_input(data[:len(data) // 2] if cut else b'\x00\x01\x00\x00' + junk, index)
        else:
            move, index, names, speeds = payload
            msg = ros_io.joint_state(next_stamp(h, move), names, velocity=speeds)
            node.on_input(stream_io.from_message(msg), index)
        if node.mode == 'realtime':
            node.runtime.on_tick()
            h.ticks += 1
        assert 0.0 <= node.core.lambda_dot <= node.core.lambda_dot_d
        assert math.isfinite(node.core.f_sm)
    h.drain(node.pairs if node.mode == 'lockstep' else h.ticks)  # one path_speed per pair / per tick
    assert all(math.isfinite(v) and 0.0 <= v <= MAX_LAMBDA_DOT_D for v in h.received)


def test_the_fuzz_reached_full_speed_and_rejected_every_kind(harness):
    """The fuzz above is not vacuous: pairs were answered at high f_SM, and bad input was refused for many reasons."""
    node = harness.node
    if node.mode == 'realtime':
        harness.spin_until(lambda: len(harness.received) > 100)
    assert node.pairs > 100 and len(harness.received) > 100
    assert max(harness.received) > 0.3  # some answers near a lambda_dot_d
    reasons = {r for (_, r), c in node.runtime.monitor.counts.items() if c}
    assert {'empty', 'length', 'names', 'non_finite', 'magnitude', 'stamp_repeated', 'stamp_backwards'} <= reasons
    if node.mode == 'lockstep':  # real time decodes within a budget per window: the fuzz's bursts may exceed it
        assert 'malformed' in reasons
    # Lock-step the stream goes on from each jump (followed), real time it returns to the earlier rhythm (discarded).
    assert node.runtime.pairer.jumps_followed if node.mode == 'lockstep' else 'stamp_jump' in reasons

#!/usr/bin/env python3
"""A real-time SCARA controller of its own (numpy) on a wall-clock timer, beside the sm_speed_supervisor node.

The arm: a 4-axis SCARA (two revolute links in the horizontal plane, a vertical prismatic axis, a
wrist rotation), following a descending circle with a turning wrist, p(lambda) = [x y z phi],
lambda from 0 to 1. Every ``--sample-time`` s (its own steady-clock timer, nobody waits for
anybody) it computes the resolved rate

    q_dot_d  = J(q)^-1 (dp/dlambda * lambda_dot + Kp (p_ref - p))
    q_dot_ds = s * q_dot_d,  s = min(1, min_i limit_i / |q_dot_d,i|)    (direction kept; s = 1: unchanged)

publishes both as sensor_msgs/JointState (velocity, stamped with ``--stamps``: CLOCK_MONOTONIC, a
sample counter k*Ts from 0, or sim time it publishes on /clock itself) on ``q_dot_desired`` and ``q_dot_scaled``, integrates the arm (q += Ts q_dot_ds) and lambda, and uses the newest
``path_rate_stamped`` answer (sensor_msgs/JointState, velocity [lambda_dot], the stamp of the pair
it answers) as lambda_dot. It counts answers for the pair just sent (on time) and for an older one
(late). When the newest answer is older than ``--stale-timeout`` (no supervisor, or it stopped
answering) it brings lambda_dot down itself at ``--max-deceleration``, never in one step.

At lambda = 1 it prints a summary (``--json``: as JSON) and exits 0; 1 if no supervisor appears.
``--no-supervisor`` runs the same loop at lambda_dot_d in this process, without ROS, to show what
the scaling alone does to the path. Two terminals (docs/dropin.md):

    tools/run python -m sm_speed_supervisor.node --ros-args --params-file examples/scara_realtime.yaml \\
        -r __ns:=/scara -r joint_speed_desired:=q_dot_desired -r joint_speed_saturated:=q_dot_scaled \\
        -r path_speed_stamped:=path_rate_stamped
    tools/run python examples/scara_realtime_node.py --ros-args -r __ns:=/scara
"""

import argparse
import json
import math
import sys
import time

import numpy as np

JOINT_NAMES = ['shoulder', 'elbow', 'quill', 'wrist']
LINKS = (0.35, 0.30)                         # m
Z_BASE = 0.40                                # m: the tool's height at quill = 0 (z = Z_BASE - quill)
LIMIT = np.array([2.0, 2.4, 0.25, 3.0])      # rad/s, rad/s, m/s, rad/s
CENTER, RADIUS = np.array([0.42, 0.0]), 0.15  # m: the circle in the horizontal plane
Z_START, Z_DROP = 0.20, 0.10                 # m: the tool descends Z_DROP over the circle
PHI_START, PHI_TURN = 0.0, math.pi / 2       # rad: the wrist turns PHI_TURN over the circle
KP = 10.0                                    # 1/s


def path(lam):
    """p(lambda) = [x y z phi] and dp/dlambda, shape (4,) each (m, rad)."""
    angle = 2.0 * math.pi * lam
    p = np.array([CENTER[0] + RADIUS * math.cos(angle), CENTER[1] + RADIUS * math.sin(angle),
                  Z_START - Z_DROP * lam, PHI_START + PHI_TURN * lam])
    dp = np.array([-2.0 * math.pi * RADIUS * math.sin(angle), 2.0 * math.pi * RADIUS * math.cos(angle),
                   -Z_DROP, PHI_TURN])
    return p, dp


def forward(q):
    """Tool pose [x y z phi] and its Jacobian, shape (4,) and (4, 4)."""
    a1, a2 = LINKS
    c1, s1, c12, s12 = math.cos(q[0]), math.sin(q[0]), math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    p = np.array([a1 * c1 + a2 * c12, a1 * s1 + a2 * s12, Z_BASE - q[2], q[0] + q[1] + q[3]])
    jac = np.array([[-a1 * s1 - a2 * s12, -a2 * s12, 0.0, 0.0],
                    [a1 * c1 + a2 * c12, a2 * c12, 0.0, 0.0],
                    [0.0, 0.0, -1.0, 0.0],
                    [1.0, 1.0, 0.0, 1.0]])
    return p, jac


def inverse(p):
    """Joints (elbow right) that put the tool at ``p``."""
    a1, a2 = LINKS
    c2 = (p[0] ** 2 + p[1] ** 2 - a1 ** 2 - a2 ** 2) / (2.0 * a1 * a2)
    q2 = math.acos(max(-1.0, min(1.0, c2)))
    q1 = math.atan2(p[1], p[0]) - math.atan2(a2 * math.sin(q2), a1 + a2 * math.cos(q2))
    return np.array([q1, q2, Z_BASE - p[2], p[3] - q1 - q2])


def scale(q_dot_d):
    """Directionality-preserving saturation: ``q_dot_d`` itself when within LIMIT, else scaled into it."""
    s = float(np.min(LIMIT / np.maximum(np.abs(q_dot_d), 1e-300)))
    return q_dot_d if s >= 1.0 else s * q_dot_d


class ScaraLoop:
    """The controller and the simulated arm; one :meth:`step` per sample of ``sample_time`` s."""

    def __init__(self, sample_time):
        self.ts = sample_time
        self.q = inverse(path(0.0)[0])
        self.lam = 0.0
        self.log = {k: [] for k in ('lambda_dot', 'q_dot_ds', 'error')}

    @property
    def finished(self):
        return self.lam >= 1.0

    def step(self, lambda_dot):
        """Sample at ``lambda_dot`` (1/s): returns ``(q_dot_d, q_dot_ds)``, shape (4,)."""
        p_ref, dp = path(self.lam)
        p, jac = forward(self.q)
        error = p_ref - p
        q_dot_d = np.linalg.solve(jac, dp * lambda_dot + KP * error)
        q_dot_ds = scale(q_dot_d)
        self.log['lambda_dot'].append(lambda_dot)
        self.log['q_dot_ds'].append(np.abs(q_dot_ds))
        self.log['error'].append(float(np.linalg.norm(error[:3])))
        self.q = self.q + self.ts * q_dot_ds
        self.lam = min(self.lam + self.ts * lambda_dot, 1.0)
        return q_dot_d, q_dot_ds

    def summary(self, elapsed_s):
        used = np.array(self.log['lambda_dot'])
        return {'final_lambda': self.lam, 'samples': len(used), 'time_s': elapsed_s,
                'mean_lambda_dot': float(self.lam / (len(used) * self.ts)),
                'lambda_dot_min': float(used.min()), 'lambda_dot_max': float(used.max()),
                'max_abs_q_dot_ds': np.max(self.log['q_dot_ds'], axis=0).tolist(), 'limit': LIMIT.tolist(),
                'max_path_error_m': float(np.max(self.log['error']))}


class AnswerWatch:
    """Which pair each stamped answer is for, and the controller's own stop when answers go stale."""

    def __init__(self, sample_time, stale_timeout, max_deceleration):
        self.ts, self.stale_ns = sample_time, int(stale_timeout * 1e9)
        self.max_deceleration = max_deceleration
        self.last_sent_ns = self.newest_ns = None
        self.value = self.lambda_dot = 0.0
        self.on_time = self.late = self.stale_samples = 0

    def answer(self, stamp_ns, value):
        if self.newest_ns is None or stamp_ns >= self.newest_ns:   # an older answer than the newest is not used
            self.newest_ns, self.value = stamp_ns, value

    def next_lambda_dot(self, now_ns):
        """The lambda_dot for this sample: the newest answer, or a bounded ramp down while there is none."""
        if self.last_sent_ns is not None:
            if self.newest_ns is not None and self.newest_ns >= self.last_sent_ns:
                self.on_time += 1
            else:
                self.late += 1
        stale = self.newest_ns is None or now_ns - self.newest_ns > self.stale_ns
        floor = max(0.0, self.lambda_dot - self.max_deceleration * self.ts)
        if stale:
            self.stale_samples += self.newest_ns is not None
            self.lambda_dot = floor if self.newest_ns is not None else 0.0
        else:
            self.lambda_dot = max(self.value, floor)
        return self.lambda_dot

    def sent(self, stamp_ns):
        self.last_sent_ns = stamp_ns


STAMPS = ('steady', 'counter', 'sim')
#: --stamps sim: the sim time of the first sample, s (a simulator that has run for a while).
SIM_START = 1234.5


def parse(argv):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--sample-time', type=float, default=0.01, help="Ts of the controller's timer, s "
                        "(the supervisor's sample_time must be the same)")
    parser.add_argument('--stale-timeout', type=float, default=0.1,
                        help='an answer older than this (s) is stale: lambda_dot ramps down')
    parser.add_argument('--max-deceleration', type=float, default=5.0,
                        help='how fast this controller ramps lambda_dot down on stale answers, 1/s^2')
    parser.add_argument('--lambda-dot-d', type=float, default=1.0, help='--no-supervisor: the constant lambda_dot')
    parser.add_argument('--no-supervisor', action='store_true',
                        help='run at --lambda-dot-d in this process, without ROS (the scaling alone)')
    parser.add_argument('--stamps', choices=STAMPS, default='steady',
                        help="the pairs' stamps: 'steady' (CLOCK_MONOTONIC), 'counter' (k * Ts from 0) or 'sim' "
                        '(sim time from SIM_START, published on /clock by this node; the supervisor needs none)')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='give up when no supervisor appears within this long, or the path takes longer, s')
    import rclpy.utilities
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    for name in ('sample_time', 'stale_timeout', 'max_deceleration', 'lambda_dot_d', 'timeout'):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0.0):
            parser.exit(2, f'error: --{name.replace("_", "-")} must be a number > 0, got {value}\n')
    return args


def report(result, args):
    if args.json:
        print(json.dumps(result), flush=True)
        return
    answers = (f"; answers on time {result['answers_on_time']}, late {result['answers_late']}"
               if 'answers_on_time' in result else '')
    print(f"lambda reached {result['final_lambda']:.4f} in {result['time_s']:.2f} s (mean lambda_dot "
          f"{result['mean_lambda_dot']:.3f} 1/s, in [{result['lambda_dot_min']:.3f}, {result['lambda_dot_max']:.3f}]); "
          f"peak |q_dot_ds| {np.round(result['max_abs_q_dot_ds'], 3).tolist()}, limits {result['limit']}; "
          f"largest path error {result['max_path_error_m'] * 1000:.2f} mm{answers}", flush=True)


def run_without_supervisor(args):
    arm = ScaraLoop(args.sample_time)
    while not arm.finished:
        arm.step(args.lambda_dot_d)
    report(arm.summary(len(arm.log['lambda_dot']) * args.sample_time), args)
    return 0


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = parse(argv)
    if args.no_supervisor:
        return run_without_supervisor(args)
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    # The supervisor's QoS on every stream: reliable, volatile, keep last 100.
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                     history=HistoryPolicy.KEEP_LAST, depth=100)
    rclpy.init(args=argv)
    node = rclpy.create_node('scara_controller')
    pub_d = node.create_publisher(JointState, 'q_dot_desired', qos)
    pub_s = node.create_publisher(JointState, 'q_dot_scaled', qos)
    watch = AnswerWatch(args.sample_time, args.stale_timeout, args.max_deceleration)

    def on_answer(msg):
        if len(msg.velocity) == 1 and math.isfinite(msg.velocity[0]):
            watch.answer(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, msg.velocity[0])

    sub = node.create_subscription(JointState, 'path_rate_stamped', on_answer, qos)
    arm = ScaraLoop(args.sample_time)
    clock_pub = None
    if args.stamps == 'sim':
        from rosgraph_msgs.msg import Clock as ClockMsg
        clock_pub = node.create_publisher(ClockMsg, '/clock', qos)
    ticks = [0]

    def stamp_now():
        """This sample's stamp, ns, on the time base of ``--stamps`` (answers are judged on it too)."""
        k, ticks[0] = ticks[0], ticks[0] + 1
        if args.stamps == 'steady':
            return time.monotonic_ns()               # CLOCK_MONOTONIC: the supervisor's steady clock
        offset = int(SIM_START * 1e9) if args.stamps == 'sim' else 0
        stamp_ns = offset + k * int(round(args.sample_time * 1e9))
        if clock_pub is not None:
            msg = ClockMsg()
            msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
            clock_pub.publish(msg)
        return stamp_ns

    def joint_state(stamp_ns, velocity):
        msg = JointState(name=JOINT_NAMES, velocity=[float(v) for v in velocity])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        return msg

    def tick():
        if arm.finished:
            return
        now_ns = stamp_now()
        q_dot_d, q_dot_ds = arm.step(watch.next_lambda_dot(now_ns))
        pub_d.publish(joint_state(now_ns, q_dot_d))  # a pair: the same stamp, the same names
        pub_s.publish(joint_state(now_ns, q_dot_ds))
        watch.sent(now_ns)

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        deadline = time.monotonic() + args.timeout
        while not (pub_d.get_subscription_count() and pub_s.get_subscription_count() and sub.get_publisher_count()):
            if time.monotonic() > deadline:
                raise TimeoutError(f'no supervisor within {args.timeout:.0f} s: is sm_speed_supervisor running, '
                                   'in the same namespace, with the topics remapped?')
            executor.spin_once(timeout_sec=0.01)
        start = time.monotonic()
        node.create_timer(args.sample_time, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        while not arm.finished:
            if time.monotonic() > start + args.timeout:
                raise TimeoutError(f'the path did not end within {args.timeout:.0f} s (lambda {arm.lam:.3f})')
            executor.spin_once(timeout_sec=0.05)
        result = dict(arm.summary(time.monotonic() - start), answers_on_time=watch.on_time,
                      answers_late=watch.late, stale_samples=watch.stale_samples)
        report(result, args)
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

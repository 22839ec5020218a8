"""A publisher process for the recorder's fault tests and benchmark; reports what it sent.

Publishes sensor_msgs/JointState on ``--topic`` at ``--rate`` Hz (wall-clock schedule): message i
has ``position[0] == i`` (a sequence counter) and ``header.stamp`` = wall time when published.
``--slow-topic`` adds a std_msgs/Int64 counter at ``--slow-rate`` Hz. ``--graph-sample`` instead
publishes, per tick, one message on each of the graph's eight recorded topics (what one lock-step
sample produces), under the node namespace.

It waits until every publisher has ``--wait-subscribers`` subscriptions (then ``--settle`` s,
as the graph's start barrier does), publishes ``--count``
ticks (0: until SIGINT/SIGTERM), waits until everything is acknowledged, then writes
``{"sent": {topic: n}, "first_stamp_ns": ..., "last_stamp_ns": ...}`` as JSON to ``--report``
and stdout, and exits 0. Not a test module (pytest collects only test_*.py).
"""

import argparse
import json
import os
import signal
import sys
import time

JOINTS = ['j1', 'j2', 'j3', 'j4', 'j5', 'j6']


def main(argv=None):
    parser = argparse.ArgumentParser(prog='fault_publisher', description=__doc__)
    parser.add_argument('--topic', default='fault_js')
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--count', type=int, default=0, help='ticks to publish; 0: until signalled')
    parser.add_argument('--slow-topic')
    parser.add_argument('--slow-rate', type=float, default=5.0)
    parser.add_argument('--graph-sample', action='store_true')
    parser.add_argument('--namespace', default='/')
    parser.add_argument('--wait-subscribers', type=int, default=1)
    parser.add_argument('--report', required=True)
    parser.add_argument('--ack-timeout', type=float, default=10.0)
    parser.add_argument('--settle', type=float, default=0.5,
                        help='seconds to wait after the subscribers matched (both sides of a '
                             'DDS match are not complete at the same moment)')
    args = parser.parse_args(argv)

    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))

    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Int64

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('fault_publisher', namespace=args.namespace, context=context)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)

    def joint_state(i, stamp_ns, n=len(JOINTS)):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        msg.name = JOINTS
        msg.position = [float(i)] + [0.001 * i * k for k in range(1, n)]
        msg.velocity = [0.5] * len(JOINTS)
        return msg

    if args.graph_sample:
        pubs = {name: node.create_publisher(kind, name, qos) for name, kind in (
            ('joint_states', JointState), ('joint_speed_desired', JointState),
            ('joint_speed_saturated', JointState), ('controller_state', JointState),
            ('ee_pose', PoseStamped), ('/clock', Clock), ('path_speed', Float64),
            ('supervisor_state', JointState))}

        def tick(i, now):
            for name in ('joint_states', 'joint_speed_desired', 'joint_speed_saturated'):
                pubs[name].publish(joint_state(i, now))
            pubs['controller_state'].publish(joint_state(i, now, 16))
            pose = PoseStamped()
            pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(now, 10**9)
            pose.pose.position.x = float(i)
            pubs['ee_pose'].publish(pose)
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(now, 10**9)
            pubs['/clock'].publish(clock)
            pubs['path_speed'].publish(Float64(data=float(i)))
            pubs['supervisor_state'].publish(joint_state(i, now, 9))
            return len(pubs)
    else:
        pubs = {args.topic: node.create_publisher(JointState, args.topic, qos)}

        def tick(i, now):
            pubs[args.topic].publish(joint_state(i, now))
            return 1

    slow = node.create_publisher(Int64, args.slow_topic, qos) if args.slow_topic else None
    everyone = list(pubs.values()) + ([slow] if slow else [])
    deadline = time.monotonic() + 60.0
    while not stop and any(p.get_subscription_count() < args.wait_subscribers for p in everyone):
        if time.monotonic() > deadline:
            print('fault_publisher: error: no subscriber within 60 s', file=sys.stderr)
            return 1
        time.sleep(0.01)
    time.sleep(args.settle)

    sent = {node.resolve_topic_name(t): 0 for t in pubs}
    slow_name = node.resolve_topic_name(args.slow_topic) if slow else None
    if slow:
        sent[slow_name] = 0
    first = last = None
    period = 1.0 / args.rate
    slow_period = 1.0 / args.slow_rate
    start = time.monotonic()
    i = slow_i = 0
    while not stop and (args.count == 0 or i < args.count):
        due = start + i * period
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
            continue
        now = time.time_ns()
        tick(i, now)
        first = now if first is None else first
        last = now
        for name in sent:
            if name != slow_name:
                sent[name] += 1
        i += 1
        if slow and time.monotonic() >= start + slow_i * slow_period:
            slow.publish(Int64(data=slow_i))
            slow_i += 1
            sent[slow_name] += 1
    acked = all(p.wait_for_all_acked(Duration(seconds=args.ack_timeout)) for p in everyone)
    report = {'sent': sent, 'first_stamp_ns': first, 'last_stamp_ns': last, 'acked': acked,
              'elapsed_s': time.monotonic() - start}
    tmp = args.report + '.tmp'
    with open(tmp, 'w') as f:
        json.dump(report, f)
    os.replace(tmp, args.report)
    print(json.dumps(report), flush=True)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())

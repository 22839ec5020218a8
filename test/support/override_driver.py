"""The operator of the override tests: steps the supervisor's speed override when the loop's sample counter passes given k.

The counter is the sample of the newest ``supervisor_state``: stamp / Ts in lock-step, the number of
answers received in real time (where the simulator may skip samples). Each ``--step K:VALUE`` is sent
once the counter has passed K (real time: on ``speed_override``, std_msgs/Float64) or, with
``--stamped`` (lock-step), ahead of time on ``speed_override_stamped`` stamped with sample K, so the
supervisor applies it at exactly that sample however late the message travels; ``--step K:pause`` and
``--step K:resume`` call ``~/pause`` (std_srvs/SetBool) once the counter has passed K. An entry is sent
only after the previous one is seen in force (lambda_dot = f_SM * lambda_dot_d * s, from supervisor_state;
paused: lambda_dot = 0), so the schedule follows the loop, not the wall clock; whether the last one
comes into force the test reads from the bag.

After each entry it writes ``{"sent": [[K, action, counter when sent, newest stamp then], ...],
"pause_replies": [...], "done": bool}`` to ``--report``; it exits 0 once the last entry is sent (acknowledged, its reply received), 1 when signalled before.
Not a test module (pytest collects only test_*.py).
"""

import argparse
import json
import signal
import sys


def parse_step(text):
    k, _, action = text.partition(':')
    return int(k), action if action in ('pause', 'resume') else float(action)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='override_driver', description=__doc__)
    parser.add_argument('--step', type=parse_step, action='append', required=True, metavar='K:VALUE')
    parser.add_argument('--sample-time', type=float, required=True)
    parser.add_argument('--lambda-dot-d', type=float, required=True)
    parser.add_argument('--stamped', action='store_true')
    parser.add_argument('--supervisor', default='sm_speed_supervisor', help='node name (its ~/pause)')
    parser.add_argument('--report', required=True)
    args = parser.parse_args(argv)

    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))

    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from std_srvs.srv import SetBool

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('override_driver', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    plain = node.create_publisher(Float64, 'speed_override', qos)
    stamped = node.create_publisher(JointState, 'speed_override_stamped', qos)
    pause = node.create_client(SetBool, f'{args.supervisor}/pause')
    sample_ns = int(round(args.sample_time * 1e9))
    latest = {'k': -1, 'stamp_ns': -1, 'f_sm': 0.0, 'lambda_dot': 0.0}
    report = {'sent': [], 'pause_replies': [], 'done': False}
    replies = []

    def on_state(msg):
        stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        if stamp_ns > latest['stamp_ns'] and len(msg.position) >= 3:
            # Lock-step stamps are k * Ts; real time, a sample may be skipped: the answers are counted.
            k = stamp_ns // sample_ns if args.stamped else latest['k'] + 1
            latest.update(k=k, stamp_ns=stamp_ns, f_sm=msg.position[0], lambda_dot=msg.position[2])

    node.create_subscription(JointState, 'supervisor_state', on_state, qos)

    def in_force(action, commanded):
        """The entry's effect is seen in the newest supervisor_state."""
        lambda_dot, f_sm = latest['lambda_dot'], latest['f_sm']
        if action == 'pause':
            return lambda_dot == 0.0
        s = commanded if action == 'resume' else action
        return abs(lambda_dot - f_sm * args.lambda_dot_d * s) <= 1e-9 * args.lambda_dot_d

    def send(k, action):
        if action in ('pause', 'resume'):
            future = pause.call_async(SetBool.Request(data=action == 'pause'))
            future.add_done_callback(lambda f: replies.append([f.result().success, f.result().message]))
        elif args.stamped:
            msg = JointState(name=['speed_override'], position=[float(action)])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * sample_ns - sample_ns // 2, 10**9)
            stamped.publish(msg)
        else:
            plain.publish(Float64(data=float(action)))
        report['sent'].append([k, action, latest['k'], latest['stamp_ns']])

    def write():
        report['pause_replies'] = list(replies)
        with open(args.report, 'w') as f:
            json.dump(report, f)

    steps, index, commanded = list(args.step), 0, 1.0
    while not stop and rclpy.ok(context=context):
        executor.spin_once(timeout_sec=0.05)
        if index < len(steps):
            k, action = steps[index]
            previous = steps[index - 1] if index else None
            ready = previous is None or (latest['k'] >= previous[0] and in_force(previous[1], commanded))
            due = latest['k'] >= k or (args.stamped and action not in ('pause', 'resume'))
            # stamped: sent ahead, once the supervisor listens (it applies it at sample k)
            listening = stamped.get_subscription_count() > 0 and pause.service_is_ready()
            if ready and due and listening:
                send(k, action)
                commanded = action if action not in ('pause', 'resume') else commanded
                index += 1
                write()
        elif len(replies) == sum(action in ('pause', 'resume') for _, action in steps):
            for publisher in (plain, stamped):  # every reader has the last command before this process goes
                publisher.wait_for_all_acked(Duration(seconds=10.0))
            report['done'] = True
            write()
            break
    write()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return 0 if report['done'] else 1


if __name__ == '__main__':
    sys.exit(main())

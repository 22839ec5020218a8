"""What the supervisor costs a robot computer: the real-time supervisor against a bare rclpy node.

A minimal controller process publishes, on its own wall-clock timer at 250 Hz and at 1 kHz, one
pair per sample (``joint_speed_desired`` and ``joint_speed_saturated``, JointState(6) with the same
stamp: the wall clock at sending; the saturated vector is the desired one clipped at 1 rad/s, so
the saturation acts part of the time) and reads the answers on ``path_speed_stamped``. Beside it
runs, in the same run one after the other:

* **supervisor**: ``sm_speed_supervisor`` in real time (``realtime_trigger: event``,
  ``sample_time`` = the controller's period), as shipped: per pair it publishes ``path_speed``,
  ``path_speed_stamped`` and ``supervisor_state``;
* **supervisor, lean**: the same with ``state_decimation: 1000`` (``supervisor_state`` every 1000th pair);
* **bare node**: a plain rclpy node (message objects, spun by the supervisor's own loop,
  ``ros_io.spin``) that takes the same two messages, pairs them by stamp and sends one JointState
  with the pair's stamp on ``path_speed_stamped``.

Figures per pair after a warm-up: the node's CPU per answered pair (user + system, ``/proc/PID/stat``,
read by the controller at the start and the end of the measured pairs; idle work such as timers and
discovery included) and as a share of one core, answer latency p50/p99 (pair stamp -> answer
received by the controller) and the answers that did not come. The nodes take turns, ``--repeat``
rounds of each, and the table shows each figure's median over the rounds, so that a machine whose
load changes (other jobs) weighs on every node alike; the load average is printed beside it. ``--profile`` also runs the
shipped supervisor at 1 kHz under cProfile and prints where its time goes.

The supervisor drops inputs beyond its real-time budget (``pairing.INPUT_BUDGET``: 32 per 10 ms,
a flood guard); a controller that falls behind on a loaded machine and then catches up in a burst
loses those pairs' answers there (the ``answered`` column), the bare node has no such guard.

``tools/run python bench/bench_supervisor_cost.py [--quick] [--profile]``; ``bench/run_all.py`` runs it.
"""

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
RESULT = 'BENCH_COST '
RATES_HZ = (250, 1000)
N_JOINTS = 6
LIMIT = 1.0  # rad/s: the controller's clip


def controller_role(rate_hz, pairs, warmup, node_pid):
    """The minimal controller: a pair per 1/rate_hz s; prints one RESULT line with the figures."""
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from sm_launch.process import cpu_seconds
    from sm_runtime import ros_io

    rclpy.init()
    node = rclpy.create_node('bench_cost_controller')
    pub_d = node.create_publisher(JointState, 'joint_speed_desired', ros_io.STREAM_QOS)
    pub_ds = node.create_publisher(JointState, 'joint_speed_saturated', ros_io.STREAM_QOS)
    names = [f'joint_{i + 1}' for i in range(N_JOINTS)]
    received = {}

    def on_answer(msg):
        received[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = time.time_ns()

    node.create_subscription(JointState, 'path_speed_stamped', on_answer, ros_io.STREAM_QOS)
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    while pub_d.get_subscription_count() < 1 or pub_ds.get_subscription_count() < 1 or \
            node.count_publishers('path_speed_stamped') < 1:
        executor.spin_once(timeout_sec=0.05)
    period = 1.0 / rate_hz
    sent, cpu = [], {}
    start = time.monotonic() + 0.5  # the node's side of the match may lag behind ours
    for k in range(warmup + pairs):
        deadline = start + k * period
        while (now := time.monotonic()) < deadline:
            executor.spin_once(timeout_sec=deadline - now)
        if k == warmup:
            cpu['start'], cpu['t0'] = cpu_seconds(node_pid), time.time()
        q_dot_d = 1.5 * np.sin(np.arange(N_JOINTS) + 2.0 * np.pi * k * period)
        stamp = time.time_ns()
        for pub, velocity in ((pub_d, q_dot_d), (pub_ds, np.clip(q_dot_d, -LIMIT, LIMIT))):
            msg = JointState(name=names, velocity=velocity.tolist())
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            pub.publish(msg)
        if k >= warmup:
            sent.append(stamp)
    end = time.monotonic() + 0.5  # the last answers
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    cpu['end'], cpu['t1'] = cpu_seconds(node_pid), time.time()
    latency = np.array([received[s] - s for s in sent if s in received]) / 1e3
    print(RESULT + json.dumps({
        'pairs': len(sent), 'answered': int(latency.size),
        'cpu_us_per_pair': (cpu['end'] - cpu['start']) / max(latency.size, 1) * 1e6,
        'cpu_share': (cpu['end'] - cpu['start']) / (cpu['t1'] - cpu['t0']),
        'latency_p50_us': float(np.percentile(latency, 50)) if latency.size else None,
        'latency_p99_us': float(np.percentile(latency, 99)) if latency.size else None,
        'wall_s': cpu['t1'] - cpu['t0']}), flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def bare_role():
    """The bare node: pairs the two inputs by stamp, answers each pair with one JointState."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState

    from sm_runtime import ros_io

    from rclpy.node import Node

    class BareNode(Node, ros_io.NodeLifecycle):   # what ros_io.spin asks of a node, as the supervisor has it
        pass

    rclpy.init()
    node = BareNode('bench_cost_bare')
    pub = node.create_publisher(JointState, 'path_speed_stamped', ros_io.STREAM_QOS)
    halves = {}

    def take(which):
        def callback(msg):
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            other = halves.pop(stamp, None)
            if other is None or other[0] == which:
                halves[stamp] = (which, msg)
                return
            answer = JointState(name=['lambda'], velocity=[1.0])
            answer.header.stamp = msg.header.stamp
            pub.publish(answer)
        return callback

    node.create_subscription(JointState, 'joint_speed_desired', take('d'), ros_io.STREAM_QOS)
    node.create_subscription(JointState, 'joint_speed_saturated', take('ds'), ros_io.STREAM_QOS)
    try:
        ros_io.spin(node)  # the supervisor's own spin loop (EventsExecutor, spin_once)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def supervisor_argv(rate_hz, state_decimation, profile_path=None):
    params = ['-p', 'mode:=realtime', '-p', f'sample_time:={1.0 / rate_hz!r}', '-p', 'a_f:=5.0',
              '-p', 'lambda_dot_d:=1.0', '-p', 'realtime_trigger:=event', '-p', 'consumer_settle_time:=0.0',
              '-p', f'state_decimation:={state_decimation}']
    prefix = [sys.executable] + (['-m', 'cProfile', '-o', profile_path] if profile_path else [])
    return prefix + ['-m', 'sm_speed_supervisor.node', '--ros-args'] + params


NODES = {
    'supervisor': lambda rate, profile=None: supervisor_argv(rate, 1, profile),
    'supervisor, lean': lambda rate, profile=None: supervisor_argv(rate, 1000, profile),
    'bare node': lambda rate, profile=None: [sys.executable, os.path.abspath(__file__), '--role', 'bare'],
}


def run_one(out_dir, domain_id, label, rate_hz, pairs, warmup, profile_path=None):
    from ring import read_marker
    from sm_launch.process import ProcessGroup, graph_environment
    log_dir = os.path.join(out_dir, f'{label.replace(", ", "-").replace(" ", "_")}-{rate_hz}')
    group = ProcessGroup(log_dir, graph_environment(domain_id))
    node = group.start('node', NODES[label](rate_hz, profile_path))
    group.start('controller', [sys.executable, os.path.abspath(__file__), '--role', 'controller', '--rate',
                               str(rate_hz), '--pairs', str(pairs), '--warmup', str(warmup), '--node-pid', str(node.pid)])
    try:
        group.wait_for('controller', 60.0 + (pairs + warmup) / rate_hz * 3)
    finally:
        group.stop_all(['controller', 'node'], timeout=10.0)
    result = read_marker(os.path.join(log_dir, 'controller.log'), RESULT)
    if result is None:
        raise RuntimeError(f'{label} at {rate_hz} Hz: the controller printed no result; see {log_dir}')
    return result


def print_profile(path, limit=12):
    """The profile's top functions by own time, then this workspace's by cumulative time."""
    import pstats
    stats = pstats.Stats(path)
    print(f'\nWhere the shipped supervisor spends its time at 1 kHz (cProfile, start-up included), top {limit} by own time:')
    stats.sort_stats('tottime').print_stats(limit)
    print("The supervisor's own code (sm_speed_supervisor, joint_state_cdr) by cumulative time:")
    stats.sort_stats('cumulative').print_stats(r'sm_speed_supervisor/|joint_state_cdr/', limit)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer pairs')
    parser.add_argument('--repeat', type=int, default=3, metavar='N', help='rounds of each node (default %(default)s; --quick: 1)')
    parser.add_argument('--profile', action='store_true', help='also profile the supervisor at 1 kHz (cProfile)')
    parser.add_argument('--out', default=os.path.join('out', 'bench', 'supervisor_cost'), help='logs (default %(default)s)')
    parser.add_argument('--role', choices=('controller', 'bare'), help=argparse.SUPPRESS)
    parser.add_argument('--rate', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--pairs', type=int, help=argparse.SUPPRESS)
    parser.add_argument('--warmup', type=int, help=argparse.SUPPRESS)
    parser.add_argument('--node-pid', type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == 'controller':
        return controller_role(args.rate, args.pairs, args.warmup, args.node_pid)
    if args.role == 'bare':
        return bare_role()

    sys.path.insert(0, HERE)  # ring.read_marker
    import numpy as np
    from sm_launch import domains
    domain_id = domains.claim()
    pairs, warmup = (1000, 200) if args.quick else (4000, 500)
    repeat = 1 if args.quick else args.repeat
    load = [os.getloadavg()[0]]
    runs = {}
    for round_index in range(repeat):
        for rate in RATES_HZ:
            for label in NODES:
                runs.setdefault((rate, label), []).append(run_one(args.out, domain_id, label, rate, pairs, warmup))
        print(f'  round {round_index + 1}/{repeat} done', file=sys.stderr)
    load.append(os.getloadavg()[0])
    rows = {key: {name: float(np.median([r[name] for r in results])) for name in results[0]}
            for key, results in runs.items()}
    print(f'\nSupervisor cost beside a minimal controller, real time: medians of {repeat} rounds of {pairs} pairs '
          f'after {warmup} warm-up; load average {load[0]:.1f} -> {load[1]:.1f} on {os.cpu_count()} CPUs')
    print(f'{"rate":>6} {"node":18} {"CPU us/pair":>12} {"x bare":>7} {"% core":>7} {"p50 us":>8} {"p99 us":>8}'
          f' {"x bare p50":>10} {"answered":>9}')
    for (rate, label), row in rows.items():
        bare = rows[(rate, 'bare node')]
        print(f'{rate:>4}Hz {label:18} {row["cpu_us_per_pair"]:12.1f} {row["cpu_us_per_pair"] / bare["cpu_us_per_pair"]:7.2f}'
              f' {100 * row["cpu_share"]:7.1f} {row["latency_p50_us"]:8.0f} {row["latency_p99_us"]:8.0f}'
              f' {row["latency_p50_us"] / bare["latency_p50_us"]:10.2f} {row["answered"]:>5.0f}/{row["pairs"]:.0f}')
    if args.profile:
        path = os.path.join(os.path.abspath(args.out), 'supervisor-1000.prof')
        run_one(args.out, domain_id, 'supervisor', 1000, pairs, warmup, profile_path=path)
        print_profile(path)
    domains.release(domain_id)
    return 0


if __name__ == '__main__':
    sys.exit(main())

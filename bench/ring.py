"""The bare ring of three rclpy processes A -> B -> C -> A, the ceiling every graph benchmark is measured against.

Each hop takes a JointState(6) and sends a new one (as a node of the graph does), as rclpy message objects
or as CDR bytes (``joint_state_cdr`` through ``sm_runtime.stream_io``), spun by EventsExecutor or
SingleThreadedExecutor. A drives it: it times ``cycles`` cycles after ``warmup`` and prints one
``RING_RESULT`` line. ``bench_graph.py`` and ``bench_lean.py`` start it through :func:`run_ring`; this file
is each ring process (``python ring.py --role ring-A ...``).
"""

import argparse
import json
import os
import sys
import time

RING_TOPICS = {'A': ('bench_ring_c2a', 'bench_ring_a2b'), 'B': ('bench_ring_a2b', 'bench_ring_b2c'),
               'C': ('bench_ring_b2c', 'bench_ring_c2a')}
RING_RESULT = 'BENCH_RING '
#: The reference ring: message objects, EventsExecutor.
REFERENCE = ('objects', 'events', 'default', '')
#: (io, executor, gc, environment) of each ring; --experiments adds EXPERIMENT_RINGS.
RING_VARIANTS = (('objects', 'events', 'default', ''), ('bytes', 'events', 'default', ''),
                 ('objects', 'single', 'default', ''), ('bytes', 'single', 'default', ''))
#: gc.freeze() after start-up (+ gc.disable()), and Fast DDS with shared memory as its only transport.
EXPERIMENT_RINGS = (('bytes', 'events', 'freeze', ''), ('bytes', 'events', 'disable', ''),
                    ('bytes', 'events', 'default', 'FASTDDS_BUILTIN_TRANSPORTS=SHM'))
STOP_STAMP_NS = 2 ** 31 * 1_000_000_000 - 1  # the last stamp builtin_interfaces/Time holds


def ring_role(name, io, executor_kind, gc_mode, cycles, warmup, spin_timeout=0.05):
    """One process of the ring; A drives it, times ``cycles`` cycles and prints the result."""
    import gc
    import numpy as np
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from sm_runtime import ros_io, stream_io

    in_topic, out_topic = RING_TOPICS[name]
    rclpy.init()
    node = rclpy.create_node(f'lean_ring_{name.lower()}')
    serialized = io == 'bytes'
    pub = node.create_publisher(JointState, out_topic, ros_io.STREAM_QOS)
    out = stream_io.JointStateOutput([f'joint_{i + 1}' for i in range(6)], serialized)
    state = {'done': False, 'expected': 0, 'count': 0, 't0': None, 'cpu0': None, 'last_progress': time.monotonic()}

    def send(stamp_ns, q):
        pub.publish(out.message(stamp_ns, q, q + 0.5))

    def forward(msg):
        send(msg.stamp_ns, np.asarray(msg.position) + 1e-6)
        if msg.stamp_ns == STOP_STAMP_NS:
            state['done'] = True

    def on_a(msg):
        if msg.stamp_ns != state['expected']:
            return  # a duplicate of a re-sent start token
        state['count'] += 1
        state['last_progress'] = time.monotonic()
        if state['count'] == warmup:
            state['t0'], state['cpu0'] = time.time(), time.process_time()
        if state['count'] == warmup + cycles:
            t1, cpu1 = time.time(), time.process_time()
            print(RING_RESULT + json.dumps({'cycles': cycles, 't0': state['t0'], 't1': t1,
                                            'seconds': t1 - state['t0'], 'cpu_a': cpu1 - state['cpu0']}), flush=True)
            send(STOP_STAMP_NS, msg.position)
            state['done'] = True
            return
        state['expected'] += 1
        send(state['expected'], msg.position)

    stream_io.joint_state_subscription(node, in_topic, on_a if name == 'A' else forward, ros_io.STREAM_QOS,
                                       serialized)
    executor = (EventsExecutor if executor_kind == 'events' else SingleThreadedExecutor)(context=node.context)
    executor.add_node(node)
    if gc_mode in ('freeze', 'disable'):
        gc.freeze()  # what start-up allocated is never scanned again
    if gc_mode == 'disable':
        gc.disable()
    try:
        if name == 'A':
            while pub.get_subscription_count() < 1 or node.count_publishers(in_topic) < 1:
                executor.spin_once(timeout_sec=spin_timeout)
            time.sleep(0.3)  # let the other links finish discovery too
            send(0, np.zeros(6))
            state['last_progress'] = time.monotonic()
        while rclpy.ok() and not state['done']:
            executor.spin_once(timeout_sec=spin_timeout)
            if name == 'A' and time.monotonic() - state['last_progress'] > 0.5:
                send(state['expected'], np.zeros(6))  # a link was not matched yet: token lost, send again
                state['last_progress'] = time.monotonic()
        if name == 'A':
            time.sleep(0.2)  # let the stop token go round
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_ring(out_dir, domain_id, variant, cycles, warmup, sampler):
    from sm_launch.process import ProcessGroup, graph_environment
    io, executor_kind, gc_mode, extra_env = variant
    env = graph_environment(domain_id)
    if extra_env:
        key, _, value = extra_env.partition('=')
        env[key] = value
    group = ProcessGroup(os.path.join(out_dir, 'logs'), env)
    me = os.path.abspath(__file__)
    names = [f'ring-{n}' for n in 'ABC']
    for name in ('B', 'C', 'A'):
        group.start(f'ring-{name}', [sys.executable, me, '--role', f'ring-{name}', '--io', io, '--executor',
                                     executor_kind, '--gc', gc_mode, '--cycles', str(cycles), '--warmup', str(warmup)])
    try:
        group.wait_for('ring-A', 30.0 + cycles / 200.0)  # B and C leave with 0 on the stop token
        for name in ('ring-B', 'ring-C'):
            try:
                group.procs[name].wait(3.0)
            except Exception:
                pass
    finally:
        group.stop_all(names, timeout=3.0)
    result = read_marker(os.path.join(out_dir, 'logs', 'ring-A.log'), RING_RESULT)
    if result is None:
        raise RuntimeError(f'ring-A printed no result; see {out_dir}/logs')
    result['cpu'] = sampler.cpu_between(result['t0'], result['t1'])
    result['machine'] = sampler.machine_between(result['t0'], result['t1'])
    return result


def ring_label(variant):
    io, kind, gc_mode, extra_env = variant
    return ', '.join([io, kind] + ([f'gc {gc_mode}'] if gc_mode != 'default' else []) + ([extra_env] if extra_env else []))


def read_marker(log_path, marker):
    """The JSON object after ``marker`` on the first line of ``log_path`` that starts with it, or None."""
    with open(log_path, encoding='utf-8', errors='replace') as f:
        for line in f:
            if line.startswith(marker):
                return json.loads(line[len(marker):])
    return None


def main(argv=None):
    parser = argparse.ArgumentParser(description='one process of the bare ring (started by run_ring)')
    parser.add_argument('--role', required=True, choices=[f'ring-{n}' for n in RING_TOPICS])
    parser.add_argument('--io', default='objects', choices=('objects', 'bytes'))
    parser.add_argument('--executor', default='events', choices=('events', 'single'))
    parser.add_argument('--gc', default='default', choices=('default', 'freeze', 'disable'))
    parser.add_argument('--cycles', type=int, required=True)
    parser.add_argument('--warmup', type=int, default=200)
    args = parser.parse_args(argv)
    return ring_role(args.role[-1], args.io, args.executor, args.gc, args.cycles, args.warmup)


if __name__ == '__main__':
    sys.exit(main())

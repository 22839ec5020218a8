"""Recording overhead: the bag writer alone, and the whole ``sm_record`` process over DDS.

Shows, measured in one run on this machine:

* table 1: ``BagWriter.write`` of one joint_states message (CDR as published) per chunk size, no
  flush: CPU us per message (``time.process_time``), file bytes per message, and how many messages
  a chunk holds (what a crash can lose before the first flush);
* table 2: the same at 8000 messages/s (the graph at 1 kHz: 8 recorded topics) with a flush every
  P seconds: CPU us per message including flushes, CPU per flush, and the fdatasync the flush
  requests (wall time in the background thread, median and max);
* table 3: the ``sm_record`` process recording ``test/support/fault_publisher.py --graph-sample`` (its
  own process: one message on each of the graph's 8 topics per sample) at a fixed rate: the
  recorder's CPU (all its threads, ``/proc/<pid>/task/*/schedstat``, idle spinning subtracted)
  per message and per sample and as a share of one core, for the default settings and for other
  flush periods, chunk sizes and ``--no-fsync``. Every bag is checked to hold every message sent.

Run through the workspace environment: ``tools/run python bench/bench_recorder.py [--quick]``.
A ROS_DOMAIN_ID of its own (``--domain-id``), localhost-only discovery.
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from bench_core import table  # noqa: E402
from sm_launch import domains

PUBLISHER = ROOT / 'test' / 'support' / 'fault_publisher.py'
MESSAGES_PER_SAMPLE = 8


def joint_state_cdr():
    """One joint_states message as a publisher sends it (6 joints, names, positions, speeds)."""
    from rosbags.typesys import Stores, get_typestore
    import numpy as np
    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    msg = t['sensor_msgs/msg/JointState'](
        header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](sec=1, nanosec=2),
                                        frame_id=''),
        name=['j1', 'j2', 'j3', 'j4', 'j5', 'j6'], position=np.arange(6.0),
        velocity=np.arange(6.0), effort=np.array([], dtype=float))
    return ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def _writer(tmp, chunk_size, fsync=False):
    import sm_bag as bag
    out = Path(tempfile.mkdtemp(dir=tmp))
    writer = bag.BagWriter(out / 'b', chunk_size=chunk_size, fsync=fsync)
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState', bag.qos_profiles_yaml([]))
    return writer


def writer_table(tmp, n, repeats):
    data = joint_state_cdr()
    rows = []
    for chunk in (4 << 10, 16 << 10, 64 << 10, 256 << 10, 1 << 20):
        costs = []
        for _ in range(repeats):
            writer = _writer(tmp, chunk)
            t0 = time.process_time()
            for i in range(n):
                writer.write('/joint_states', data, i, i)
            costs.append((time.process_time() - t0) / n * 1e6)
            writer.close()
            size = writer.path.stat().st_size
        per_chunk = max(1, chunk // (len(data) + 31))   # 31: message record header
        rows.append((f'{chunk >> 10} KiB', f'{statistics.median(costs):.2f}',
                     f'{size / n:.1f}', per_chunk))
    return (f'Table 1: BagWriter.write, {len(data)} B messages, {n} per run, median of {repeats} '
            'runs, no flush', table(['chunk size', 'CPU us/msg', 'file B/msg', 'msgs/chunk'], rows))


def flush_table(tmp, seconds, repeats):
    data = joint_state_cdr()
    rate = 8000
    n = int(rate * seconds)
    rows = []
    for period in (0.1, 0.25, 0.5, 1.0):
        every = int(rate * period)
        per_msg, per_flush, syncs = [], [], []
        for _ in range(repeats):
            writer = _writer(tmp, 64 << 10, fsync=True)
            flush_cpu = 0.0
            t0 = time.process_time()
            for i in range(n):
                writer.write('/joint_states', data, i, i)
                if i % every == every - 1:
                    f0 = time.process_time()
                    writer.flush()
                    flush_cpu += time.process_time() - f0
                    time.sleep(0)
            per_msg.append((time.process_time() - t0) / n * 1e6)
            per_flush.append(flush_cpu / max(1, n // every) * 1e6)
            writer.close()      # joins the sync thread: its totals are final
            count, total = writer.sync_stats
            syncs.append(total / max(1, count) * 1e3)
        rows.append((f'{period:g} s', every, f'{statistics.median(per_msg):.2f}',
                     f'{statistics.median(per_flush):.0f}', f'{statistics.median(syncs):.2f}',
                     f'{rate * period / 8:.0f} samples'))
    return (f'Table 2: {rate} messages/s (graph at 1 kHz), 64 KiB chunks, a flush every P, '
            f'{n} messages per run, median of {repeats} runs',
            table(['flush period P', 'msgs/flush', 'CPU us/msg', 'CPU us/flush',
                   'fdatasync ms (mean, off-thread)', 'SIGKILL loses at most'], rows))


# ------------------------------------------------------------------ the recorder process ------

def cpu_ns(pid):
    """CPU time of every thread of ``pid`` (ns)."""
    total = 0
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/schedstat') as f:
                total += int(f.read().split()[0])
        except (OSError, ValueError, IndexError):
            pass
    return total


def env(domain_id):
    e = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
             PYTHONUNBUFFERED='1')
    e.pop('ROS_LOCALHOST_ONLY', None)
    e.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return e


GRAPH_TOPICS = {
    'joint_states': 'sensor_msgs/msg/JointState', 'joint_speed_desired': 'sensor_msgs/msg/JointState',
    'joint_speed_saturated': 'sensor_msgs/msg/JointState',
    'controller_state': 'sensor_msgs/msg/JointState', 'ee_pose': 'geometry_msgs/msg/PoseStamped',
    '/clock': 'rosgraph_msgs/msg/Clock', 'path_speed': 'std_msgs/msg/Float64',
    'supervisor_state': 'sensor_msgs/msg/JointState'}


def record_once(tmp, domain_id, rate, samples, extra, idle_s):
    """One recorder + publisher run; returns (cpu us/msg, cpu share, messages, ok)."""
    import sm_bag as bag
    work = Path(tempfile.mkdtemp(dir=tmp))
    ns = '/bench_rec'
    cmd = [sys.executable, '-m', 'sm_bag_transport.record', '--output', str(work / 'bag')]
    for topic, type_name in GRAPH_TOPICS.items():
        cmd += ['--topic', f'{topic}:{type_name}']
    cmd += list(extra) + ['--ros-args', '-r', f'__ns:={ns}']
    log = open(work / 'rec.log', 'wb')
    rec = subprocess.Popen(cmd, env=env(domain_id), stdout=log, stderr=subprocess.STDOUT,
                           stdin=subprocess.DEVNULL)
    pub = None
    try:
        deadline = time.monotonic() + 60
        while b'recording' not in (work / 'rec.log').read_bytes():
            if rec.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f'sm_record did not start: {(work / "rec.log").read_text()}')
            time.sleep(0.05)
        time.sleep(0.5)
        c0, t0 = cpu_ns(rec.pid), time.monotonic()
        time.sleep(idle_s)
        idle_rate = (cpu_ns(rec.pid) - c0) / (time.monotonic() - t0)   # ns per s, spinning idle
        report = work / 'pub.json'
        pub = subprocess.Popen([sys.executable, str(PUBLISHER), '--graph-sample', '--namespace', ns,
                                '--rate', str(rate), '--count', str(samples),
                                '--report', str(report)],
                               env=env(domain_id), stdout=subprocess.DEVNULL,
                               stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        c1, t1 = cpu_ns(rec.pid), time.monotonic()
        if pub.wait(120) != 0:
            raise RuntimeError('the publisher failed')
        time.sleep(0.3)           # the recorder takes what is still queued
        c2, t2 = cpu_ns(rec.pid), time.monotonic()
        sent = json.loads(report.read_text())
        rec.send_signal(signal.SIGINT)
        rec.wait(30)
        busy = (c2 - c1) - idle_rate * (t2 - t1)
        messages = sum(sent['sent'].values())
        got = {t: len(v) for t, v in bag.read_bag(work / 'bag').items()}
        complete = got == sent['sent']
        if not complete:
            print(f'bench_recorder: recorded {got}, sent {sent["sent"]} (acked: {sent["acked"]}); '
                  f'recorder log: {(work / "rec.log").read_text()!r}', file=sys.stderr)
        active = sent['elapsed_s']
        return busy / messages / 1e3, busy / 1e9 / active, messages, complete, idle_rate / 1e9
    finally:
        for p in (pub, rec):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        log.close()


def process_table(tmp, domain_id, rate, samples, repeats, quick):
    configs = [('default: flush 0.5 s, 64 KiB chunks, fdatasync', [])]
    configs += [('flush 0.1 s', ['--flush-period', '0.1']),
                ('flush 1 s', ['--flush-period', '1.0'])]
    if not quick:
        configs += [('chunks 1 MiB (flush 0.5 s)', ['--chunk-size', str(1 << 20)]),
                    ('chunks 4 KiB (flush 0.5 s)', ['--chunk-size', str(4 << 10)])]
    configs += [('--no-fsync', ['--no-fsync'])]
    rows = []
    for name, extra in configs:
        per_msg, share, ok, idle = [], [], True, []
        for _ in range(repeats):
            us, cpu, messages, complete, idle_share = record_once(
                tmp, domain_id, rate, samples, extra, 1.0 if quick else 2.0)
            per_msg.append(us)
            share.append(cpu)
            idle.append(idle_share)
            ok = ok and complete
        us = statistics.median(per_msg)
        rows.append((name, f'{us:.1f}', f'{us * MESSAGES_PER_SAMPLE:.0f}',
                     f'{100 * statistics.median(share):.1f} %',
                     f'{100 * statistics.median(idle):.2f} %', 'yes' if ok else 'NO'))
    return (f'Table 3: sm_record recording {MESSAGES_PER_SAMPLE} topics at {rate} samples/s '
            f'({rate * MESSAGES_PER_SAMPLE} messages/s), {samples} samples per run, median of '
            f'{repeats} runs; CPU of all the recorder\'s threads, idle spinning subtracted',
            table(['settings', 'CPU us/msg', 'CPU us/sample', 'CPU of one core',
                   'idle CPU', 'every msg in bag'], rows))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer runs, shorter runs (~1 min)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help="ROS_DOMAIN_ID of the process runs (default: a free one from the workspace's allocator)")
    parser.add_argument('--rate', type=float, default=500.0,
                        help='samples/s published in table 3 (default 500)')
    args = parser.parse_args(argv)
    if args.domain_id is None:
        args.domain_id = domains.claim()
    quick = args.quick
    with tempfile.TemporaryDirectory(prefix='bench_recorder_') as tmp:
        t0 = time.perf_counter()
        for make in (
                lambda: writer_table(tmp, 5000 if quick else 20000, 3 if quick else 7),
                lambda: flush_table(tmp, 1.0 if quick else 3.0, 1 if quick else 3),
                lambda: process_table(tmp, args.domain_id, int(args.rate),
                                      int(args.rate * (3 if quick else 6)), 1 if quick else 3,
                                      quick)):
            title, text = make()
            print(f'\n{title}\n\n{text}', flush=True)
        print(f'\nbench_recorder: {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""``sm_record`` as ``ros2 bag record`` on a live graph, and ``sm_info``.

Real processes over DDS: small publisher processes (one topic each, reliable; each waits for a
subscriber, publishes a known number of messages and waits until they are acknowledged), a real
``sm_record`` and, for the replay check, a real ``sm_replay`` into an in-test listener.

* ``--all``: a topic that exists at start and one that appears later are both recorded whole;
  the bag (read by rosbags, independent of our reader) and ``sm_info`` say so; it replays into a
  fresh listener with the same counts.
* ``--topic NAME`` without type, ``--regex`` and ``--exclude``.
* ``--max-bag-size`` splits into ``<bag>_0.mcap``, ``<bag>_1.mcap``, ... and the bag reads back
  whole; ``--max-duration`` ends the recording by itself.

ROS_DOMAIN_IDs of this file's own, localhost-only discovery. Every wait is bounded.
"""

import re
import signal
import subprocess
import sys
import time

import pytest
import yaml

import sm_bag as bag

from support.listener import Listener
from support.processes import START_TIMEOUT, Proc, child_env, replay_argv


PUBLISHER = r'''
import sys, time
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, String

topic, kind, count, subscribers = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
rclpy.init()
node = rclpy.create_node('pub_' + topic.strip('/').replace('/', '_'))
msg_type = String if kind == 'string' else Float64
pub = node.create_publisher(msg_type, topic, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                                        durability=DurabilityPolicy.VOLATILE))
deadline = time.monotonic() + 60
while pub.get_subscription_count() < subscribers:
    if time.monotonic() > deadline:
        print('no subscriber', flush=True)
        sys.exit(3)
    rclpy.spin_once(node, timeout_sec=0.05)
for i in range(count):
    pub.publish(msg_type(data=f'{topic} {i}' if kind == 'string' else float(i)))
    rclpy.spin_once(node, timeout_sec=0.002)
ok = pub.wait_for_all_acked(Duration(seconds=30))
print('published', count, 'acked' if ok else 'NOT acked', flush=True)
# Stay until told to go: the recorder takes the type hash and QoS from a live publisher.
for line in sys.stdin:
    break
node.destroy_node()
rclpy.try_shutdown()
'''


@pytest.fixture
def procs(tmp_path, module_ros_domain):
    started = []
    script = tmp_path / 'publisher.py'
    script.write_text(PUBLISHER)

    def start(name, argv, stdin=None):
        p = Proc(tmp_path, name, argv, module_ros_domain, stdin=stdin)
        started.append(p)
        return p

    def publisher(topic, kind, count, subscribers=1):
        return start(f'pub{topic.replace("/", "_")}',
                     [sys.executable, str(script), topic, kind, str(count), str(subscribers)], stdin='pipe')
    start.publisher = publisher
    yield start
    for p in started:
        p.kill()


def record_argv(*args):
    return [sys.executable, '-m', 'sm_bag_transport.record', *[str(a) for a in args]]


def wait_output(proc, pattern, timeout=START_TIMEOUT):
    deadline = time.monotonic() + timeout
    while not re.search(pattern, proc.output):
        if proc.proc.poll() is not None or time.monotonic() > deadline:
            pytest.fail(f'no {pattern!r} in the output of {proc.proc.args}:\n{proc.output}')
        time.sleep(0.05)


def finish_publisher(pub):
    wait_output(pub, r'published \d+ acked')
    pub.write(b'go\n')
    assert pub.wait() == 0, pub.output


def rosbags_counts(path):
    """topic -> messages, read by rosbags (not our reader)."""
    from rosbags.rosbag2 import Reader
    counts = {}
    with Reader(path) as reader:
        for conn, _t, _data in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


@pytest.mark.slow
def test_record_all_picks_up_late_topics_info_and_replay(tmp_path, procs, module_ros_domain):
    out = tmp_path / 'all'
    rec = procs('record', record_argv('--output', out, '--all', '--no-fsync'))
    wait_output(rec, 'recording')
    early = procs.publisher('/early', 'string', 40)
    finish_publisher(early)
    late = procs.publisher('/late/values', 'float', 25)        # appears after the start
    finish_publisher(late)
    assert rec.stop(signal.SIGINT) == 0, rec.output
    assert 'subscribed to /early (std_msgs/msg/String)' in rec.output
    assert 'subscribed to /late/values (std_msgs/msg/Float64)' in rec.output
    counts = rosbags_counts(out)
    assert counts['/early'] == 40 and counts['/late/values'] == 25, counts
    assert [m.msg.data for m in bag.read(out, ['/late/values'])] == [float(i) for i in range(25)]

    info = subprocess.run([sys.executable, '-m', 'sm_bag.cli.info', out], capture_output=True,
                          text=True, timeout=START_TIMEOUT)
    assert info.returncode == 0, info.stderr
    text = info.stdout
    assert re.search(r'^Files: {13}all_0\.mcap$', text, re.M), text
    assert re.search(r'^Storage id: {8}mcap$', text, re.M), text
    assert re.search(r'^Bag size: {10}\d+\.\d KiB$', text, re.M), text
    assert re.search(r'^Duration: {10}\d+\.\d{9}s$', text, re.M), text
    assert re.search(r'^Start: {13}\w{3} [ \d]\d \d{4} \d\d:\d\d:\d\d\.\d{9} \(\d+\.\d{9}\)$', text, re.M), text
    total = sum(counts.values())
    assert re.search(rf'^Messages: {{10}}{total}$', text, re.M), text
    assert 'Topic: /early | Type: std_msgs/msg/String | Count: 40 | Serialization Format: cdr' in text
    assert ' ' * 19 + 'Topic: /late/values | Type: std_msgs/msg/Float64 | Count: 25 | ' \
        'Serialization Format: cdr' in text
    assert re.search(r'^Service: {11}0$', text, re.M), text

    # Replay into a fresh listener: the same counts.
    from std_msgs.msg import Float64, String
    lst = Listener(module_ros_domain)
    try:
        lst.subscribe('/early', String)
        lst.subscribe('/late/values', Float64)
        rep = procs('replay', replay_argv(out, '--wait-for-subscribers', 1, '--timeout', 60,
                                          '--topics', '/early', '/late/values'))
        assert lst.spin_until_exit(rep) == 0, rep.output
        assert len(lst.messages['/early']) == 40 and len(lst.messages['/late/values']) == 25
        assert [m.data for m in lst.messages['/early']] == [f'/early {i}' for i in range(40)]
    finally:
        lst.close()


@pytest.mark.slow
def test_untyped_topic_regex_and_exclude(tmp_path, procs):
    out = tmp_path / 'sel'
    rec = procs('record', record_argv('--output', out, '--topic', 'named', '--regex', '^/keep',
                                      '--exclude', 'skip', '--no-fsync'))
    wait_output(rec, 'recording 0 topics')
    named = procs.publisher('/named', 'float', 10)
    kept = procs.publisher('/keep/a', 'string', 12)
    finish_publisher(named)
    finish_publisher(kept)
    skipped = procs.publisher('/keep/skip', 'string', 5, subscribers=0)
    other = procs.publisher('/other', 'string', 5, subscribers=0)
    finish_publisher(skipped)
    finish_publisher(other)
    # Several polling intervals (100 ms) for the recorder to (wrongly) pick them up.
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and 'subscribed to /other' not in rec.output:
        time.sleep(0.05)
    assert rec.stop(signal.SIGINT) == 0, rec.output
    counts = rosbags_counts(out)
    assert counts == {'/named': 10, '/keep/a': 12}, counts
    topics = bag.bag_info(out).topics
    assert '/keep/skip' not in topics and '/other' not in topics


@pytest.mark.slow
def test_max_bag_size_splits_and_reads_back_whole(tmp_path, procs):
    out = tmp_path / 'split'
    rec = procs('record', record_argv('--output', out, '--topic', '/big:std_msgs/msg/String',
                                      '--max-bag-size', 4000, '--chunk-size', 1000, '--no-fsync'))
    wait_output(rec, 'recording 1 topics')
    pub = procs.publisher('/big', 'string', 300)
    finish_publisher(pub)
    assert rec.stop(signal.SIGINT) == 0, rec.output
    files = sorted(out.glob('*.mcap'), key=lambda f: int(f.stem.rsplit('_', 1)[1]))
    assert len(files) >= 3, files
    assert [f.name for f in files] == [f'split_{i}.mcap' for i in range(len(files))]
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['relative_file_paths'] == [f.name for f in files]
    assert [f['path'] for f in meta['files']] == [f.name for f in files]
    assert sum(f['message_count'] for f in meta['files']) == meta['message_count'] == 300
    assert [m.msg.data for m in bag.read(out)] == [f'/big {i}' for i in range(300)]
    assert rosbags_counts(out) == {'/big': 300}
    assert all(f.stat().st_size < 4000 + 2000 + 4096 for f in files[:-1])   # a chunk past the limit at most


def test_max_duration_stops_by_itself(tmp_path, module_ros_domain):
    out = tmp_path / 'short'
    start = time.monotonic()
    proc = subprocess.run(record_argv('--output', out, '--all', '--max-duration', 1, '--no-fsync'),
                          env=child_env(module_ros_domain), capture_output=True, text=True, timeout=START_TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - start >= 1.0
    assert (out / 'metadata.yaml').is_file()


def test_nothing_to_record_is_a_usage_error(tmp_path, module_ros_domain):
    proc = subprocess.run(record_argv('--output', tmp_path / 'x'), env=child_env(module_ros_domain),
                          capture_output=True, text=True, timeout=START_TIMEOUT)
    assert proc.returncode == 2 and 'nothing to record' in proc.stderr
    assert not (tmp_path / 'x').exists()


def test_info_of_a_truncated_bag_says_recover(tmp_path):
    with bag.BagWriter(tmp_path / 'b', fsync=False) as writer:
        writer.add_topic('/a', 'std_msgs/msg/Float64', '')
        for i in range(5):
            writer.write('/a', b'\x00\x01\x00\x00' + bytes(8), i, i)
    (file,) = (tmp_path / 'b').glob('*.mcap')
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(file.read_bytes()[:-40])
    proc = subprocess.run([sys.executable, '-m', 'sm_bag.cli.info', cut], capture_output=True,
                          text=True, timeout=START_TIMEOUT)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_info: error:') and 'sm_bag_recover' in lines[0]

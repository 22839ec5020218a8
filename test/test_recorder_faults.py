"""sm_record under SIGTERM, SIGINT and SIGKILL, and bad bags given to sm_analyze and sm_bag_recover.

Real processes over DDS: ``sm_record`` records ``test/fault_publisher.py`` (its own process,
JointState at 1 kHz with a sequence counter in position[0] and the wall time in the stamp, plus an
Int64 counter at 5 Hz), which reports how many messages it sent. Bags are read back with mcap and
rosbags. a ROS_DOMAIN_ID of its own, localhost-only discovery.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

from support import fault_publisher

PUBLISHER = fault_publisher.__file__
DOMAIN_ID = None   # the module's ROS domain: set by module_domain when the module's first test runs
RUN_RECORD = 'sm_speed_supervisor.run'
NS = '/faults'
FAST, SLOW, UNHEARD = f'{NS}/fault_js', f'{NS}/slow', f'{NS}/unheard'
TOPICS = [f'{FAST}:sensor_msgs/msg/JointState', f'{SLOW}:std_msgs/msg/Int64',
          f'{UNHEARD}:std_msgs/msg/String']
RATE = 1000.0


def env():
    e = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
             PYTHONUNBUFFERED='1')
    e.pop('ROS_LOCALHOST_ONLY', None)
    e.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return e


@pytest.fixture(scope='module', autouse=True)
def module_domain(module_ros_domain):
    global DOMAIN_ID
    DOMAIN_ID = module_ros_domain
    yield
    DOMAIN_ID = None


class Proc:
    """A process of this test, output to a file; only ever signalled by its PID."""

    def __init__(self, name, argv, tmp_path):
        self.name = name
        self.log = tmp_path / f'{name}.log'
        with open(self.log, 'wb') as out:
            self.proc = subprocess.Popen(argv, env=env(), stdout=out, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL)
        self.pid = self.proc.pid

    def text(self):
        return self.log.read_text(errors='replace')

    def check_alive(self):
        if self.proc.poll() is not None:
            pytest.fail(f'{self.name} exited with {self.proc.returncode}:\n{self.text()}')
        return True

    def signal(self, sig, timeout=20.0):
        self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            pytest.fail(f'{self.name} did not exit within {timeout} s of {sig!r}:\n{self.text()}')

    def wait(self, timeout):
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f'{self.name} still running after {timeout} s:\n{self.text()}')

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def procs():
    started = []
    yield started
    for p in started:
        p.stop()


def start_recorder(procs, tmp_path, bag_dir, *extra):
    argv = [sys.executable, '-m', 'sm_bag_transport.record', '--output', str(bag_dir),
            '--metadata', f'{RUN_RECORD}=' + json.dumps({'config': '{"case": "fault test"}'})]
    for t in TOPICS:
        argv += ['--topic', t]
    rec = Proc('sm_record', argv + list(extra), tmp_path)
    procs.append(rec)
    return rec


def start_publisher(procs, tmp_path, count, ack_timeout=10.0):
    report = tmp_path / 'published.json'
    pub = Proc('publisher', [sys.executable, str(PUBLISHER), '--namespace', NS,
                             '--topic', 'fault_js', '--rate', str(RATE), '--count', str(count),
                             '--slow-topic', 'slow', '--slow-rate', '5', '--report', str(report),
                             '--ack-timeout', str(ack_timeout)], tmp_path)
    procs.append(pub)
    return pub, report


def mapped_shm(pid):
    """Fast DDS shared-memory files a process has mapped (read before it is killed)."""
    try:
        with open(f'/proc/{pid}/maps') as f:
            return {line.split()[-1] for line in f if '/dev/shm/fastrtps_' in line}
    except OSError:
        return set()


def remove_orphaned_shm(paths):
    """After a SIGKILL: remove the killed process's segments that no live process maps."""
    in_use = set()
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            in_use |= mapped_shm(int(entry))
    for path in paths - in_use:
        for p in (path, path + '_el'):
            try:
                os.unlink(p)
            except OSError:
                pass


def seq_of(msg):
    return int(msg.position[0])


def stamp_ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def read_with_mcap(mcap_file):
    """topic -> [(log_time, publish_time, decoded)] in log-time order, with mcap's seeking reader."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {}
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, decoded))
        counts = {summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items()}
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    return out, counts, records


def read_with_rosbags(bag_dir):
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([bag_dir]) as reader:
        connections = {c.topic: c.msgcount for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(raw, connection.msgtype)))
    return out, connections


def check_complete_bag(bag_dir, expected):
    """Summary, footer, metadata.yaml and the rosbag2 record agree with ``expected`` counts."""
    files = list(bag_dir.glob('*.mcap'))
    assert len(files) == 1
    by_mcap, summary_counts, records = read_with_mcap(files[0])
    assert {t: len(v) for t, v in by_mcap.items()} == {t: n for t, n in expected.items() if n}
    assert {t: summary_counts.get(t, 0) for t in expected} == expected
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == sum(expected.values())
    assert info['relative_file_paths'] == [files[0].name]
    assert info['files'][0]['message_count'] == sum(expected.values())
    assert {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']} == expected
    log_times = [m[0] for msgs in by_mcap.values() for m in msgs]
    assert info['starting_time']['nanoseconds_since_epoch'] == min(log_times)
    assert info['duration']['nanoseconds'] == max(log_times) - min(log_times)
    serialized = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert serialized['message_count'] == sum(expected.values())
    assert json.loads(records[RUN_RECORD]['config']) == {'case': 'fault test'}
    by_rosbags, connections = read_with_rosbags(bag_dir)
    assert connections == expected
    assert {t: len(v) for t, v in by_rosbags.items()} == {t: n for t, n in expected.items() if n}
    return by_mcap


def wait_for(predicate, timeout, what, progress=None, poll=0.02):
    """Poll ``predicate`` until true; fail after ``timeout`` s, or with ``progress`` (a function) after ``timeout``
    s in which ``progress()`` did not change (a slow run that advances is never cut off by a total)."""
    seen = progress() if progress else None
    deadline = time.monotonic() + timeout
    while not predicate():
        if progress is not None and progress() != seen:
            seen, deadline = progress(), time.monotonic() + timeout
        elif time.monotonic() > deadline:
            pytest.fail(f'{"no progress" if progress else "timed out"} after {timeout} s waiting for {what}')
        time.sleep(poll)


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'SIGINT'])
def test_stop_signal_finishes_the_bag(tmp_path, procs, sig):
    bag_dir = tmp_path / 'bag'
    rec = start_recorder(procs, tmp_path, bag_dir)
    pub, report = start_publisher(procs, tmp_path, count=1500)
    assert pub.wait(90) == 0, pub.text()
    sent = json.loads(report.read_text())
    assert sent['acked'], sent
    rec.check_alive()
    assert rec.signal(sig) == 0, rec.text()
    assert f'sm_record: wrote {sent["sent"][FAST] + sent["sent"][SLOW]} messages' in rec.text()
    expected = {FAST: sent['sent'][FAST], SLOW: sent['sent'][SLOW], UNHEARD: 0}
    assert expected[FAST] == 1500 and expected[SLOW] >= 5
    by_mcap = check_complete_bag(bag_dir, expected)
    assert [seq_of(m) for _, _, m in by_mcap[FAST]] == list(range(1500))
    assert [m.data for _, _, m in by_mcap[SLOW]] == list(range(expected[SLOW]))


def flushed_messages(mcap_file):
    """(topic, log_time, data) of every message in the chunks on disk so far: mcap's streaming reader up to
    the first incomplete record (the chunk the recorder is writing, or the break a SIGKILL left)."""
    from mcap.reader import NonSeekingReader
    out = []
    try:
        with open(mcap_file, 'rb') as f:
            for _schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append((channel.topic, message.log_time, bytes(message.data)))
    except Exception:
        pass     # the end of what is flushed (or no file yet)
    return out


#: What must be on disk before the kill: many chunks' worth of the fast topic and a few of the slow one (counts,
#: so a slow machine only takes longer to get there).
KILL_AFTER = {FAST: 1000, SLOW: 5}


def test_sigkill_loses_only_what_was_not_yet_flushed(tmp_path, procs):
    from mcap.reader import make_reader

    bag_dir = tmp_path / 'bag'
    rec = start_recorder(procs, tmp_path, bag_dir)
    pub, report = start_publisher(procs, tmp_path, count=0, ack_timeout=1.0)
    mcap_file = bag_dir / 'bag_0.mcap'
    on_disk = []

    def flushed_enough():
        on_disk[:] = flushed_messages(mcap_file)
        return all(sum(1 for t, _, _ in on_disk if t == topic) >= n for topic, n in KILL_AFTER.items())
    # Fails only after 30 s in which no new chunk reached the disk.
    wait_for(lambda: rec.check_alive() and pub.check_alive() and flushed_enough(), 30.0,
             f'{KILL_AFTER} messages flushed to {mcap_file}', progress=lambda: len(on_disk), poll=0.1)
    # A probe on the fast topic, matched after the recorder (the publisher started for the recorder alone): it
    # tells when the publisher has sent past the kill.
    from support.probe import Probe
    probe = Probe(DOMAIN_ID, name='sigkill_probe')
    try:
        heard = probe.sub(FAST)
        probe.wait_until(lambda: pub.check_alive() and heard, timeout=30.0, what=f'the probe hearing {FAST}')
        rec.check_alive()
        shm = mapped_shm(rec.pid)
        before_kill = flushed_messages(mcap_file)    # on disk just before the kill: all of it must come back
        kill_ns = time.time_ns()
        os.kill(rec.pid, signal.SIGKILL)
        rec.proc.wait(10)
        remove_orphaned_shm(shm)
        # The publisher goes on past the kill (a message stamped after it): so something was surely lost.
        probe.wait_until(lambda: pub.check_alive() and any(stamp_ns(m) > kill_ns for _, m in heard), timeout=30.0,
                         what='a message published after the kill', progress=lambda: len(heard))
    finally:
        probe.close()
    assert pub.signal(signal.SIGINT) == 0, pub.text()
    sent = json.loads(report.read_text())['sent']
    assert rec.proc.returncode == -signal.SIGKILL
    assert not (bag_dir / 'metadata.yaml').exists()

    # The file left behind: no summary (make_reader fails or finds none), but mcap's streaming
    # reader reads it up to the break.
    with open(mcap_file, 'rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:
            summary = None
    assert summary is None
    streamed = flushed_messages(mcap_file)
    assert len(streamed) >= len(before_kill) >= sum(KILL_AFTER.values())
    assert streamed[:len(before_kill)] == before_kill     # what was on disk before the kill is still there

    # sm_bag_recover, as a process.
    out = tmp_path / 'recovered'
    proc = subprocess.run([sys.executable, '-m', 'sm_bag.cli.recover', str(bag_dir),
                           '--output', str(out)], capture_output=True, text=True, timeout=120,
                          env=env())
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert 'damage starts at byte' in proc.stdout

    by_mcap, summary_counts, records = read_with_mcap(next(out.glob('*.mcap')))
    by_rosbags, connections = read_with_rosbags(out)
    counts = {t: len(v) for t, v in by_mcap.items()}
    assert f'  {FAST}: {counts[FAST]}' in proc.stdout and f'  {SLOW}: {counts[SLOW]}' in proc.stdout
    assert {t: len(v) for t, v in by_rosbags.items()} == counts
    assert summary_counts == counts and {t: n for t, n in connections.items() if n} == counts
    assert json.loads(records[RUN_RECORD]['config']) == {'case': 'fault test'}
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == sum(counts.values())
    # What the streaming reader got is exactly what was recovered.
    assert sorted((t, lt, bytes(d)) for t, lt, d in streamed) == sorted(
        (t, lt, bytes(raw)) for t, lt, raw in _raw(next(out.glob('*.mcap'))))

    # Everything before the break intact, in order, no gap: every message flushed before the kill is there, and
    # what is lost is only the tail the recorder had not flushed yet (counted, not timed: all of it later than
    # the last flushed message and published before the publisher stopped).
    fast = [m for _, _, m in by_mcap[FAST]]
    assert [seq_of(m) for m in fast] == list(range(len(fast)))
    assert [seq_of(m) for _, m in by_rosbags[FAST]] == list(range(len(fast)))
    flushed_fast = sum(1 for t, _, _ in before_kill if t == FAST)
    assert flushed_fast >= KILL_AFTER[FAST] and len(fast) >= flushed_fast
    assert stamp_ns(fast[-1]) < kill_ns          # the recorder recorded nothing after its death
    lost = sent[FAST] - len(fast)
    assert lost > 0, 'the publisher sent past the kill: those messages cannot be in the bag'
    slow = [m.data for _, _, m in by_mcap[SLOW]]
    flushed_slow = sum(1 for t, _, _ in before_kill if t == SLOW)
    assert slow == list(range(len(slow))) and len(slow) >= flushed_slow >= KILL_AFTER[SLOW]
    assert len(slow) <= sent[SLOW]
    lost_s = (kill_ns - stamp_ns(fast[-1])) / 1e9
    print(f'SIGKILL: {len(fast)} of {sent[FAST]} fast messages recovered ({flushed_fast} seen on disk before the '
          f'kill, {lost} lost); the last one stamped {lost_s * 1000:.0f} ms before the kill')


def _raw(mcap_file):
    from mcap.reader import make_reader
    with open(mcap_file, 'rb') as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            yield channel.topic, message.log_time, message.data


# ------------------------------------------------------------- bad files, as processes -------

def _bad_inputs(tmp_path):
    """name -> path: bags neither sm_analyze nor sm_bag_recover can use."""
    import sm_bag as bag
    good = bag.BagWriter(tmp_path / 'good', chunk_size=1024, fsync=False)
    good.add_metadata(RUN_RECORD, {'config': '{}'})
    good.add_topic('/x', 'std_msgs/msg/Int64', '')
    for i in range(200):
        good.write('/x', b'\x00\x01\x00\x00' + i.to_bytes(8, 'little'), i, i)
    good.close()
    data = good.path.read_bytes()
    cases = {'missing file': tmp_path / 'missing.mcap', 'empty directory': tmp_path / 'empty'}
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'zero.mcap').write_bytes(b'')
    cases['empty file'] = tmp_path / 'zero.mcap'
    (tmp_path / 'text.mcap').write_text('definitely not a bag\n' * 30)
    cases['not MCAP'] = tmp_path / 'text.mcap'
    (tmp_path / 'cut_magic.mcap').write_bytes(data[:6])
    cases['truncated in the magic'] = tmp_path / 'cut_magic.mcap'
    (tmp_path / 'other').mkdir()
    (tmp_path / 'other' / 'notes.txt').write_text('no bag')
    cases['directory without .mcap'] = tmp_path / 'other'
    from mcap.writer import Writer
    with open(tmp_path / 'json.mcap', 'wb') as f:
        w = Writer(f)
        w.start(profile='', library='test')
        channel = w.register_channel('/x', 'json', w.register_schema('X', 'jsonschema', b'{}'))
        w.add_message(channel, 1, b'{}', 1)
        w.finish()
    cases['wrong schema (not ROS 2)'] = tmp_path / 'json.mcap'
    return cases, data


def _analyze_only_inputs(tmp_path, data):
    """Valid ROS 2 bags that are no sm_paper run: sm_analyze refuses, sm_bag_recover accepts."""
    import sm_bag as bag
    cases = {}
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 2])
    cases['truncated'] = tmp_path / 'cut.mcap'
    norun = bag.BagWriter(tmp_path / 'norun', fsync=False)
    norun.add_topic('/x', 'std_msgs/msg/Int64', '')
    norun.write('/x', b'\x00\x01\x00\x00' + bytes(8), 1, 1)
    norun.close()
    cases['no run metadata'] = tmp_path / 'norun'
    wrong = bag.BagWriter(tmp_path / 'wrong_type', fsync=False)
    from bringup_scripts.experiments.scenarios import paper_case
    wrong.add_metadata(RUN_RECORD, {'config': json.dumps(paper_case('regular', 4).to_dict())})
    wrong.add_topic('/controller_state', 'std_msgs/msg/Int64', '')
    wrong.write('/controller_state', b'\x00\x01\x00\x00' + bytes(8), 1, 1)
    wrong.close()
    cases['wrong schema (topic type)'] = tmp_path / 'wrong_type'
    return cases


def _command(name, module):
    exe = shutil.which(name)
    return [exe] if exe else [sys.executable, '-m', module]


def _run(cmd, tmp_path):
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env(),
                          cwd=tmp_path)
    return proc


def _assert_one_error_line(proc, what):
    assert proc.returncode != 0, (what, proc.stdout, proc.stderr)
    assert 'Traceback' not in proc.stderr, (what, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and ': error: ' in lines[0], (what, proc.stderr)


def test_bad_files_give_one_error_line(tmp_path):
    cases, data = _bad_inputs(tmp_path)
    analyze_only = _analyze_only_inputs(tmp_path, data)
    analyze = _command('sm_analyze', 'bringup_scripts.tools.analyze')
    recover = _command('sm_bag_recover', 'sm_bag.cli.recover')
    for name, path in {**cases, **analyze_only}.items():
        proc = _run(analyze + [str(path), '--out', str(tmp_path / 'analysis'), '--no-plots'],
                    tmp_path)
        _assert_one_error_line(proc, f'sm_analyze, {name}')
    assert not (tmp_path / 'analysis').exists()
    for name, path in cases.items():
        proc = _run(recover + [str(path), '--output', str(tmp_path / 'r' / name.split()[0])],
                    tmp_path)
        _assert_one_error_line(proc, f'sm_bag_recover, {name}')
        assert not (tmp_path / 'r' / name.split()[0]).exists()
    # Valid ROS 2 bags that are no run of ours: recovered.
    for name, path in analyze_only.items():
        proc = _run(recover + [str(path), '--output', str(tmp_path / 'ok' / name.split()[0])],
                    tmp_path)
        assert proc.returncode == 0 and 'recovered' in proc.stdout, (name, proc.stderr)
    # Existing output: refused without --force.
    proc = _run(recover + [str(analyze_only['truncated']), '--output',
                           str(tmp_path / 'ok' / 'truncated')], tmp_path)
    _assert_one_error_line(proc, 'sm_bag_recover onto an existing output')
    assert '--force' in proc.stderr
    proc = _run(recover + [str(analyze_only['truncated']), '--output',
                           str(tmp_path / 'ok' / 'truncated'), '--force'], tmp_path)
    assert proc.returncode == 0, proc.stderr
    for cmd in (analyze, recover):
        proc = _run(cmd + ['--help'], tmp_path)
        assert proc.returncode == 0 and 'usage:' in proc.stdout

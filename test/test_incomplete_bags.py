"""Report, never fill: a lock-step bag with messages removed is analysed with NaN where values are
missing, counted in results.json, and refused (exit 3) without --allow-incomplete; a run that stops
advancing is aborted by the progress watchdog, whatever its total time.

The bags are a real recorded run rewritten with the mcap library, the removed messages left out.
"""

import dataclasses
import json
import os
import signal
import threading
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from sm_bag import BagProgress
from bringup_scripts.experiments.bag_analysis import EXIT_INCOMPLETE
from bringup_scripts.experiments.graph import run_graph
from bringup_scripts.experiments.scenarios import paper_case
from sm_launch.process import LaunchError, child_pids, cmdline
from bringup_scripts.tools import analyze

pytestmark = pytest.mark.graph   # bags recorded from graph runs

TS_NS = 1_000_000  # regular case 4: Ts = 1 ms


@pytest.fixture(scope='module')
def recorded(tmp_path_factory, module_ros_domain):
    out = tmp_path_factory.mktemp('run')
    config = dataclasses.replace(paper_case('regular', 4), lambda_end=0.8)
    trace, extra = run_graph(config, str(out), domain_id=module_ros_domain)
    assert config.sample_time == TS_NS / 1e9
    [source] = sorted(p for p in os.listdir(extra['bag']) if p.endswith('.mcap'))
    return config, trace, os.path.join(extra['bag'], source)


def header_k(data):
    """The sample index of a JointState's CDR header stamp (the bytes after the encapsulation)."""
    sec, nanosec = np.frombuffer(data[4:12], dtype='<u4')
    return (int(sec) * 10**9 + int(nanosec)) // TS_NS


def rewrite(source, target, drop):
    """Copy ``source`` (schemas, channels, metadata, messages) leaving out ``{topic: range of k}``;
    returns ``{topic: set of k}`` of the copied per-sample messages."""
    kept = {}
    with open(source, 'rb') as f, open(target, 'wb') as g:
        reader = make_reader(f)
        writer = Writer(g)
        header = reader.get_header()
        writer.start(profile=header.profile, library=header.library)
        summary = reader.get_summary()
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], c.metadata)
                    for cid, c in summary.channels.items()}
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            k = header_k(message.data) if channel.topic in PER_SAMPLE else None
            if k is not None and k in drop.get(channel.topic, ()):
                continue
            if k is not None:
                kept.setdefault(channel.topic, set()).add(k)
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time,
                               message.sequence)
        writer.finish()
    return kept


PER_SAMPLE = ('/joint_states', '/joint_speed_desired', '/joint_speed_saturated', '/controller_state',
              '/supervisor_state')


def ranges(ks):
    out = []
    for k in sorted(ks):
        if out and k == out[-1][1] + 1:
            out[-1][1] = k
        else:
            out.append([k, k])
    return out


def analyse(bag, out, capsys, *extra):
    capsys.readouterr()
    code = analyze.main([bag, '--out', str(out), '--no-plots', *extra])
    return code, capsys.readouterr().err


def test_first_200_supervisor_states_removed(recorded, tmp_path, capsys):
    config, source_trace, source = recorded
    n = len(source_trace)
    assert n > 300
    bag = str(tmp_path / 'b.mcap')
    kept = rewrite(source, bag, {'/supervisor_state': range(200)})
    # Whatever else the source bag lacks is reported too (expected from the copy itself).
    lost = set(range(n - 1)) - kept['/supervisor_state']   # the last state (k = n-1) is used by no sample
    assert set(range(200)) <= lost

    code, err = analyse(bag, tmp_path / 'refused', capsys)
    assert code == EXIT_INCOMPLETE
    [line] = err.splitlines()
    assert line.startswith('sm_analyze: error: ') and '/supervisor_state samples ' in line, err
    shown = ', '.join(f'{a}-{b}' if a != b else f'{a}' for a, b in ranges(lost)[:3])
    assert f'/supervisor_state samples {shown}' in line, line
    assert not (tmp_path / 'refused' / 'results.json').exists()

    code, err = analyse(bag, tmp_path / 'allowed', capsys, '--allow-incomplete')
    assert code == 0, err
    warnings = [line for line in err.splitlines() if 'warning:' in line]
    assert len(warnings) == 1 and '/supervisor_state samples' in warnings[0], err
    [result] = json.loads((tmp_path / 'allowed' / 'results.json').read_text())
    incomplete = result['incomplete_samples']
    assert incomplete['topics']['/supervisor_state'] == ranges(lost)
    data = np.load(tmp_path / 'allowed' / f'{config.name}.npz')
    rows = sorted(k + 1 for k in lost)                      # state k is what sample k+1 uses
    assert np.all(np.isnan(data['f_sm'][rows])) and np.all(np.isnan(data['u'][rows]))
    measured = np.setdiff1d(np.arange(1, n), rows)
    assert not np.any(np.isnan(data['f_sm'][measured]))
    np.testing.assert_array_equal(data['f_sm'][measured], source_trace['f_sm'][measured])
    assert incomplete['count'] >= len(rows) and result['samples'] == n


def test_whole_rows_removed_in_the_middle_are_nan_with_the_right_count_and_time(recorded, tmp_path, capsys):
    config, source_trace, source = recorded
    n = len(source_trace)
    gone = range(400, 450)
    bag = str(tmp_path / 'b.mcap')
    kept = rewrite(source, bag, {'/controller_state': gone, '/joint_speed_desired': gone})
    assert max(kept['/controller_state']) == n - 1
    code, err = analyse(bag, tmp_path / 'a', capsys, '--allow-incomplete')
    assert code == 0, err
    [result] = json.loads((tmp_path / 'a' / 'results.json').read_text())
    data = np.load(tmp_path / 'a' / f'{config.name}.npz')
    assert result['samples'] == len(data['t']) == n
    np.testing.assert_array_equal(data['t'], np.arange(n) * TS_NS / 1e9)  # k * Ts, stamps in ns
    assert result['completion_time_s'] == pytest.approx(n * config.sample_time, abs=1e-12)
    for name in ('lam', 'lambda_dot', 'error', 'p', 'q_dot_d'):
        assert np.all(np.isnan(data[name][400:450])), name
        assert not np.any(np.isnan(data[name][450:])), name
    # joint_speed_saturated was kept, and joint_states: their columns are measured.
    assert not np.any(np.isnan(data['q'][400:450])) and not np.any(np.isnan(data['q_dot_ds'][400:450]))
    assert [400, 449] in result['incomplete_samples']['topics']['/controller_state']


def test_a_missing_saturated_speed_is_the_command_the_simulator_applied(recorded, tmp_path, capsys):
    """joint_states (k+1).velocity is the command applied at sample k, bit for bit: a lost
    joint_speed_saturated (k) is taken from there and nothing is reported for it."""
    config, source_trace, source = recorded
    bag = str(tmp_path / 'b.mcap')
    rewrite(source, bag, {'/joint_speed_saturated': range(260, 280)})
    code, err = analyse(bag, tmp_path / 'a', capsys, '--allow-incomplete')
    assert code == 0, err
    data = np.load(tmp_path / 'a' / f'{config.name}.npz')
    np.testing.assert_array_equal(data['q_dot_ds'], source_trace['q_dot_ds'])
    [result] = json.loads((tmp_path / 'a' / 'results.json').read_text())
    assert '/joint_speed_saturated' not in result['incomplete_samples']['topics']


def test_a_stopped_controller_is_aborted_by_the_progress_watchdog(tmp_path, ros_domain):
    """SIGSTOP the controller once the bag shows samples: the run is aborted after the stall timeout,
    naming the controller's samples and the stopped process (no total time limit is involved)."""
    config = paper_case('regular', 4)
    outcome = {}

    def run():
        try:
            outcome['result'] = run_graph(config, str(tmp_path), domain_id=ros_domain, stall_timeout=30.0)
        except LaunchError as exc:
            outcome['error'] = exc

    before = child_pids()
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    progress = BagProgress(tmp_path / 'bags' / config.name, '/controller_state')
    while progress.poll() is None:
        assert thread.is_alive(), f'the run ended before any sample was recorded: {outcome}'
        time.sleep(0.1)
    [pid] = [c for c in child_pids() - before if '/lib/kinematic_controller/' in cmdline(c)]
    os.kill(pid, signal.SIGSTOP)
    thread.join(300.0)
    assert not thread.is_alive(), 'the watchdog never ended the stalled run'
    text = str(outcome.get('error'))
    assert 'error' in outcome, outcome
    assert "the controller's samples (/controller_state in " in text and 'did not advance for 30 s' in text, text
    assert 'stopped by a signal (SIGSTOP, a debugger): kinematic_controller' in text, text

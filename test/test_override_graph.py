"""The operator's speed override and ~/pause through the real graph, stepped by a separate process (support/override_driver.py).

The schedule 1 -> 0.3 -> 0 -> 1 runs in lock-step (stamped by sample: two runs give the same numbers to
1e-9, each step in force at exactly its sample) and in real time (plus a pause and a resume): the path
speed never exceeds f_SM * lambda_dot_d * s once s has ramped, moves by bounded steps, and the path error
stays within 1.1 x that of the run without override (lock-step; in real time on this machine the
error is set by missed deadlines and stale path speeds, in a run with or without override alike, so it
is not compared there).
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bringup_scripts.experiments.batch import run_batch
from bringup_scripts.experiments.graph import RealtimeOptions, run_graph
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.experiments.trace import FIELDS
from sm_launch.process import graph_environment
from sm_runtime.liveness import resolve_max_deceleration
from sm_speed_supervisor.supervision import DEFAULT_OVERRIDE_RISE_S

pytestmark = [pytest.mark.slow, pytest.mark.graph]

DRIVER = Path(__file__).parent / 'support' / 'override_driver.py'
#: (sample k, s): in force from the answer to pair k, i.e. from trace row k + 1.
SCHEDULE = [(1000, 0.3), (2000, 0.0), (3000, 1.0)]
#: Real time: by answers; the pause while s = 0.3.
REALTIME_SCHEDULE = [(1000, 0.3), (1600, 'pause'), (1900, 'resume'), (2300, 0.0), (2600, 1.0)]
#: How long the driver may take to exit once the run has ended (it only reports then).
DRIVER_EXIT_S = 60.0


def run_with_driver(config, out, steps, domain, mode='lockstep', realtime=None):
    report = out / 'driver.json'
    args = [sys.executable, str(DRIVER), '--sample-time', str(config.sample_time), '--lambda-dot-d',
            str(config.lambda_dot), '--report', str(report)] + [f'--step={k}:{a}' for k, a in steps]
    if mode == 'lockstep':
        args.append('--stamped')
    with open(out / 'driver.log', 'w') as log:
        driver = subprocess.Popen(args, env=graph_environment(domain), stdout=log, stderr=subprocess.STDOUT)
        try:
            trace, extra = run_graph(config, str(out), mode=mode, domain_id=domain, realtime=realtime)
            driver.wait(timeout=DRIVER_EXIT_S)
        finally:
            if driver.poll() is None:
                driver.terminate()
                driver.wait()
    sent = json.loads(report.read_text()) if report.exists() else None
    assert driver.returncode == 0 and sent['done'], f'the driver did not see its schedule in force: {sent}'
    return trace, extra, sent


def steps_per_sample(config):
    """(largest fall, largest rise) of s in one sample, with the default parameters."""
    down = resolve_max_deceleration(0.0, config.lambda_dot, config.sample_time) * config.sample_time
    up = config.lambda_dot / DEFAULT_OVERRIDE_RISE_S * config.sample_time
    return down / config.lambda_dot, up / config.lambda_dot


def derived_s(lambda_dot, f_sm, config):
    """s = lambda_dot / (f_SM lambda_dot_d) where f_SM is away from 0 (NaN elsewhere: not measurable)."""
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(f_sm > 1e-6, lambda_dot / (f_sm * config.lambda_dot), np.nan)


#: Errors below this (m, rad) are rounding: 1.1 x a reference of 1e-14 says nothing.
ROUNDING = 1e-12
#: From this sample on the start's offset from the path has decayed (in either run): the error is the tracking's.
CONVERGED_K = 2000


def error_peaks(trace, first=0):
    """Largest position and orientation error from sample ``first`` on (real time: of the samples in the bag)."""
    error = np.asarray(trace['error'])[first:]
    position, orientation = np.linalg.norm(error[:, :3], axis=1), np.linalg.norm(error[:, 3:], axis=1)
    assert np.isfinite(position).sum() > len(position) // 2, 'most samples are missing'
    return np.nanmax(position), np.nanmax(orientation)


def assert_error_within(trace, reference):
    """The whole run's peak (the start's offset) and the tracking's (from CONVERGED_K) within 1.1 x the reference's."""
    for first in (0, CONVERGED_K):
        for ours, ref in zip(error_peaks(trace, first), error_peaks(reference, first)):
            assert ours <= 1.1 * ref + ROUNDING, f'from sample {first}: {ours} > 1.1 x {ref}'


@pytest.fixture(scope='module')
def config():
    return paper_case('regular', 4)


@pytest.fixture(scope='module')
def lockstep_runs(tmp_path_factory, config, module_ros_domain):
    runs = []
    for name in ('first', 'second'):
        out = tmp_path_factory.mktemp(f'override-{name}')
        runs.append(run_with_driver(config, out, SCHEDULE, module_ros_domain))
    return runs


def test_lockstep_two_runs_with_the_same_schedule_by_sample_are_equal(lockstep_runs):
    (first, _, _), (second, _, _) = lockstep_runs
    assert first.finished and second.finished and len(first) == len(second) > 6000
    for name in FIELDS:
        np.testing.assert_allclose(first[name], second[name], rtol=0, atol=1e-9, err_msg=name)


def test_lockstep_each_step_is_in_force_at_its_sample_and_s_moves_within_the_bounds(lockstep_runs, config):
    trace, _, _ = lockstep_runs[0]
    lambda_dot, f_sm = np.asarray(trace['lambda_dot']), np.asarray(trace['f_sm'])
    s = derived_s(lambda_dot, f_sm, config)
    down, up = steps_per_sample(config)
    before = 1.0
    for k, value in SCHEDULE:
        row = k + 1  # the answer to pair k is lambda_dot(k + 1)
        assert s[row - 1] == pytest.approx(before, abs=1e-9), f'step {value} at k={k} came early'
        expected = max(value, before - down) if value < before else min(value, before + up)
        assert s[row] == pytest.approx(expected, abs=1e-9), f'step {value} at k={k}'
        before = value
    ds = np.diff(s)
    ds = ds[np.isfinite(ds)]
    assert ds.min() >= -down - 1e-9 and ds.max() <= up + 1e-9
    step = np.abs(np.diff(lambda_dot))
    assert step.max() <= config.a_f * config.sample_time * config.lambda_dot + max(down, up) * config.lambda_dot + 1e-9


def test_lockstep_the_path_speed_stays_under_the_commanded_override_after_each_ramp(lockstep_runs, config):
    trace, _, _ = lockstep_runs[0]
    lambda_dot, f_sm = np.asarray(trace['lambda_dot']), np.asarray(trace['f_sm'])
    down, _ = steps_per_sample(config)
    commanded = np.ones(len(lambda_dot))
    ramping = np.zeros(len(lambda_dot), dtype=bool)
    before = 1.0
    for k, value in SCHEDULE:
        commanded[k + 1:] = value
        if value < before:
            ramping[k + 1:k + 1 + math.ceil((before - value) / down)] = True
        before = value
    bound = f_sm * config.lambda_dot * commanded
    assert np.all((lambda_dot <= bound + 1e-12) | ramping)
    stopped = ~ramping & (commanded == 0.0)
    assert stopped.sum() > 900 and np.all(lambda_dot[stopped] == 0.0)
    lam = np.asarray(trace['lam'])
    assert np.all(lam[stopped] == lam[np.argmax(stopped)])  # the path stands while s = 0


def test_lockstep_path_error_within_1_1_of_the_run_without_override(lockstep_runs, config):
    trace, _, _ = lockstep_runs[0]
    assert_error_within(trace, run_batch(config))  # the graph equals batch (test_graph_e2e)


@pytest.fixture(scope='module')
def realtime_runs(tmp_path_factory, config, module_ros_domain):
    out = tmp_path_factory.mktemp('realtime-override')
    return run_with_driver(config, out, REALTIME_SCHEDULE, module_ros_domain, mode='realtime', realtime=RealtimeOptions())


def supervisor_states(bag):
    """(stamp ns, f_SM, lambda_dot) of every supervisor_state in the bag, read with rosbags."""
    from rosbags.highlevel import AnyReader
    rows = []
    with AnyReader([Path(bag)]) as reader:
        connections = [c for c in reader.connections if c.topic == '/supervisor_state']
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            rows.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, msg.position[0], msg.position[2]))
    rows.sort()
    return np.asarray(rows)


def test_realtime_override_and_pause_follow_the_schedule_within_the_bounds(realtime_runs, config):
    trace, extra, sent = realtime_runs
    assert trace.finished  # resumed after the pause
    assert [reply[0] for reply in sent['pause_replies']] == [True, True]
    states = supervisor_states(extra['bag'])
    stamps = states[:, 0]
    k = stamps // int(round(config.sample_time * 1e9))
    f_sm, lambda_dot = states[:, 1], states[:, 2]
    s = derived_s(lambda_dot, f_sm, config)
    down, up = steps_per_sample(config)
    ds = np.diff(s)
    ds = ds[np.isfinite(ds) & (np.diff(k) == 1)]  # consecutive answers (the bag may lack some in real time)
    assert ds.size > 100 and ds.min() >= -down - 1e-9 and ds.max() <= up + 1e-9
    # Between an entry's send and the next one: s moves only toward the entry's value; once there, it stays.
    entries = [(stamp, action) for _, action, _, stamp in sent['sent']]
    commanded = 1.0
    for (sent_at, action), following in zip(entries, entries[1:] + [(stamps[-1] + 1, None)]):
        window = (stamps > sent_at) & (stamps <= following[0])
        if action == 'pause':
            reached = np.flatnonzero(window & (lambda_dot == 0.0))
            assert reached.size and np.all(lambda_dot[reached[0]:np.flatnonzero(window)[-1] + 1] == 0.0)
            continue
        commanded = commanded if action == 'resume' else action
        bound = f_sm * config.lambda_dot * commanded
        at = np.flatnonzero(window & np.isclose(lambda_dot, bound, rtol=0, atol=1e-9))
        if not at.size and following[1] is None:
            # The run ended while s still ramped toward the last command (real time: how many answers came
            # after it is the machine's speed): then s only moved toward it, within the bound.
            last = np.flatnonzero(window & np.isfinite(s))
            assert last.size and np.all(np.diff(s[last]) * np.sign(commanded - s[last][:-1]) >= -1e-9), action
            assert np.all(lambda_dot[last] <= f_sm[last] * config.lambda_dot * commanded + 1e-9), action
            continue
        assert at.size, f'{action} sent after the pair stamped {sent_at} ns was never in force'
        after = slice(at[0], np.flatnonzero(window)[-1] + 1)
        assert np.all(lambda_dot[after] <= bound[after] + 1e-9), action

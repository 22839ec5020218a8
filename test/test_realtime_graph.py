"""Real-time mode: the graph runs a paper case with the simulator as its only time master.

Function only, no timing: the run finishes, the supervisor's path speed stays in [0, lambda_dot_d],
the simulator reports its ticks, deadline misses and skipped samples consistently (every period on its
grid a tick or a skipped sample), and the decimated topics are decimated (by stamps and the controller's
own path parameter, whatever the recorder lost). ``RealtimeStats`` is checked on made-up ticks.
"""

import os

import numpy as np
import pytest

from sm_bag import read
from bringup_scripts.experiments.graph import RealtimeOptions, run_graph
from bringup_scripts.experiments.scenarios import paper_case
from puma_sim.node import RealtimeStats



def test_realtime_stats_counts_misses_and_skips_and_drops_the_tail():
    stats = RealtimeStats()
    stats.tick(0, False, 0, False)                 # before the first command: not counted
    for k in range(1, 11):
        stats.tick(k * 1_000_000, k not in (3, 4), 2 if k == 6 else 0, True)
    stats.tick(11_000_000, False, 0, True)         # after the last on-time command: the run is over
    stats.answered(400_000)
    s = stats.summary()
    assert s['ticks'] == 10 and s['deadline_misses'] == 2 and s['skipped_samples'] == 2
    assert s['rate_hz'] == pytest.approx(1000.0)
    assert s['period_p50_s'] == pytest.approx(1e-3) and s['command_latency_p50_s'] == pytest.approx(4e-4)
    assert RealtimeStats().summary() == {'ticks': 0, 'deadline_misses': 0, 'skipped_samples': 0}


@pytest.fixture(scope='module')
def realtime_case4(tmp_path_factory, module_ros_domain):
    out = tmp_path_factory.mktemp('realtime')
    config = paper_case('regular', 4)
    trace, extra = run_graph(config, str(out), mode='realtime', domain_id=module_ros_domain,
                             realtime=RealtimeOptions(decimation=10))
    return config, trace, extra


@pytest.mark.graph
def test_realtime_graph_runs_the_case_and_keeps_the_path_speed_in_range(realtime_case4):
    config, trace, _ = realtime_case4
    assert trace.finished
    assert len(trace) > 1000
    # Over the measured rows (NaN: not in the bag; supervisor_state is every 10th sample here).
    lambda_dot, f_sm, q_dot_ds = (trace[name][~np.isnan(trace[name])] for name in ('lambda_dot', 'f_sm', 'q_dot_ds'))
    assert np.all(lambda_dot >= 0.0) and np.all(lambda_dot <= config.lambda_dot + 1e-12)
    assert np.max(lambda_dot) > 0.0  # the path did move
    assert np.all(np.abs(q_dot_ds) <= config.q_dot_max + 1e-12)
    assert f_sm.size and np.all((f_sm >= 0.0) & (f_sm <= 1.0))


@pytest.mark.graph
def test_realtime_simulator_reports_ticks_misses_and_skips(realtime_case4):
    config, _, extra = realtime_case4
    stats = extra['realtime']
    # Every sample period between the first and the last counted tick is a tick or a reported skipped sample:
    # ticks fall on a k*Ts grid and a late one integrates (and counts) the periods it overran. Holds at any speed.
    span_samples = (stats['t_last_unix'] - stats['t_first_unix']) / config.sample_time
    assert stats['ticks'] + stats['skipped_samples'] >= span_samples - 1e-3, (stats, span_samples)
    # ... and never more ticks than grid periods: a tick takes the first deadline after the one before.
    assert stats['ticks'] - 1 <= span_samples + 1 + 1e-3, (stats, span_samples)
    assert 0 <= stats['deadline_misses'] <= stats['ticks']
    assert stats['skipped_samples'] >= 0
    assert stats['rate_hz'] > 0 and 0 < stats['period_p50_s'] <= stats['period_p99_s'] <= stats['period_max_s']
    assert stats['t_first_unix'] < stats['t_last_unix']


@pytest.mark.graph
def test_realtime_decimation_thins_the_state_topics_only(realtime_case4):
    config, _, extra = realtime_case4
    stamps, controller = {}, []
    for item in read(extra['bag'], ['/joint_states', '/ee_pose', '/supervisor_state', '/controller_state']):
        stamps.setdefault(item.topic, set()).add(item.msg.header.stamp.sec * 10**9 + item.msg.header.stamp.nanosec)
        if item.topic == '/controller_state':
            controller.append(tuple(item.msg.position[:2]))   # (lambda, lambda_dot) of the sample
    # Every message is stamped with the tick it belongs to: count in ticks (joint_states), not in
    # time (late ticks under load) nor by totals alone (the recorder can lose a few messages of a
    # full-rate topic under load; a lost one only widens one gap, the median stays).
    ticks = {stamp: k for k, stamp in enumerate(sorted(stamps['/joint_states']))}

    def median_gap(topic):
        return float(np.median(np.diff(sorted(ticks[s] for s in stamps[topic] if s in ticks))))

    assert median_gap('/ee_pose') == 10.0                 # every 10th tick
    assert median_gap('/supervisor_state') >= 9.0         # every 10th pair, a pair per tick at most
    # Whatever the recorder lost: two supervisor_states are 10 pairs (10 distinct ticks) apart or more, and ticks
    # k*Ts on the simulator's grid, 10 ticks later is more than 9*Ts later (losses only widen the gaps).
    ts_ns = config.sample_time * 1e9
    sup_gaps = np.diff(sorted(stamps['/supervisor_state']))
    assert sup_gaps.size and np.min(sup_gaps) > 9 * ts_ns, np.min(sup_gaps) / ts_ns
    # controller_state is every sample: some two recorded ones are consecutive samples of the controller, by its
    # own path parameter (lambda(k+1) = lambda(k) + Ts*lambda_dot(k), bit for bit, lambda_dot > 0) -- at any speed
    # (a controller that answers every other tick still counts its samples one by one), unless the recorder lost
    # at least one of every two samples of the run; every 10th would never be consecutive.
    consecutive = sum(1 for (lam, dlam), (lam_next, _) in zip(controller, controller[1:])
                      if dlam > 0.0 and lam_next == lam + config.sample_time * dlam)
    assert consecutive > 0, f'no two consecutive controller samples among {len(controller)} recorded'

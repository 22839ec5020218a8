"""The real supervisor node beside a controller for another robot: a 7-joint Panda, written by this test.

``test/support/foreign_robot/panda_node.py`` (its own process) runs a redundant resolved-rate controller
(damped pseudo-inverse of the Panda's 3x7 position Jacobian from roboticstoolbox-python, plus
proportional feedback), its own per-joint clipping and an integrator plant, on a horizontal circle
whose speed at lambda_dot_d needs about twice the joint limits. It talks to the supervisor on
topics of other names in the namespace /panda; the supervisor is the real ``sm_speed_supervisor``
node with remapped topics and a params file. Checks: the params file took effect, every joint
within its limit (up to eq. 23's band), lambda_dot at the largest speed the limits allow, the path
error within the controller's own slow-speed error plus the band's effect, and lambda at its end.
"""

import sys

import numpy as np
import pytest

from sm_speed_supervisor.supervisor import SlidingModeSupervisor, chattering_amplitude
from support.foreign_robot.panda_core import (KP, LAMBDA_END, LIMIT, PandaController, largest_feasible_speed,
                                              run_constant)
from support.processes import start_processes, support_env, supervisor_argv

pytestmark = pytest.mark.graph   # the supervisor in a loop with the Panda controller process

NAMESPACE = '/panda'
TS = 0.002
A_F = 10.0            # not the node's defaults (5.0, 5.0, 0.001): the replay below proves the file loaded
LAMBDA_DOT_D = 6.0
PARAMS = f"""# sm_speed_supervisor beside the Panda controller of test_foreign_robot.py
{NAMESPACE}/sm_speed_supervisor:
  ros__parameters:
    mode: lockstep
    sample_time: {TS}
    a_f: {A_F}
    lambda_dot_d: {LAMBDA_DOT_D}
"""
REMAPS = ['joint_speed_desired:=desired_joint_velocity', 'joint_speed_saturated:=limited_joint_velocity',
          'path_speed:=path_rate']


@pytest.fixture(scope='module')
def panda_run(tmp_path_factory, module_ros_domain):
    out = tmp_path_factory.mktemp('foreign_robot')
    params_file = out / 'panda_supervisor.yaml'
    params_file.write_text(PARAMS)
    group = start_processes(out, module_ros_domain)
    try:
        group.start('sm_speed_supervisor', supervisor_argv(NAMESPACE, REMAPS, params_file=params_file))
        group.start('panda_node', [sys.executable, '-m', 'support.foreign_robot.panda_node',
                                   '--out', str(out / 'panda.npz'), '--sample-time', str(TS),
                                   '--ros-args', '-r', f'__ns:={NAMESPACE}'], extra_env=support_env())
        group.wait_for('panda_node', timeout=300.0, watch=['sm_speed_supervisor'])
        assert group.procs['sm_speed_supervisor'].poll() is None, 'the supervisor died'
    finally:
        group.stop_all()
    with np.load(out / 'panda.npz') as data:
        log = {key: data[key] for key in data.files}
    controller = PandaController(TS)  # for the Jacobian along the recorded joints
    log['band'] = chattering_amplitude(log['tangent'], A_F, TS, LAMBDA_DOT_D)
    log['feasible'] = np.array([largest_feasible_speed(t, f, LAMBDA_DOT_D)
                                for t, f in zip(log['tangent'], log['feedback'])])
    log['band_velocity'] = np.array([np.linalg.norm(controller.robot.jacob0(q)[:3] @ b)
                                     for q, b in zip(log['q'], log['band'])])
    return log


def test_lambda_dot_comes_from_the_node_with_the_params_file(panda_run):
    log = panda_run
    n = len(log['lam'])
    assert len(log['answers']) == n > 500
    np.testing.assert_array_equal(log['lambda_dot'], np.concatenate([[0.0], log['answers'][:-1]]))
    # The same pairs through the core with the file's parameters give the node's answers exactly.
    core = SlidingModeSupervisor(A_F, TS, LAMBDA_DOT_D)
    replay = [core.update(d, s) for d, s in zip(log['q_dot_d'], log['q_dot_ds'])]
    np.testing.assert_allclose(log['answers'], replay, rtol=0, atol=1e-12)


def test_lambda_reaches_the_end(panda_run):
    assert float(panda_run['lambda_end']) == pytest.approx(LAMBDA_END, abs=1e-9)


def test_every_joint_within_its_limit(panda_run):
    log = panda_run
    assert np.all(np.abs(log['q_dot_ds']) <= LIMIT + 1e-12)
    start = int(np.argmax(log['lambda_dot'] > 0.0))  # the path starts on the robot: at once
    assert start == 1
    over = np.abs(log['q_dot_d'][start:]) - LIMIT - log['band'][start:]
    assert np.max(over) <= 1e-9
    # The clipping does act: the path at lambda_dot_d would need about twice the limits.
    assert np.max(np.abs(log['q_dot_ds']) / LIMIT) == pytest.approx(1.0, abs=1e-9)
    assert np.max(np.abs(log['tangent']) * LAMBDA_DOT_D / LIMIT) > 1.8


def test_lambda_dot_rides_the_largest_speed_the_limits_allow(panda_run):
    """Per 0.4 s window, lambda_dot's mean is the mean of the exact bound max{ld : |T ld + F| <= limit}."""
    log = panda_run
    assert np.max(log['feasible']) < LAMBDA_DOT_D  # constrained all along
    ratios = []
    for start in range(100, len(log['lam']) - 100, 200):  # after f_SM's first rise (1 / a_f = 50 samples)
        window = slice(start, start + 200)
        ratios.append(np.mean(log['lambda_dot'][window]) / np.mean(log['feasible'][window]))
    assert len(ratios) >= 5
    assert np.all(np.abs(np.array(ratios) - 1.0) < 0.05), ratios
    # and it does vary along the circle with the limit, from about 1.6 to 4 rad/s
    assert np.ptp(log['feasible']) > 1.0


def test_path_error_within_the_controllers_own_band(panda_run):
    """Bound: the same controller at a slow constant speed that never saturates, plus the eq. (23)
    band's worst Cartesian speed error ||J_p Delta|| corrected at the rate Kp."""
    slow = run_constant(TS, 0.5)
    assert np.max(np.abs(slow['q_dot_d']) / LIMIT) < 1.0
    bound = np.max(np.linalg.norm(slow['error'], axis=1)) + np.max(panda_run['band_velocity']) / KP
    error = np.linalg.norm(panda_run['error'], axis=1)
    assert np.max(error) <= bound
    assert bound < 5e-3  # millimetres, on a 0.15 m circle
    # Clipping alone at the constant lambda_dot_d leaves the circle by far more: the check can fail.
    unsupervised = run_constant(TS, LAMBDA_DOT_D)
    assert np.max(np.linalg.norm(unsupervised['error'], axis=1)) > 10.0 * bound

"""sm_speed_supervisor_managed: every lifecycle transition driven from this (separate) process through
lifecycle_msgs' ChangeState and GetState, with the path speed checked after each; an invalid transition fails
and changes nothing."""

import sys

import pytest
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Float64

from sm_launch.process import ProcessGroup, graph_environment
from sm_runtime import ros_io
from sm_runtime.liveness import DEFAULT_STOP_SAMPLES

from support.probe import Probe

NAMES = ['a', 'b']
NODE = 'sm_speed_supervisor'
TS, A_F, LAMBDA_DOT_D = 0.001, 20.0, 2.0


class Managed:
    """The test's side: lifecycle clients, the controller's two inputs, the path speed answers."""

    def __init__(self, probe):
        self.probe = probe
        self.change = probe.node.create_client(ChangeState, f'/{NODE}/change_state')
        self.get = probe.node.create_client(GetState, f'/{NODE}/get_state')
        self.answers = probe.sub('path_speed', Float64)
        self.desired, self.saturated = probe.pub('joint_speed_desired'), probe.pub('joint_speed_saturated')
        self.k = 0
        probe.wait_until(lambda: self.change.service_is_ready() and self.get.service_is_ready(),
                         what='the lifecycle services')

    def call(self, client, request):
        future = client.call_async(request)
        self.probe.wait_until(future.done, what=f'{type(request).__name__}')
        return future.result()

    def transition(self, transition_id):
        return self.call(self.change, ChangeState.Request(transition=Transition(id=transition_id))).success

    def state(self):
        return self.call(self.get, GetState.Request()).current_state.id

    def path_speed_publishers(self):
        return self.probe.node.count_publishers('/path_speed')

    def pairs(self, n):
        """n pairs (sigma = 0), each sent after the previous one's answer; the n answers."""
        self.probe.wait_until(lambda: self.desired.get_subscription_count() and self.saturated.get_subscription_count(),
                              what='the supervisor subscribed')
        first = len(self.answers)
        for _ in range(n):
            stamp = (self.k + 1) * int(TS * 1e9)
            self.k += 1
            before = len(self.answers)
            for pub in (self.desired, self.saturated):
                pub.publish(ros_io.joint_state(stamp, NAMES, velocity=[0.1, 0.2]))
            self.probe.wait_until(lambda: len(self.answers) > before, what=f'the answer to pair {self.k}')
        return [m.data for _, m in self.answers[first:]]


@pytest.fixture
def managed(tmp_path, ros_domain):
    group = ProcessGroup(str(tmp_path / 'logs'), graph_environment(ros_domain))
    probe = Probe(ros_domain, name='lifecycle_client')
    group.start(NODE, [sys.executable, '-m', 'sm_speed_supervisor.managed_node', '--ros-args',
                       '-p', f'sample_time:={TS}', '-p', f'a_f:={A_F}', '-p', f'lambda_dot_d:={LAMBDA_DOT_D}'])
    yield group, Managed(probe)
    probe.close()
    group.stop_all(timeout=5.0)
    group.cleanup_shm()


def assert_rises_from_zero(answers):
    assert 0.0 < answers[0] < 0.01 * LAMBDA_DOT_D
    assert all(b > a for a, b in zip(answers, answers[1:]))


def assert_ramps_to_zero_and_holds(answers):
    down = LAMBDA_DOT_D / (DEFAULT_STOP_SAMPLES * TS) * TS  # max_deceleration (default) * Ts
    steps = [b - a for a, b in zip(answers, answers[1:])]
    assert min(steps) >= -down - 1e-12 and max(steps) <= 1e-12
    stop = answers.index(0.0)
    assert stop <= DEFAULT_STOP_SAMPLES and set(answers[stop:]) == {0.0}


def test_every_transition_from_another_process_with_the_path_speed_after_each(managed):
    group, m = managed
    assert m.state() == State.PRIMARY_STATE_UNCONFIGURED and m.path_speed_publishers() == 0

    # invalid: activate from unconfigured -> failure, nothing changes
    assert not m.transition(Transition.TRANSITION_ACTIVATE)
    assert m.state() == State.PRIMARY_STATE_UNCONFIGURED and m.path_speed_publishers() == 0

    assert m.transition(Transition.TRANSITION_CONFIGURE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert m.pairs(20) == [0.0] * 20  # inactive: every pair answered with 0

    assert m.transition(Transition.TRANSITION_ACTIVATE) and m.state() == State.PRIMARY_STATE_ACTIVE
    rising = m.pairs(300)
    assert_rises_from_zero(rising)

    # invalid: configure while active -> failure; the answers continue where they were
    assert not m.transition(Transition.TRANSITION_CONFIGURE) and m.state() == State.PRIMARY_STATE_ACTIVE
    assert m.pairs(1)[0] > rising[-1]

    assert m.transition(Transition.TRANSITION_DEACTIVATE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert_ramps_to_zero_and_holds(m.pairs(60))

    assert m.transition(Transition.TRANSITION_ACTIVATE)
    assert_rises_from_zero(m.pairs(50))  # from 0 again (f_SM and s)
    assert m.transition(Transition.TRANSITION_DEACTIVATE)
    assert_ramps_to_zero_and_holds(m.pairs(60))

    assert m.transition(Transition.TRANSITION_CLEANUP) and m.state() == State.PRIMARY_STATE_UNCONFIGURED
    m.probe.wait_until(lambda: m.path_speed_publishers() == 0, what='path_speed gone after cleanup')
    assert not m.transition(Transition.TRANSITION_CLEANUP)  # invalid from unconfigured
    assert m.state() == State.PRIMARY_STATE_UNCONFIGURED

    assert m.transition(Transition.TRANSITION_CONFIGURE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert m.pairs(5) == [0.0] * 5  # configured afresh (a new stamp order accepts the next pairs too)

    assert m.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
    m.probe.wait_until(lambda: group.procs[NODE].poll() is not None, what='the node to exit after shutdown')
    assert group.procs[NODE].returncode == 0


def test_configure_with_a_bad_parameter_fails_and_stays_unconfigured(tmp_path, ros_domain):
    group = ProcessGroup(str(tmp_path / 'logs'), graph_environment(ros_domain))
    probe = Probe(ros_domain, name='lifecycle_client')
    try:
        # a_f * sample_time >= 1: refused by the spec's rule across parameters, at configure
        group.start(NODE, [sys.executable, '-m', 'sm_speed_supervisor.managed_node', '--ros-args',
                           '-p', 'sample_time:=0.1', '-p', 'a_f:=20.0'])
        m = Managed(probe)
        assert not m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.state() == State.PRIMARY_STATE_UNCONFIGURED and m.path_speed_publishers() == 0
    finally:
        probe.close()
        group.stop_all(timeout=5.0)
        group.cleanup_shm()


def test_supervisor_launch_file_starts_the_managed_node(tmp_path, ros_domain):
    """supervisor.launch.yaml executable:=sm_speed_supervisor_managed: unconfigured until driven; shutdown ends
    the launch with exit code 0."""
    group = ProcessGroup(str(tmp_path / 'group'), graph_environment(ros_domain))
    probe = Probe(ros_domain, name='lifecycle_client')
    try:
        launcher = group.start('sm_launch', [sys.executable, '-m', 'sm_launch.cli', 'sm_speed_supervisor',
                                             'supervisor.launch.yaml', 'executable:=sm_speed_supervisor_managed',
                                             '--log-dir', str(tmp_path / 'logs')])
        m = Managed(probe)
        assert m.state() == State.PRIMARY_STATE_UNCONFIGURED and m.path_speed_publishers() == 0
        assert m.transition(Transition.TRANSITION_CONFIGURE) and m.transition(Transition.TRANSITION_ACTIVATE)
        assert_rises_from_zero(m.pairs(20))
        assert m.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        probe.wait_until(lambda: launcher.poll() is not None, what='the launch to end after shutdown')
        assert launcher.returncode == 0, group.log_tail('sm_launch', 40)
    finally:
        probe.close()
        group.stop_all(timeout=5.0)
        group.cleanup_shm()

"""The runtime's stop ramp driving the sliding-mode core, as the supervisor's stale handling does."""

from hypothesis import given, settings
from hypothesis import strategies as st

from sm_runtime.liveness import stop_step
from sm_speed_supervisor.supervisor import SlidingModeSupervisor

ramp_params = dict(max_deceleration=st.floats(1e-3, 1e4), sample_time=st.floats(1e-5, 0.1),
                   lambda_dot_d=st.floats(1e-3, 100.0))


@settings(max_examples=300, deadline=None)
@given(samples=st.lists(st.tuples(st.booleans(), st.booleans()), min_size=1, max_size=300),
       f_sm0=st.floats(0.0, 1.0), **ramp_params)
def test_the_path_speed_never_drops_by_more_than_the_bound_per_sample_and_stays_in_range(
        samples, f_sm0, max_deceleration, sample_time, lambda_dot_d):
    """Stale samples ramp down (as the node does: stop_step, then reset to the ramp's f_SM); fresh ones are
    eq. (22) from where the ramp is. Any drop is at most max(a Ts, eq. 22's a_f Ts lambda_dot_d)."""
    a_f = 0.5 / sample_time  # a_f Ts = 0.5 < 1
    core = SlidingModeSupervisor(a_f, sample_time, lambda_dot_d, f_sm0=f_sm0)
    bound = max_deceleration * sample_time
    filter_step = a_f * sample_time * lambda_dot_d
    previous = core.lambda_dot
    for stale, saturated in samples:
        if stale:
            core.reset(min(stop_step(core.lambda_dot, max_deceleration, sample_time) / lambda_dot_d, 1.0))
            rounding = 1e-12 * lambda_dot_d  # lambda_dot -> f_SM -> lambda_dot
            assert previous - core.lambda_dot <= bound + rounding
            assert core.lambda_dot == 0.0 or previous - core.lambda_dot >= bound - rounding  # no slower either
        else:
            core.update([0.0], [0.5 if saturated else 0.0])
            assert previous - core.lambda_dot <= filter_step * (1 + 1e-9)
        assert 0.0 <= core.lambda_dot <= lambda_dot_d
        previous = core.lambda_dot

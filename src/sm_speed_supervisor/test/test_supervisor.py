"""Tests of sm_speed_supervisor.supervisor (eqs. 17, 18, 22, 23)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from sm_speed_supervisor.supervisor import (
    DEFAULT_SIGMA_TOLERANCE, SlidingModeSupervisor, chattering_amplitude, check_parameters,
    switching_function, switching_law)

NAN, INF = float('nan'), float('inf')


def make(a_f=5.0, ts=1e-3, ld=5.0, **kwargs):
    return SlidingModeSupervisor(a_f=a_f, sample_time=ts, lambda_dot_d=ld, **kwargs)


# ----------------------------------------------------------------------------------------------
# eqs. (17), (18)
# ----------------------------------------------------------------------------------------------

def test_sigma_is_qds_minus_qd():
    qd = np.array([1.0, -2.0, 3.5, 0.0, 4.0, -1.0])
    qds = np.array([1.0, -1.5, 2.0, 0.0, 4.0, -0.25])
    assert_array_equal(switching_function(qd, qds), [0.0, 0.5, -1.5, 0.0, 0.0, 0.75])
    sup = make()
    sup.update(qd, qds)
    assert_array_equal(sup.sigma, [0.0, 0.5, -1.5, 0.0, 0.0, 0.75])
    assert sup.u == 0.0


def test_sigma_accepts_lists():
    assert_array_equal(switching_function([1, 2], [3, 1]), [2.0, -1.0])


@pytest.mark.parametrize('sigma, tol, u', [
    (np.zeros(6), DEFAULT_SIGMA_TOLERANCE, 1.0),
    (np.array([0.0, 1e-9, -1e-9]), 1e-9, 1.0),        # on the tolerance: still zero
    (np.array([0.0, 1.1e-9, 0.0]), 1e-9, 0.0),
    (np.array([0.0, 0.0, -2e-9]), 1e-9, 0.0),
    (np.array([1e-3]), 1e-2, 1.0),
    (np.array([1e-15]), 0.0, 0.0),                    # zero tolerance: exact equality only
    (np.array([0.0, -0.0]), 0.0, 1.0),
    (np.array([0.0, NAN]), 1e-9, 0.0),                # undefined counts as saturated
    (np.array([INF, 0.0]), 1e-9, 0.0),
])
def test_switching_law(sigma, tol, u):
    assert switching_law(sigma, tol) == u


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e-6, 1e-6, allow_nan=False), min_size=1, max_size=12),
       st.floats(0.0, 1e-6, allow_nan=False))
def test_u_is_one_iff_sigma_within_tolerance(sigma, tol):
    sigma = np.array(sigma)
    expected = 1.0 if all(abs(s) <= tol for s in sigma) else 0.0
    assert switching_law(sigma, tol) == expected
    sup = make(sigma_tolerance=tol)
    sup.update(np.zeros(sigma.size), sigma)
    assert sup.u == expected


def test_directional_saturation_not_acting_gives_u_one():
    qd = np.array([0.3, -1.2, 0.7])
    sup = make()
    sup.update(qd, 1.0 * qd)
    assert sup.u == 1.0
    sup.update(qd, 0.999 * qd)
    assert sup.u == 0.0


# ----------------------------------------------------------------------------------------------
# eq. (22)
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize('f0, saturated', [(0.3, False), (0.3, True), (0.0, False), (1.0, True), (0.77, False)])
def test_eq22_single_step(f0, saturated):
    a_f, ts, ld = 150.0, 2.5e-4, 12.0
    sup = make(a_f, ts, ld, f_sm0=f0)
    qd = np.array([1.0, 2.0, -3.0])
    qds = qd * 0.5 if saturated else qd.copy()
    u = 0.0 if saturated else 1.0
    out = sup.update(qd, qds)
    expected_f = (1.0 - a_f * ts) * f0 + a_f * ts * u
    assert sup.f_sm == pytest.approx(expected_f, rel=1e-15, abs=1e-16)
    assert out == pytest.approx(expected_f * ld, rel=1e-15, abs=1e-15)
    assert out == sup.lambda_dot


def test_eq22_hand_value():
    sup = make(a_f=5.0, ts=1e-3, ld=2.0, f_sm0=0.3)
    out = sup.update([1.0], [1.0])
    assert sup.f_sm == pytest.approx(0.995 * 0.3 + 0.005, abs=1e-15)
    assert out == pytest.approx(2.0 * 0.3035, abs=1e-15)
    out = sup.update([1.0], [0.5])
    assert sup.f_sm == pytest.approx(0.995 * 0.3035, abs=1e-15)


def test_initial_lambda_dot():
    assert make().lambda_dot == 0.0
    assert make(ld=4.0, f_sm0=0.25).lambda_dot == 1.0
    assert make(ld=4.0, f_sm0=1.0).lambda_dot == 4.0


def test_converges_to_one_geometrically_when_never_saturated():
    a_f, ts, ld = 150.0, 2.5e-4, 12.0
    sup = make(a_f, ts, ld)
    qd = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.6])
    prev = 0.0
    for k in range(1, 3001):
        out = sup.update(qd, qd.copy())
        assert sup.f_sm == pytest.approx(1.0 - (1.0 - a_f * ts) ** k, abs=1e-12)
        assert sup.f_sm >= prev
        prev = sup.f_sm
        assert out <= ld
    assert sup.f_sm == pytest.approx(1.0, abs=1e-14)
    assert sup.lambda_dot == pytest.approx(ld, abs=1e-12)


def test_stays_zero_when_always_saturated():
    sup = make(150.0, 2.5e-4, 12.0)
    rng = np.random.default_rng(3)
    for _ in range(1000):
        qd = rng.normal(size=6) * 5.0
        qds = np.clip(qd, -1.0, 1.0)
        if np.array_equal(qd, qds):
            qds = qd * 0.9
        assert sup.update(qd, qds) == 0.0
        assert sup.f_sm == 0.0 and sup.u == 0.0


def test_decays_geometrically_when_always_saturated():
    a_f, ts = 50.0, 1e-3
    sup = make(a_f, ts, 3.0, f_sm0=1.0)
    for k in range(1, 501):
        sup.update([2.0, 0.0], [1.0, 0.0])
        assert sup.f_sm == pytest.approx((1.0 - a_f * ts) ** k, rel=1e-12)


@pytest.mark.parametrize('a_f', [20.0, 100.0])
def test_sliding_regime_stays_in_eq23_band_around_the_limit(a_f):
    """A plant with q_dot_d = g * lambda_dot and |limit| 1: once sliding, q_dot_d stays within
    the chattering band limit +- Delta of eq. (23), Delta = |g| a_f Ts lambda_dot_d."""
    g, ld, limit, ts = 3.0, 2.0, 1.0, 1e-3
    sup = make(a_f=a_f, ts=ts, ld=ld, f_sm0=0.0)
    delta = chattering_amplitude([g], a_f, ts, ld)[0]
    lambda_dot = sup.lambda_dot
    history = []
    for _ in range(3000):
        qd = np.array([g * lambda_dot, 0.1])
        qds = qd * min(1.0, limit / abs(qd[0])) if qd[0] else qd  # directional saturation
        lambda_dot = sup.update(qd, qds)
        history.append(g * lambda_dot)
    tail = np.array(history[-1000:])
    assert np.max(tail) > limit  # it does reach the surface (eq. 21 holds: ld > limit / g)
    assert np.all(tail <= limit + delta + 1e-12)
    assert np.all(tail >= limit - delta - 1e-12)


@st.composite
def speed_pairs(draw):
    n = draw(st.integers(1, 12))
    value = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, NAN, INF, -INF]),
                      st.floats(-10.0, 10.0))
    length = st.integers(1, 40)
    pairs = []
    for _ in range(draw(length)):
        qd = np.array(draw(st.lists(value, min_size=n, max_size=n)))
        if draw(st.booleans()):
            qds = qd.copy()  # an unsaturated sample
        else:
            qds = np.array(draw(st.lists(value, min_size=n, max_size=n)))
        pairs.append((qd, qds))
    return pairs


@settings(max_examples=200, deadline=None)
@given(speed_pairs(),
       st.floats(1e-3, 1e3), st.floats(1e-6, 1e-1), st.floats(1e-6, 1e6), st.floats(0.0, 1.0))
def test_lambda_dot_always_within_bounds(pairs, a_f, ts, ld, f0):
    if a_f * ts >= 1.0:
        ts = 0.999 / a_f
    sup = make(a_f, ts, ld, f_sm0=f0)
    with np.errstate(invalid='ignore', over='ignore'):
        for qd, qds in pairs:
            out = sup.update(qd, qds)
            assert math.isfinite(out)
            assert 0.0 <= out <= ld
            assert out == sup.lambda_dot
            assert 0.0 <= sup.f_sm <= 1.0
            if not np.all(np.isfinite(qd)) or not np.all(np.isfinite(qds)):
                assert sup.u == 0.0  # NaN/inf never count as "unsaturated"


# ----------------------------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize('a_f, ts, ld', [
    (0.0, 1e-3, 1.0), (-5.0, 1e-3, 1.0),
    (5.0, 0.0, 1.0), (5.0, -1e-3, 1.0),
    (10.0, 0.1, 1.0),        # a_f Ts = 1
    (20.0, 0.1, 1.0),        # a_f Ts > 1
    (5.0, 1e-3, 0.0), (5.0, 1e-3, -2.0),
    (NAN, 1e-3, 1.0), (5.0, NAN, 1.0), (5.0, 1e-3, NAN),
    (INF, 1e-3, 1.0), (5.0, INF, 1.0), (5.0, 1e-3, INF),
    ('5', 1e-3, 1.0), (None, 1e-3, 1.0),
])
def test_check_parameters_rejects(a_f, ts, ld):
    with pytest.raises(ValueError):
        check_parameters(a_f, ts, ld)
    with pytest.raises(ValueError):
        SlidingModeSupervisor(a_f, ts, ld)


@pytest.mark.parametrize('tol', [-1e-9, NAN, INF])
def test_check_parameters_rejects_tolerance(tol):
    with pytest.raises(ValueError):
        check_parameters(5.0, 1e-3, 1.0, tol)


@pytest.mark.parametrize('a_f, ts, ld', [(150.0, 2.5e-4, 12.0), (5.0, 1e-3, 5.0), (1, 1e-3, 1),
                                         (np.float64(999.0), 1e-3, np.float32(2.0))])
def test_check_parameters_accepts(a_f, ts, ld):
    check_parameters(a_f, ts, ld)
    check_parameters(a_f, ts, ld, 0.0)
    SlidingModeSupervisor(a_f, ts, ld)


@pytest.mark.parametrize('f0', [-0.1, 1.1, NAN])
def test_bad_initial_factor_rejected(f0):
    with pytest.raises(ValueError):
        make(f_sm0=f0)


# ----------------------------------------------------------------------------------------------
# eq. (23)
# ----------------------------------------------------------------------------------------------

def test_chattering_amplitude_formula():
    tangent = np.array([1.0, -2.0, 0.5, 0.0, -0.25, 3.0])
    got = chattering_amplitude(tangent, 150.0, 2.5e-4, 12.0)
    assert_allclose(got, np.abs(tangent) * 0.45, rtol=1e-14)
    assert np.all(got >= 0.0)
    assert_allclose(chattering_amplitude([-4.0], 5.0, 1e-3, 5.0), [0.1], rtol=1e-14)


def test_chattering_amplitude_is_the_step_of_the_speed_command():
    """eq. (23): when u switches 0 -> 1 with f_SM ~ 0, q_dot_d = J^-1 df/dlambda lambda_dot moves by Delta."""
    tangent = np.array([0.8, -1.7, 0.2, 2.5, -0.4, 1.1])
    a_f, ts, ld = 150.0, 2.5e-4, 12.0
    sup = make(a_f, ts, ld)
    before = tangent * sup.lambda_dot
    qd = tangent * 0.0
    after = tangent * sup.update(qd, qd)
    assert_allclose(np.abs(after - before), chattering_amplitude(tangent, a_f, ts, ld), rtol=1e-12)


# ----------------------------------------------------------------------------------------------
# any number of joints, reset
# ----------------------------------------------------------------------------------------------

def test_seven_joints():
    sup = make()
    qd = np.linspace(-1.0, 1.0, 7)
    sup.update(qd, qd.copy())
    assert sup.sigma.shape == (7,)
    assert sup.u == 1.0
    f_after_free = sup.f_sm
    assert f_after_free > 0.0
    qds = qd.copy()
    qds[6] = 0.9
    sup.update(qd, qds)
    assert sup.sigma.shape == (7,)
    assert sup.sigma[6] == pytest.approx(-0.1)
    assert_array_equal(sup.sigma[:6], np.zeros(6))
    assert sup.u == 0.0
    assert sup.f_sm < f_after_free


def test_one_joint():
    sup = make()
    assert sup.update([0.5], [0.5]) > 0.0
    assert sup.u == 1.0


def test_reset():
    sup = make(ld=3.0)
    for _ in range(50):
        sup.update([1.0, 2.0], [1.0, 2.0])
    sup.update([1.0, 2.0], [1.0, 1.0])
    assert sup.f_sm > 0.0 and sup.u == 0.0 and sup.sigma is not None
    sup.reset()
    assert sup.f_sm == 0.0 and sup.lambda_dot == 0.0
    assert sup.u == 1.0 and sup.sigma is None
    sup.reset(0.5)
    assert sup.f_sm == 0.5 and sup.lambda_dot == 1.5
    # after a reset it runs as a fresh one
    fresh = make(ld=3.0, f_sm0=0.5)
    assert sup.update([1.0], [1.0]) == fresh.update([1.0], [1.0])


@pytest.mark.parametrize('f0', [-0.1, 1.5, NAN])
def test_reset_rejects_out_of_range_factor(f0):
    """Like the constructor: an f_SM outside [0, 1] would give lambda_dot outside [0, lambda_dot_d]."""
    sup = make(ld=3.0)
    with pytest.raises(ValueError):
        sup.reset(f0)

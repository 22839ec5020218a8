"""Tests of kinematic_controller.path.HelixPath (eqs. 25, 26)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from kinematic_controller.path import ORIENTATIONS, HelixPath

PI = math.pi
P_REGULAR = np.array([0.68, -0.25, 0.19, 0.2, PI - 0.2, 0.1])
P_SINGULAR = np.array([0.57, -0.15, 0.07, 0.0, PI / 2, 0.0])


def eq25(start, lam, r=0.1, c=0.1):
    return np.array([start[0] + r * (math.cos(lam) - 1.0), start[1] + r * math.sin(lam), start[2] - c * lam])


@pytest.mark.parametrize('lam', [0.0, 0.5, PI / 2, PI, 4.0, 3 * PI / 2, 2 * PI])
@pytest.mark.parametrize('orientation', ORIENTATIONS)
def test_eq25_position(lam, orientation):
    path = HelixPath(P_REGULAR, orientation)
    assert_allclose(path.f(lam)[:3], eq25(P_REGULAR, lam), atol=1e-15)


def test_eq25_hand_values():
    path = HelixPath(P_REGULAR)
    assert_allclose(path.f(0.0), P_REGULAR, atol=0)
    # lambda = pi/2: x - 0.1, y + 0.1, z - 0.1 pi/2
    assert_allclose(path.f(PI / 2)[:3], [0.58, -0.15, 0.19 - 0.05 * PI], atol=1e-15)
    # lambda = pi: x - 0.2, y, z - 0.1 pi
    assert_allclose(path.f(PI)[:3], [0.48, -0.25, 0.19 - 0.1 * PI], atol=1e-15)
    # full turn: back over the start, 0.2 pi lower
    assert_allclose(path.f(2 * PI)[:3], [0.68, -0.25, 0.19 - 0.2 * PI], atol=1e-15)


def test_constant_orientation_keeps_start_angles():
    path = HelixPath(P_REGULAR, 'constant')
    for lam in np.linspace(0.0, 2 * PI, 17):
        assert_array_equal(path.f(lam)[3:], P_REGULAR[3:])


def test_radius_and_pitch_parameters():
    path = HelixPath(P_REGULAR, radius=0.3, pitch=0.05)
    assert_allclose(path.f(1.2)[:3], eq25(P_REGULAR, 1.2, r=0.3, c=0.05), atol=1e-15)
    assert_allclose(path.df_dlambda(1.2)[:3], [-0.3 * math.sin(1.2), 0.3 * math.cos(1.2), -0.05], atol=1e-15)


def test_f_does_not_modify_start():
    start = P_REGULAR.copy()
    path = HelixPath(start, 'wrist_singularity')
    path.f(5.0)
    assert_array_equal(path.start, P_REGULAR)
    start[0] = 99.0  # the path keeps its own copy
    assert path.f(0.0)[0] == P_REGULAR[0]


@pytest.mark.parametrize('lam, beta, gamma', [
    (0.0, PI / 2, 0.0),
    (PI / 2, 3 * PI / 4, 0.0),
    (PI, PI, 0.0),
    (PI + 1.0, PI, 0.5),
    (3 * PI / 2, PI, PI / 4),
    (2 * PI, PI, PI / 2),
])
def test_eq26_profile(lam, beta, gamma):
    path = HelixPath(P_SINGULAR, 'wrist_singularity')
    p = path.f(lam)
    assert p[3] == 0.0
    assert p[4] == pytest.approx(beta, abs=1e-15)
    assert p[5] == pytest.approx(gamma, abs=1e-15)


def test_eq26_profile_is_continuous_at_pi():
    path = HelixPath(P_SINGULAR, 'wrist_singularity')
    assert_allclose(path.f(PI - 1e-9), path.f(PI + 1e-9), atol=1e-8)


def test_eq26_added_to_other_start_angles():
    start = np.array([0.5, 0.0, 0.1, 0.3, 0.2, -0.4])
    path = HelixPath(start, 'wrist_singularity')
    assert_allclose(path.f(1.0)[3:], [0.3, 0.7, -0.4], atol=1e-15)
    assert_allclose(path.f(5.0)[3:], [0.3, 0.2 + PI / 2, -0.4 + (5.0 - PI) / 2], atol=1e-15)


def finite_difference(path, lam, h=1e-6):
    return (path.f(lam + h) - path.f(lam - h)) / (2 * h)


@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('lam', [0.0, 0.3, 1.0, 2.0, 3.0, 3.3, 4.5, 6.0, 2 * PI])
def test_df_dlambda_vs_finite_differences(orientation, lam):
    path = HelixPath(P_SINGULAR, orientation)
    d = path.df_dlambda(lam)
    assert d.shape == (6,)
    assert_allclose(d, finite_difference(path, lam), atol=1e-9)


def test_df_dlambda_kink_is_left_derivative():
    path = HelixPath(P_SINGULAR, 'wrist_singularity')
    at_kink = path.df_dlambda(PI)
    assert at_kink[4] == 0.5 and at_kink[5] == 0.0
    after = path.df_dlambda(PI + 1e-12)
    assert after[4] == 0.0 and after[5] == 0.5
    left = (path.f(PI) - path.f(PI - 1e-6)) / 1e-6
    assert_allclose(at_kink, left, atol=1e-6)


def test_df_dlambda_constant_has_no_angle_rates():
    d = HelixPath(P_REGULAR).df_dlambda(2.0)
    assert_array_equal(d[3:], np.zeros(3))


def test_lambda_end_default_and_custom():
    assert HelixPath(P_REGULAR).lambda_end == pytest.approx(2 * PI)
    assert HelixPath(P_REGULAR, lambda_end=3.0).lambda_end == 3.0


@pytest.mark.parametrize('kwargs', [
    dict(start=np.zeros(5)),
    dict(start=np.zeros(7)),
    dict(start=np.zeros((2, 3))),
    dict(start=[0, 0, 0, 0, float('nan'), 0]),
    dict(start=[0, 0, 0, float('inf'), 0, 0]),
    dict(start=P_REGULAR, orientation='helix'),
    dict(start=P_REGULAR, orientation=None),
    dict(start=P_REGULAR, lambda_end=0.0),
    dict(start=P_REGULAR, lambda_end=-1.0),
    dict(start=P_REGULAR, lambda_end=float('nan')),
])
def test_bad_inputs_raise(kwargs):
    with pytest.raises(ValueError):
        HelixPath(**kwargs)

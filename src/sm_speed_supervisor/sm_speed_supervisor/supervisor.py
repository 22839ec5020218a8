"""Sliding-mode speed auto-regulation supervisor of §3.2 (numpy only, robot-agnostic).

It watches two joint-speed vectors of any length, the desired ``q_dot_d`` and the saturated
``q_dot_ds``, and nothing else: no Jacobian, no path, no robot model.

Timing (the loop is sampled, so it is broken by one sample): :meth:`SlidingModeSupervisor.update`
takes the pair of sample ``k`` and returns ``lambda_dot(k+1)``, the path speed the controller
uses at the next sample. ``f_SM(0) = f_sm0`` (0 by default: the path waits until the initial
error is small enough for the controller to be unsaturated).
"""

import math

import numpy as np

#: Default tolerance for "sigma = 0" in eq. (17), rad/s. A directionality-preserving saturation
#: that does not act returns q_dot_d unchanged (sigma exactly 0); the tolerance absorbs the
#: rounding of controllers that rescale or copy through other number formats.
DEFAULT_SIGMA_TOLERANCE = 1e-9


def check_parameters(a_f, sample_time, lambda_dot_d, sigma_tolerance=DEFAULT_SIGMA_TOLERANCE):
    """Validate the supervisor's parameters; raises ``ValueError`` saying what is allowed."""
    values = {'a_f': a_f, 'sample_time': sample_time, 'lambda_dot_d': lambda_dot_d,
              'sigma_tolerance': sigma_tolerance}
    for name, value in values.items():
        if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
            raise ValueError(f'{name} must be a finite number, got {value!r}')
    if a_f <= 0.0:
        raise ValueError(f'a_f (filter bandwidth) must be > 0 rad/s, got {a_f}')
    if sample_time <= 0.0:
        raise ValueError(f'sample_time must be > 0 s, got {sample_time}')
    if a_f * sample_time >= 1.0:
        raise ValueError(f'a_f * sample_time must be < 1 for eq. (22) to be a stable low-pass filter, '
                         f'got {a_f} * {sample_time} = {a_f * sample_time}')
    if lambda_dot_d <= 0.0:
        raise ValueError(f'lambda_dot_d (desired path speed) must be > 0, got {lambda_dot_d}')
    if sigma_tolerance < 0.0:
        raise ValueError(f'sigma_tolerance must be >= 0 rad/s, got {sigma_tolerance}')


def switching_function(q_dot_d, q_dot_ds):
    """``sigma = q_dot_ds - q_dot_d`` (eq. 18)."""
    return np.asarray(q_dot_ds, dtype=float) - np.asarray(q_dot_d, dtype=float)


def switching_law(sigma, tolerance=DEFAULT_SIGMA_TOLERANCE):
    """``u = 1`` if ``sigma = 0`` (every ``|sigma_i| <= tolerance``) else ``0`` (eq. 17)."""
    return 1.0 if float(np.max(np.abs(sigma), initial=0.0)) <= tolerance else 0.0


def chattering_amplitude(joint_tangent, a_f, sample_time, lambda_dot_d):
    """Chattering estimate of eq. (23): ``Delta_i ~ |[J^-1]_i df/dlambda| a_f Ts lambda_dot_d``.

    The supervisor never needs it; it helps choose ``a_f`` and ``Ts`` for a controller whose
    joint-space path tangent ``J^-1 df/dlambda`` is known.

    :param joint_tangent: ``J^-1(q) df/dlambda``, shape (n,), rad per unit lambda
    :returns: per-joint band half-width on ``sigma``, shape (n,), rad/s
    """
    return np.abs(np.asarray(joint_tangent, dtype=float)) * a_f * sample_time * lambda_dot_d


def _check_factor(f_sm0):
    if not 0.0 <= f_sm0 <= 1.0:  # also refuses NaN
        raise ValueError(f'f_sm0 must be in [0, 1], got {f_sm0}')


class SlidingModeSupervisor:
    """``sigma`` (eq. 18), ``u`` (eq. 17), the filter (eq. 22) and ``lambda_dot = f_SM lambda_dot_d``.

    :param a_f: filter bandwidth, rad/s
    :param sample_time: Ts, s, with ``a_f * Ts < 1``
    :param lambda_dot_d: desired path speed, 1/s
    :param sigma_tolerance: what counts as ``sigma = 0``, rad/s
    :param f_sm0: initial ``f_SM`` in [0, 1]

    Example::

        sup = SlidingModeSupervisor(a_f=5.0, sample_time=1e-3, lambda_dot_d=5.0)
        lambda_dot = sup.lambda_dot          # 0.0 at start
        lambda_dot = sup.update(q_dot_d, q_dot_ds)   # each sample, for the next one
    """

    def __init__(self, a_f, sample_time, lambda_dot_d, sigma_tolerance=DEFAULT_SIGMA_TOLERANCE, f_sm0=0.0):
        check_parameters(a_f, sample_time, lambda_dot_d, sigma_tolerance)
        _check_factor(f_sm0)
        self.a_f = float(a_f)
        self.sample_time = float(sample_time)
        self.lambda_dot_d = float(lambda_dot_d)
        self.sigma_tolerance = float(sigma_tolerance)
        self.f_sm = float(f_sm0)
        self.u = 1.0
        self.sigma = None

    @property
    def lambda_dot(self):
        """Current conditioned path speed ``f_SM * lambda_dot_d``, in [0, lambda_dot_d], 1/s."""
        return self.f_sm * self.lambda_dot_d

    def update(self, q_dot_d, q_dot_ds):
        """Take sample ``k``'s desired and saturated joint speeds; return ``lambda_dot(k+1)``."""
        self.sigma = switching_function(q_dot_d, q_dot_ds)  # eq. (18)
        self.u = switching_law(self.sigma, self.sigma_tolerance)  # eq. (17)
        step = self.a_f * self.sample_time
        # eq. (22); the clamp only removes rounding, the convex combination stays in [0, 1].
        self.f_sm = min(max((1.0 - step) * self.f_sm + step * self.u, 0.0), 1.0)
        return self.lambda_dot

    def reset(self, f_sm0=0.0):
        """Back to a safe start: ``f_SM = f_sm0`` (0 stops the path)."""
        _check_factor(f_sm0)
        self.f_sm = float(f_sm0)
        self.u = 1.0
        self.sigma = None

"""Input checks only the workspace's controller uses (pure Python), in the form of ``sm_runtime.validation``."""

import math

from sm_runtime.validation import Rejection


def check_scalar(value, *, name='value', low=-math.inf, high=math.inf):
    """Check one Float64-like input: finite and within ``[low, high]``; ``None`` or a :class:`Rejection`."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return Rejection('non_finite', f'{name} = {value!r} is not a number')
    if not math.isfinite(value):
        return Rejection('non_finite', f'{name} = {value}')
    if not low <= value <= high:
        return Rejection('magnitude', f'{name} = {value:.6g} is outside [{low:.6g}, {high:.6g}]')
    return None

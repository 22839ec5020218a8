"""``sm_runtime.validation.check_scalar``: the check of one scalar input (the controller's path speed, the speed override; pure, fuzzed)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from sm_runtime.validation import check_scalar
from sm_runtime.validation import REASONS

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
adversarial = st.sampled_from([0.0, -0.0, 1e6, -1e6, 5e-324, 1.7976931348623157e308, math.nan, -math.inf, math.inf])


def test_scalar():
    assert check_scalar(1.0, low=0.0, high=5.0) is None
    assert check_scalar(math.nan).reason == 'non_finite'
    assert check_scalar(-1e-12, low=0.0).reason == 'magnitude'
    assert check_scalar(5.1, low=0.0, high=5.0).reason == 'magnitude'
    assert check_scalar('x').reason == 'non_finite'


@settings(max_examples=1000, deadline=None)
@given(st.one_of(floats, adversarial, st.text(max_size=3), st.none()), st.floats(0, 10), st.floats(0, 10))
def test_fuzz_scalar(value, low, span):
    r = check_scalar(value, low=low, high=low + span)
    if r is None:
        assert math.isfinite(float(value)) and low <= float(value) <= low + span
    else:
        assert r.reason in REASONS and '\n' not in r.detail

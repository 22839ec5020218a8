"""Input checks the workspace's controller uses (pure Python), in the form of ``sm_runtime.validation``
(``check_scalar`` lives there: the supervisor's speed override uses it too)."""

from sm_runtime.validation import check_scalar  # noqa: F401 (this module's API)

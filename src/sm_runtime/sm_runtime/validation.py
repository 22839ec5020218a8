"""The supervisor's input checks (pure Python: no rclpy, no numpy); the workspace's other nodes use them too.

:func:`check_vector` checks a JointState field (names, values, stamp): it takes plain
lists/numbers and returns ``None`` (accept) or a :class:`Rejection` naming one of
:data:`REASONS`, so it can be fuzzed without ROS. :class:`InputMonitor` counts rejections per topic and reason and rate-limits the
log line; :class:`Freshness` says whether an input stream has gone stale (steady clock).
"""

import math
import numbers
import time
from typing import NamedTuple

#: Why a message was rejected (the keys of the /diagnostics counters).
REASONS = ('empty', 'length', 'names', 'non_finite', 'magnitude', 'stamp_repeated', 'stamp_backwards',
           'stamp_unexpected', 'stamp_window', 'stamp_jump', 'multiple_publishers', 'malformed')


class Rejection(NamedTuple):
    reason: str   #: one of REASONS
    detail: str   #: one short human sentence


def _short(values, limit=8):
    text = ', '.join(f'{v!r}' for v in list(values)[:limit])
    return f'[{text}{", ..." if len(values) > limit else ""}]'


def check_vector(values, names=(), stamp_ns=None, *, field='velocity', expected_names=None, expected_count=None,
                 bound=math.inf, last_stamp_ns=None, allow_repeat=False, expected_stamp_ns=None):
    """Check one JointState-like input; ``None`` if acceptable, else a :class:`Rejection`.

    :param values: the used field (e.g. ``msg.velocity``), any sequence of numbers
    :param names: ``msg.name``; must equal ``expected_names`` when that is given (an empty
        ``expected_names`` means unnamed), else be empty or one name per value
    :param stamp_ns: the header stamp, integer ns
    :param expected_count: number of values required (defaults to ``len(expected_names)``)
    :param bound: largest accepted ``|value|`` (the documented "absurd magnitude" bound)
    :param last_stamp_ns: stamp of the last accepted message on this input: ``stamp_ns`` must be
        later (or equal, with ``allow_repeat``)
    :param expected_stamp_ns: if given, ``stamp_ns`` must be exactly this (lock-step)
    """
    n = len(values)
    if n == 0:
        return Rejection('empty', f'{field} is empty')
    if expected_count is None and expected_names is not None and len(expected_names):
        expected_count = len(expected_names)
    if expected_count is not None and n != expected_count:
        return Rejection('length', f'{field} has {n} values, {expected_count} expected')
    names = list(names)
    if names and len(names) != n:
        return Rejection('length', f'{len(names)} names for {n} {field} values')
    if expected_names is not None and names != list(expected_names):
        return Rejection('names', f'joint names {_short(names)} differ from the configured {_short(expected_names)}')
    for i, v in enumerate(values):
        try:
            v = float(v)
        except (TypeError, ValueError):
            return Rejection('non_finite', f'{field}[{i}] = {v!r} is not a number')
        if not math.isfinite(v):
            return Rejection('non_finite', f'{field}[{i}] = {v}')
        if abs(v) > bound:
            return Rejection('magnitude', f'|{field}[{i}]| = {abs(v):.6g} is beyond the bound {bound:.6g}')
    if stamp_ns is not None:
        if last_stamp_ns is not None:
            if stamp_ns == last_stamp_ns and not allow_repeat:
                return Rejection('stamp_repeated', f'stamp {stamp_ns} ns repeats the last accepted one')
            if stamp_ns < last_stamp_ns:
                return Rejection('stamp_backwards', f'stamp {stamp_ns} ns is before the last accepted '
                                                    f'{last_stamp_ns} ns')
        if expected_stamp_ns is not None and stamp_ns != expected_stamp_ns:
            return Rejection('stamp_unexpected', f'stamp {stamp_ns} ns, waiting for {expected_stamp_ns} ns')
    return None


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


def check_positive(name, value, *, strict=True, upper=None):
    """Parameter check: finite and > 0 (``>= 0`` unless ``strict``), optionally ``< upper``; raises ValueError."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > 0.0 if strict else value >= 0.0) and (upper is None or value < upper)
    if not ok:
        allowed = f'a finite number {">" if strict else ">="} 0' + (f' and < {upper}' if upper is not None else '')
        raise ValueError(f'{name} must be {allowed}, got {value!r}')


def check_names(name, names, count=None):
    """Parameter check: distinct non-empty strings (``count`` of them, if given); raises ValueError."""
    names = list(names)
    if (count is not None and len(names) != count) or len(set(names)) != len(names) or not all(names):
        need = f'{count} ' if count is not None else ''
        raise ValueError(f'{name} must be {need}distinct non-empty names, got {names}')


class InputMonitor:
    """Per-(topic, reason) rejection counters and a rate-limited log line per (topic, reason).

    :param log: called with one line, e.g. ``node.get_logger().warning``
    :param throttle_s: at most one line per (topic, reason) in this many seconds (the count of
        those left out is added to the next line)
    :param clock: seconds, monotonic (injectable for tests)
    """

    def __init__(self, log, throttle_s=1.0, clock=time.monotonic):
        self.log, self.throttle_s, self.clock = log, throttle_s, clock
        self.counts = {}          # (topic, reason) -> count
        self._last_log = {}       # (topic, reason) -> time of the last line
        self._silenced = {}       # (topic, reason) -> rejections not logged since

    @property
    def total(self):
        return sum(self.counts.values())

    def reject(self, topic, rejection):
        key = (topic, rejection.reason)
        self.counts[key] = self.counts.get(key, 0) + 1
        now = self.clock()
        last = self._last_log.get(key)
        if last is not None and now - last < self.throttle_s:
            self._silenced[key] = self._silenced.get(key, 0) + 1
            return
        more = self._silenced.pop(key, 0)
        tail = f' ({more} more since the last report)' if more else ''
        self._last_log[key] = now
        self.log(f'{topic}: message rejected ({rejection.reason}): {rejection.detail}{tail}')

    def key_values(self):
        """``[(key, value)]`` for /diagnostics: ``rejected``, ``rejected/<reason>`` for every reason,
        ``rejected/<topic>/<reason>`` for each non-zero counter."""
        out = [('rejected', str(self.total))]
        for reason in REASONS:
            out.append((f'rejected/{reason}', str(sum(c for (_, r), c in self.counts.items() if r == reason))))
        out += [(f'rejected/{topic}/{reason}', str(c)) for (topic, reason), c in sorted(self.counts.items())]
        return out


class Freshness:
    """When an input last arrived (steady clock, ns) and whether it is stale.

    An input that never arrived is not stale (the node is waiting for it), unless
    ``stale_before_first`` says otherwise.
    """

    def __init__(self, timeout_ns, stale_before_first=False):
        self.timeout_ns = int(timeout_ns)
        self.last_ns = None
        self.stale_before_first = stale_before_first

    def touch(self, now_ns):
        self.last_ns = now_ns

    def age_ns(self, now_ns):
        return None if self.last_ns is None else now_ns - self.last_ns

    def stale(self, now_ns):
        if self.last_ns is None:
            return self.stale_before_first
        return now_ns - self.last_ns > self.timeout_ns

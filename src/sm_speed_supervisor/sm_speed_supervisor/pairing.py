"""Pairing q_dot_d and q_dot_ds by header stamp, as the supervisor node does it (no rclpy).

Each half is checked (``validation.check_vector``: names, length, finite, bound, stamps strictly
increasing per input) and must come after the last paired stamp. A pair is complete when both
halves of one stamp are there; older incomplete stamps are then dropped (their partner will never
come), and at most ``max_pending`` incomplete stamps are kept (the oldest goes first). The two halves
must carry the same names and lengths; without configured names the first accepted pair sets them.

Stamps are judged by the stream's own rhythm, never by this node's clocks (:class:`Rhythm`): once a
few pairs have come, a half stamped more than the jump window (``jump_samples`` median periods, or
``jump_ns``) after the last pair is held as suspect and changes no stamp order. A pair that
continues the earlier rhythm discards the suspects (counted: ``Outcome.discarded``); a complete
suspect pair within the window after an earlier suspect shows the stream itself jumped: the order
goes on from that pair.

Recovery without help (``gap_ns``): when no pair completed for ``gap_ns`` (the node's stale timeout,
steady clock), the stamp order starts afresh and learnt names are learnt again from the next pair,
so no message and no sequence of messages can keep valid input out for longer than that; the last
refused half of each input, and a held suspect pair, are offered again then (lock-step: the
controller sends its pair once and waits). A suspect taken that way is undone when the next pair
continues the rhythm from before it. Opt-in: a stamp farther than ``stamp_window_ns`` from every
given clock reading is rejected (``stamp_window``) and never becomes the stamp order.
"""

from dataclasses import dataclass, replace
from typing import Any, Optional, Sequence

from sm_runtime import validation

#: Pairs waiting for their other half are dropped beyond this many distinct stamps.
MAX_PENDING = 64
#: Suspect stamps held at most (the oldest goes first: a stream that jumped goes on from its newest).
MAX_SUSPECTS = 8
#: The rhythm: the median period of this many recent pair stamps; judged once this many pairs came.
RHYTHM_WINDOW, MIN_RHYTHM = 16, 4
#: Default jump window, in median periods.
JUMP_SAMPLES = 1000
INPUTS = ('joint_speed_desired', 'joint_speed_saturated')
#: Real time: at most this many input messages per window (ns) are decoded, the others dropped (3200/s: a
#: 1 kHz controller sends 2000/s).
INPUT_BUDGET = (32, 10_000_000)


class InputBudget:
    """At most ``limit`` inputs per ``window_ns`` (steady clock); the rest are dropped and counted."""

    def __init__(self, limit, window_ns):
        self.limit, self.window_ns = int(limit), int(window_ns)
        self.window_start_ns, self.used, self.dropped = None, 0, 0

    def take(self, now_ns):
        """True if this input may be handled now."""
        if self.window_start_ns is None or now_ns - self.window_start_ns >= self.window_ns:
            self.window_start_ns, self.used = now_ns, 0
        if self.used >= self.limit:
            self.dropped += 1
            return False
        self.used += 1
        return True


#: A stamp below this (ns, ten years) counts from near 0: sim time or a sample counter.
NEAR_ZERO_NS = 10 * 365 * 86_400 * 10**9


def time_base(stamp_ns, clocks, window_ns):
    """Which time base a stamp seems to be on: the name of the first ``(name, ns)`` clock within ``window_ns``,
    else a guess from its size (for the ``stamp_window`` WARN)."""
    for name, clock_ns in clocks:
        if abs(stamp_ns - clock_ns) <= window_ns:
            return name
    if 0 <= stamp_ns < NEAR_ZERO_NS:
        return f'a clock from near 0 ({stamp_ns / 1e9:.6g} s: sim time or a sample counter)'
    return f'another clock ({stamp_ns / 1e9:.6g} s)'


class Rhythm:
    """The median period of the last ``RHYTHM_WINDOW`` pair stamps (ns) and the jump window it gives."""

    def __init__(self, jump_samples=JUMP_SAMPLES, jump_ns=0):
        self.jump_samples, self.jump_ns = jump_samples, int(jump_ns)
        self.stamps = []

    def add(self, stamp_ns):
        self.stamps = self.stamps[-(RHYTHM_WINDOW - 1):] + [stamp_ns]

    def clear(self):
        self.stamps = []

    def period_ns(self):
        """Median period (ns), None before ``MIN_RHYTHM`` stamps."""
        if len(self.stamps) < MIN_RHYTHM:
            return None
        periods = sorted(b - a for a, b in zip(self.stamps, self.stamps[1:]))
        return periods[len(periods) // 2]

    def window_ns(self):
        """How far after the last pair a stamp may come and still continue the rhythm (ns); None: not known yet."""
        period = self.period_ns()
        if period is None:
            return None
        return self.jump_ns if self.jump_ns > 0 else self.jump_samples * period

    def continues(self, stamp_ns, after_ns):
        """True if ``stamp_ns`` follows ``after_ns`` within the window (or the window is not known)."""
        window = self.window_ns()
        return window is None or stamp_ns - after_ns <= window


@dataclass(frozen=True)
class Half:
    """One input message as the pairer sees it; ``payload`` is handed back with the pair (e.g. the message)."""

    names: Sequence[str]
    values: Sequence[float]
    payload: Any = None


@dataclass(frozen=True)
class Pair:
    stamp_ns: int
    desired: Half
    saturated: Half


@dataclass(frozen=True)
class Outcome:
    """What one input did: a complete ``pair``, a ``rejection`` (with the ``topic`` it counts for), or neither."""

    pair: Optional[Pair] = None
    topic: str = ''
    rejection: Optional[validation.Rejection] = None
    held: bool = False      #: a suspect half, kept aside (neither paired nor rejected)
    discarded: Sequence[validation.Rejection] = ()  #: suspects this input showed wrong (for the pair topic)


PAIR_TOPIC = '/'.join(INPUTS)


class StampPairer:
    def __init__(self, joint_names=None, max_pending=MAX_PENDING, gap_ns=None, stamp_window_ns=None,
                 jump_samples=JUMP_SAMPLES, jump_ns=0):
        """:param joint_names: names both halves must carry, in order; None: those of the first accepted pair
        :param gap_ns: no pair for this long (steady clock, ns): the order restarts and names are learnt again
        :param stamp_window_ns: largest accepted ``|stamp - clock|`` (ns) when clock readings are given
        :param jump_samples: the jump window in median periods of the stream's stamps
        :param jump_ns: the jump window in ns of stamp time instead, if > 0"""
        self.configured_names = list(joint_names) if joint_names else None
        self.joint_names = self.configured_names
        self.max_pending = max_pending
        self.gap_ns, self.stamp_window_ns = gap_ns, stamp_window_ns
        self.rhythm = Rhythm(jump_samples, jump_ns)
        self.pending = {}                 # stamp_ns -> [Half desired, Half saturated]
        self.suspects = {}                # stamp_ns -> [(Half, bound) or None] x 2: far ahead of the rhythm
        self.undo = None                  # a suspect taken at a gap: (order before it, its stamp)
        self.last_stamp_ns = None         # last paired stamp
        self.behind = []
        self.last_input_stamp = [None, None]
        self.progress_ns = None           # steady time of the last pair (or of the first input since a restart)
        self.refused = [None, None]       # per input: (stamp_ns, Half) of the last half that did not pair
        self.order_restarts = 0
        self.jumps_discarded = 0          # suspect stamps shown wrong by the stream's next pairs (or dropped)
        self.jumps_followed = 0           # suspect stamps the stream went on from (it jumped itself)

    def restart(self):
        """Start the stamp order afresh and drop incomplete pairs (real time, inputs stale); returns the
        suspects it discarded (Rejections)."""
        discarded = self._discard_suspects('the inputs went stale')
        self._forget()
        self.pending.clear()
        self.refused = [None, None]
        return discarded

    def _forget(self):
        self.last_stamp_ns, self.last_input_stamp = None, [None, None]
        self.joint_names = self.configured_names
        self.progress_ns = None
        self.rhythm.clear()
        self.undo = None
        self.behind = []                  # stamps of the refused pairs behind the order since the last pair

    def _gap(self, now_ns):
        return (self.gap_ns is not None and now_ns is not None and self.progress_ns is not None
                and now_ns - self.progress_ns > self.gap_ns)

    def _order(self):
        return self.last_stamp_ns, list(self.last_input_stamp), list(self.rhythm.stamps)

    def _discard_suspects(self, why):
        out = []
        for stamp_ns in sorted(self.suspects):
            after = '' if self.last_stamp_ns is None else f' ({(stamp_ns - self.last_stamp_ns) / 1e9:.6g} s after the last pair)'
            out.append(validation.Rejection('stamp_jump', f'stamp {stamp_ns} ns jumped ahead of the stream{after}; '
                                                          f'discarded: {why}'))
        self.jumps_discarded += len(out)
        self.suspects.clear()
        return out

    def expire(self, now_ns, replay=True):
        """Called periodically: after a gap, restart the order and (``replay``) offer the refused halves again.

        Returns the outcomes of the halves offered again (lock-step: the controller waits for its pair's
        answer; real time passes ``replay=False``, newer pairs come anyway). A complete suspect pair is
        offered too (the stream may have jumped and waits for its answer); the next pair that continues the
        rhythm from before it undoes it."""
        if not self._gap(now_ns):
            return []
        before = self._order() if self.rhythm.window_ns() is not None else None
        complete = sorted(s for s, slot in self.suspects.items() if None not in slot) if replay else []
        taken = self.suspects.pop(complete[0]) if complete else None
        discarded = self._discard_suspects('no pair continued from it')
        self._forget()
        self.order_restarts += 1
        refused = sorted((r for r in self.refused if r is not None and replay), key=lambda r: r[0])
        self.refused = [None, None]
        if len(refused) == 2 and refused[0][0] == refused[1][0]:
            self.pending.pop(refused[0][0], None)  # both halves of that stamp are offered again: they pair
        outcomes = [Outcome(topic=PAIR_TOPIC, discarded=discarded)] if discarded else []
        outcomes += [self.add(index, stamp_ns, half, bound, now_ns) for stamp_ns, index, half, bound in refused]
        if taken is not None:
            outcomes += [self.add(index, complete[0], half, bound, now_ns) for index, (half, bound) in enumerate(taken)]
            if before is not None and self.last_stamp_ns == complete[0]:
                self.undo = (before, complete[0])
        return outcomes

    def _undo_if_rhythm_returns(self, stamp_ns):
        """A suspect taken at a gap is undone by a stamp that continues the rhythm from before it."""
        if self.undo is None:
            return ()
        (last_ns, last_inputs, stamps), suspect_ns = self.undo
        if not last_ns < stamp_ns < suspect_ns:
            return ()
        rhythm = Rhythm(self.rhythm.jump_samples, self.rhythm.jump_ns)
        rhythm.stamps = stamps
        if not rhythm.continues(stamp_ns, last_ns):
            return ()
        self.last_stamp_ns, self.last_input_stamp, self.rhythm.stamps, self.undo = last_ns, last_inputs, stamps, None
        self.jumps_discarded += 1
        return (validation.Rejection('stamp_jump', f'stamp {suspect_ns} ns jumped ahead of the stream; answered '
                                                   'after a gap, then undone: the next pair continued the rhythm '
                                                   'before it'),)

    def _behind(self, stamp_ns, partner):
        """A refused half whose partner was refused at the same stamp: one more pair behind the order; True when
        ``MIN_RHYTHM`` such pairs came in increasing order and no pair was taken meanwhile."""
        if partner is None or partner[0] != stamp_ns:
            return False
        if self.behind and self.behind[-1] >= stamp_ns:
            self.behind = []
        self.behind.append(stamp_ns)
        return len(self.behind) >= MIN_RHYTHM

    def _suspect_origin(self, stamp_ns):
        """The suspect stamp that the complete pair ``stamp_ns`` continues from, if any (the stream itself jumped)."""
        earlier = [s for s in self.suspects if s < stamp_ns and self.rhythm.continues(stamp_ns, s)]
        return max(earlier) if earlier else None

    def _follow(self, origin_ns):
        """The stream went on from the suspect ``origin_ns``: the order continues from there."""
        self.suspects.clear()
        self.jumps_followed += 1
        self.last_stamp_ns, self.last_input_stamp = origin_ns, [origin_ns, origin_ns]
        self.rhythm.clear()
        self.rhythm.add(origin_ns)
        self.undo = None
        for old in [s for s in self.pending if s <= origin_ns]:
            del self.pending[old]

    def add(self, index, stamp_ns, half, bound, now_ns=None, clock_ns=()):
        """Input ``index`` (0: q_dot_d, 1: q_dot_ds) stamped ``stamp_ns``; ``bound``: |value| limit.

        :param now_ns: steady time of arrival (for ``gap_ns``)
        :param clock_ns: clock readings (ns) the stamp must be within ``stamp_window_ns`` of, one at least
        """
        topic = INPUTS[index]
        if (self.stamp_window_ns is not None and clock_ns
                and all(abs(stamp_ns - c) > self.stamp_window_ns for c in clock_ns)):
            return Outcome(topic=topic, rejection=validation.Rejection(
                'stamp_window', f'stamp {stamp_ns} ns is more than {self.stamp_window_ns / 1e9:g} s from this '
                                'node\'s clock'))
        discarded = []
        if self._gap(now_ns):
            discarded += self._discard_suspects('no pair continued from it')
            self._forget()
            self.order_restarts += 1
        if self.progress_ns is None:
            self.progress_ns = now_ns
        discarded += self._undo_if_rhythm_returns(stamp_ns)
        rejection = validation.check_vector(half.values, half.names, stamp_ns, expected_names=self.joint_names,
                                            bound=bound, last_stamp_ns=self.last_input_stamp[index])
        if rejection is None and self.last_stamp_ns is not None and stamp_ns <= self.last_stamp_ns:
            rejection = validation.Rejection('stamp_backwards', f'stamp {stamp_ns} ns is not after the last '
                                                                f'paired one ({self.last_stamp_ns} ns)')
        if rejection is not None:
            partner = self.refused[1 - index]
            self.refused[index] = (stamp_ns, index, half, bound)
            if rejection.reason in ('stamp_backwards', 'stamp_repeated') and self._behind(stamp_ns, partner):
                # Pairs with a rhythm of their own keep coming behind the order: it came from one far stamp.
                discarded.append(validation.Rejection(
                    'stamp_jump', f'the stamp order {self.last_stamp_ns} ns was ahead of {MIN_RHYTHM} pairs in a '
                                  'row: it restarts from them'))
                self.jumps_discarded += 1
                self._forget()
                self.order_restarts += 1
                self.add(1 - index, partner[0], partner[2], partner[3], now_ns)
                out = self.add(index, stamp_ns, half, bound, now_ns)
                return replace(out, discarded=tuple(discarded) + tuple(out.discarded))
            return Outcome(topic=topic, rejection=rejection, discarded=tuple(discarded))
        if self.last_stamp_ns is not None and not self.rhythm.continues(stamp_ns, self.last_stamp_ns):
            slot = self.suspects.setdefault(stamp_ns, [None, None])  # far ahead: held until the next pairs tell
            slot[index] = (half, bound)
            origin = self._suspect_origin(stamp_ns) if None not in slot else None
            if origin is None:
                if len(self.suspects) > MAX_SUSPECTS:
                    del self.suspects[min(self.suspects)]
                return Outcome(topic=topic, held=True, discarded=tuple(discarded))
            other = slot[1 - index][0]
            self._follow(origin)
            self.pending[stamp_ns] = [other, None] if index else [None, other]
            self.last_input_stamp[1 - index] = stamp_ns
        self.last_input_stamp[index] = stamp_ns
        self.refused[index] = None  # a later half of this input was taken: the refused one is obsolete
        slot = self.pending.setdefault(stamp_ns, [None, None])
        slot[index] = half
        if slot[0] is None or slot[1] is None:
            if len(self.pending) > self.max_pending:
                del self.pending[min(self.pending)]
            return Outcome(discarded=tuple(discarded))
        desired, saturated = self.pending.pop(stamp_ns)
        for old in [s for s in self.pending if s < stamp_ns]:
            del self.pending[old]  # their partner will never come
        if list(desired.names) != list(saturated.names) or len(desired.values) != len(saturated.values):
            self.refused[index] = (stamp_ns, index, half, bound)
            return Outcome(topic=PAIR_TOPIC, discarded=tuple(discarded), rejection=validation.Rejection(
                'names', f'the pair differs: {len(desired.values)} speeds named {list(desired.names)[:8]} vs '
                         f'{len(saturated.values)} named {list(saturated.names)[:8]}'))
        if self.joint_names is None:
            self.joint_names = list(desired.names)
        discarded += self._discard_suspects('the next pair continued the earlier rhythm')
        if self.undo is not None and stamp_ns > self.undo[1]:
            self.undo = None  # the stream goes on from the suspect taken at the gap: it jumped itself
        self.last_stamp_ns = stamp_ns
        self.rhythm.add(stamp_ns)
        self.behind = []
        self.progress_ns = now_ns
        self.refused = [None, None]
        return Outcome(pair=Pair(stamp_ns, desired, saturated), discarded=tuple(discarded))

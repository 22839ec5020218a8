"""``sm_replay``'s playback time: the schedule, pause and step, the keys, the progress line."""

from typing import List, Optional, Sequence


from .options import _NS



# --------------------------------------------------------------------------------------------
# Playback clock, keys, progress (pure: wall time is passed in)
# --------------------------------------------------------------------------------------------

def schedule(log_times_ns: Sequence[int], rate: float, start_ns: int) -> List[float]:
    """Wall-clock offsets (s after the start) at which each message is due: (t - start) / rate."""
    return [(t - start_ns) / _NS / rate for t in log_times_ns]


class PlaybackClock:
    """Maps bag time (ns) to wall time (s, monotonic) and back; pause, hold, resume and jumps.

    Running: ``bag(w) = anchor_bag + (w - anchor_wall) * rate``. Frozen while paused (by the
    user) or held (a flow-control wait): the bag time stands still and resumes from there.
    """

    def __init__(self, start_ns: int, rate: float, wall: float, paused: bool = False):
        self.rate = float(rate)
        self.anchor_bag = int(start_ns)
        self.anchor_wall = float(wall)
        self.paused = bool(paused)
        self.held = False

    @property
    def frozen(self) -> bool:
        return self.paused or self.held

    def bag_time(self, wall: float) -> int:
        """Bag time (ns) at wall time ``wall``."""
        if self.frozen:
            return self.anchor_bag
        return self.anchor_bag + int(round((wall - self.anchor_wall) * self.rate * _NS))

    def due(self, t_ns: int) -> float:
        """Wall time at which bag time ``t_ns`` is reached (inf while frozen)."""
        if self.frozen:
            return float('inf')
        return self.anchor_wall + (t_ns - self.anchor_bag) / _NS / self.rate

    def _set(self, wall: float, paused: bool, held: bool) -> None:
        if not self.frozen and (paused or held):
            self.anchor_bag = self.bag_time(wall)
        if self.frozen and not (paused or held):
            self.anchor_wall = wall
        self.paused, self.held = paused, held

    def pause(self, wall: float) -> None:
        self._set(wall, True, self.held)

    def resume(self, wall: float) -> None:
        self._set(wall, False, self.held)

    def toggle(self, wall: float) -> None:
        self._set(wall, not self.paused, self.held)

    def hold(self, wall: float) -> None:
        self._set(wall, self.paused, True)

    def release(self, wall: float) -> None:
        self._set(wall, self.paused, False)

    def jump(self, t_ns: int, wall: float) -> None:
        """Bag time is ``t_ns`` now (a step while paused, a new loop)."""
        self.anchor_bag = int(t_ns)
        self.anchor_wall = wall


TOGGLE, STEP, QUIT = 'toggle', 'step', 'quit'
_KEYS = {b' ': TOGGLE, b'\n': TOGGLE, b'\r': TOGGLE, b'p': TOGGLE, b's': STEP, b'S': STEP,
         b'q': QUIT, b'Q': QUIT}


def parse_keys(data: bytes) -> List[str]:
    """Control bytes -> commands (TOGGLE, STEP, QUIT); other bytes are ignored."""
    return [_KEYS[data[i:i + 1]] for i in range(len(data)) if data[i:i + 1] in _KEYS]


def progress_text(state: str, t_ns: int, start_ns: int, end_ns: Optional[int], sent: int,
                  total: Optional[int], rate: float, loop: int = 0) -> str:
    """One progress line: state, bag time since start / duration, messages sent / total, rate."""
    elapsed = max(0, t_ns - start_ns) / _NS
    parts = [f'[{state:<7}]']
    if end_ns is not None and end_ns > start_ns:
        duration = (end_ns - start_ns) / _NS
        parts.append(f'bag time {elapsed:9.3f} / {duration:.3f} s ({min(100.0, 100.0 * elapsed / duration):5.1f} %)')
    else:
        parts.append(f'bag time {elapsed:9.3f} s')
    parts.append(f'msgs {sent}' + (f' / {total}' if total is not None else ''))
    parts.append(f'rate {rate:g}x')
    if loop:
        parts.append(f'loop {loop + 1}')
    return '  '.join(parts)

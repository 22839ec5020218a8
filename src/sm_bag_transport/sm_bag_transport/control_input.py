"""``sm_replay``'s control input: keys from a TTY, stdin or a FIFO, read without blocking."""

import os
import select
import sys
from typing import List


from .options import ReplayError
from .playback_clock import parse_keys



# --------------------------------------------------------------------------------------------
# Control input
# --------------------------------------------------------------------------------------------

class ControlInput:
    """Keys from stdin (a TTY in cbreak mode, or a pipe) or a FIFO; ``fd`` None: no controls."""

    def __init__(self, spec: str):
        self.fd = None
        self._restore = None
        self._own_fd = False
        self.source = None
        if spec == 'none':
            return
        if spec in ('auto', 'stdin'):
            try:
                fd = sys.stdin.fileno()
            except (AttributeError, ValueError, OSError):
                if spec == 'stdin':
                    raise ReplayError('--control stdin: there is no stdin') from None
                return
            tty_in = os.isatty(fd)
            if spec == 'auto' and not tty_in:
                return
            self.fd = fd
            self.source = 'terminal' if tty_in else 'stdin'
            if tty_in:
                import termios
                import tty
                try:
                    self._restore = termios.tcgetattr(fd)
                    tty.setcbreak(fd)
                except termios.error:
                    self._restore = None
            return
        import stat
        try:
            if not stat.S_ISFIFO(os.stat(spec).st_mode):
                raise ReplayError(f'--control {spec}: not a FIFO (create one with mkfifo), nor auto|stdin|none')
            # Read-write: the FIFO always has a writer (us), so a writer closing is no EOF.
            self.fd = os.open(spec, os.O_RDWR | os.O_NONBLOCK)
        except OSError as exc:
            raise ReplayError(f'--control {spec}: {exc.strerror}') from None
        self._own_fd = True
        self.source = f'FIFO {spec}'

    def read(self) -> List[str]:
        """Commands available now (never blocks)."""
        if self.fd is None:
            return []
        commands = []
        while True:
            try:
                ready, _, _ = select.select([self.fd], [], [], 0)
            except (OSError, ValueError):
                self.fd = None
                return commands
            if not ready:
                return commands
            try:
                data = os.read(self.fd, 256)
            except BlockingIOError:
                return commands
            except OSError:
                data = b''
            if not data:   # EOF of a pipe: no more controls, playback goes on
                self.close()
                return commands
            commands += parse_keys(data)

    def close(self):
        if self._restore is not None:
            import termios
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._restore)
            except termios.error:
                pass
            self._restore = None
        if self._own_fd and self.fd is not None:
            os.close(self.fd)
        self.fd = None

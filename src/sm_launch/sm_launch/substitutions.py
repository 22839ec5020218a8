"""Launch substitutions (``$(name arg ...)``): the grammar of launch/frontend/grammar.lark, parsed by hand.

Names come from :mod:`.jazzy_names` (Jazzy's launch and launch_ros); an unknown one is a
:class:`LaunchFileError` naming it (and Jazzy's spelling where there is one).
"""

from dataclasses import dataclass

from . import jazzy_names
from .errors import LaunchFileError


@dataclass(frozen=True)
class Substitution:
    """``$(name arg ...)``; each argument is a tuple of parts (text or Substitution)."""

    name: str
    args: tuple


SUBSTITUTIONS = jazzy_names.SUBSTITUTIONS
_QUOTES = ('"', "'")


class _SubstitutionParser:
    def __init__(self, text):
        self.text = text
        self.pos = 0

    def fail(self, what):
        raise ValueError(f'{what} at character {self.pos + 1} of {self.text!r}')

    def peek(self, offset=0):
        i = self.pos + offset
        return self.text[i] if i < len(self.text) else ''

    def starts_substitution(self):
        return self.text.startswith('$(', self.pos)

    def template(self):
        """Top level: text (backslash escapes any character) and substitutions."""
        parts, buf = [], []
        while self.pos < len(self.text):
            if self.starts_substitution():
                if buf:
                    parts.append(''.join(buf))
                    buf = []
                parts.append(self.substitution(None))
            elif self.peek() == '\\' and self.peek(1):
                buf.append(self.peek(1))
                self.pos += 2
            else:
                buf.append(self.peek())
                self.pos += 1
        if buf:
            parts.append(''.join(buf))
        return tuple(parts)

    def substitution(self, quote):
        self.pos += 2
        start = self.pos
        if not self.peek().isalpha():
            self.fail('expected a substitution name after "$("')
        while self.peek() and (self.peek().isalnum() or self.peek() in '_-'):
            self.pos += 1
        name = self.text[start:self.pos]
        args = []
        while self.peek() == ' ':
            self.pos += 1
            args.append(self.argument(quote))
        if self.peek() != ')':
            self.fail(f'expected ")" closing $({name}' if self.peek() in ('', ' ') or self.peek().isalnum()
                      else f'unexpected {self.peek()!r} in $({name}')
        self.pos += 1
        if name not in SUBSTITUTIONS:
            raise ValueError(jazzy_names.refusal('substitution', name, SUBSTITUTIONS,
                                                 jazzy_names.JAZZY_ONLY_SUBSTITUTIONS))
        least, most = SUBSTITUTIONS[name].least, SUBSTITUTIONS[name].most
        if not least <= len(args) <= most:
            expected = f'{least}' if least == most else f'{least} to {most}'
            raise ValueError(f'$({name}) takes {expected} argument(s), got {len(args)}')
        return Substitution(name, tuple(args))

    def argument(self, quote):
        """One argument: a whole quoted template (only outside quotes) or unquoted parts."""
        if quote is None and self.peek() in _QUOTES:
            return self.quoted(self.peek())
        parts, buf = [], []
        while True:
            c = self.peek()
            if self.starts_substitution():
                if buf:
                    parts.append(''.join(buf))
                    buf = []
                parts.append(self.substitution(quote))
            elif c == '\\' and self.peek(1) not in ('', ' '):
                buf.append(self.peek(1))
                self.pos += 2
            elif c in ('', ' ', ')'):
                break
            elif c == '(' or c in _QUOTES and (quote is None or c == quote):
                self.fail(f'unexpected {c!r} in a substitution argument (quote the argument or escape it)')
            else:
                buf.append(c)
                self.pos += 1
        if buf:
            parts.append(''.join(buf))
        if not parts:
            self.fail('empty substitution argument')
        return tuple(parts)

    def quoted(self, quote):
        self.pos += 1
        parts, buf = [], []
        while True:
            c = self.peek()
            if not c:
                self.fail(f'unterminated {quote}')
            if c == quote:
                self.pos += 1
                break
            if self.starts_substitution():
                if buf:
                    parts.append(''.join(buf))
                    buf = []
                parts.append(self.substitution(quote))
            elif c == '\\' and self.peek(1):
                buf.append(self.peek(1))
                self.pos += 2
            else:
                buf.append(c)
                self.pos += 1
        if buf:
            parts.append(''.join(buf))
        if self.peek() not in ('', ' ', ')'):
            self.fail(f'unexpected {self.peek()!r} after a quoted argument')
        return tuple(parts)


def parse_substitutions(text):
    """``'a$(var b)c'`` -> ``('a', Substitution('var', (('b',),)), 'c')``; raises ValueError."""
    if text == '':
        return ('',)
    return _SubstitutionParser(text).template()


def has_substitution(parts):
    return any(isinstance(p, Substitution) for p in parts)

"""The checks every bag-reading command runs first: the integrity check (``--ignore-crc``) and the
comparison of the counts read with the counts the bag states (``--allow-short``)."""

import sys

import sm_bag as bag

IGNORE_CRC_HELP = ('read a bag whose integrity check fails (a chunk CRC mismatch, damaged '
                   'framing or index) as stored, with a warning, instead of refusing it')


def add_ignore_crc(parser) -> None:
    parser.add_argument('--ignore-crc', action='store_true', help=IGNORE_CRC_HELP)


def check(prog: str, path, ignore_crc: bool) -> bool:
    """Check ``path`` (:func:`bag.check_integrity`): True if it may be read.

    A damaged bag is one ``prog: error: ...`` line naming the first damaged record (its byte
    offset and topics) and False, or with ``ignore_crc`` one ``prog: warning: ...`` line and True.

    :raises bag.BagError: the bag cannot be opened at all
    """
    problems = bag.check_integrity(path)
    if not problems:
        return True
    line = ' '.join(bag.integrity_line(problems).split())
    if ignore_crc:
        print(f'{prog}: warning: {line}; read as stored (--ignore-crc)', file=sys.stderr, flush=True)
        return True
    print(f'{prog}: error: {line}; --ignore-crc reads it anyway', file=sys.stderr, flush=True)
    return False


ALLOW_SHORT_HELP = ('go on with a bag that holds fewer messages on a topic than its metadata.yaml or '
                    'MCAP summary says, with one warning line, instead of refusing it (exit 1)')


def check_counts(prog: str, path, held, topics=None, allow_short: bool = False) -> bool:
    """Compare ``held`` (topic -> messages read) with what the bag says it holds
    (:func:`bag.check_counts`): True if the tool may go on.

    A shortfall is one ``prog: error: ...`` line naming each topic, both counts and the storage,
    and False; with ``allow_short`` the same as a ``warning:`` line, and True. Counts the bag states
    too low, and storage files metadata.yaml does not list, are ``warning:`` lines.

    :raises bag.BagError: the bag cannot be read
    """
    check = bag.check_counts(path, held, topics)
    for line in check.warning_lines():
        print(f'{prog}: warning: {line}', file=sys.stderr, flush=True)
    line = check.short_line()
    if not line:
        return True
    if allow_short:
        print(f'{prog}: warning: {line}; going on with what is there (--allow-short)', file=sys.stderr, flush=True)
        return True
    print(f'{prog}: error: {line}', file=sys.stderr, flush=True)
    return False

"""The integrity check every bag-reading command runs first, and its ``--ignore-crc`` option."""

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

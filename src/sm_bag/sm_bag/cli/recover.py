"""``sm_bag_recover BAG``: rewrite what survived of a damaged bag into a complete one.

Usage::

    sm_bag_recover BAG [--output OUT] [--force] [--keep-unverified]

BAG is a bag directory or a .mcap file; OUT defaults to ``<BAG>_recovered`` beside it (for a
file ``x.mcap``: ``x_recovered``). The work is :func:`sm_bag.recover`. Exit 0 when a
bag was written (damaged or not; a chunk failing its CRC is left out and one ``warning:`` line
says what was lost: each damaged chunk's byte offset, topics and message count), 1 with one
``error:`` line when nothing could be recovered or the output cannot be written, 2 for bad
arguments. The messages recovered are compared with what the source says it holds (metadata.yaml,
the MCAP summary statistics): a topic short of its count that no damaged record explains is one
``error:`` line naming the topic, both counts and the storage, and exit 1 (the output is written).
"""

import argparse
import sys

import sm_bag as bag

PROG = 'sm_bag_recover'


def build_parser():
    parser = argparse.ArgumentParser(
        prog=PROG,
        description='Rewrite what survived of a damaged MCAP bag (e.g. a recorder killed with '
                    'SIGKILL: no summary, no metadata.yaml) into a complete bag that rosbags '
                    'and mcap open. Reads around damaged records and keeps every intact '
                    'message; reports the messages recovered per topic and every damaged '
                    'record. The source is only read.',
        epilog='Exit status: 0 a bag was written (what damaged chunks lost: one warning line), '
               '1 nothing could be recovered, the output cannot be written, or the source holds fewer '
               'messages on a topic than it says and no damage explains it (the output is written), '
               '2 bad arguments.')
    parser.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    parser.add_argument('--output', '-o', metavar='OUT',
                        help='bag directory to write (default: BAG_recovered beside BAG)')
    parser.add_argument('--force', '-f', action='store_true',
                        help='replace OUT if it exists (only its .mcap files and metadata.yaml '
                             'are removed)')
    parser.add_argument('--keep-unverified', action='store_true',
                        help='keep the messages of a chunk that fails its CRC check where each '
                             'record\'s framing is intact (their bytes may be wrong; the output\'s '
                             'sm_bag_recover metadata record lists them under "unverified"). '
                             'Without it such a chunk is left out')
    parser.add_argument('--ignore-crc', action='store_true',
                        help='accepted as by sm_analyze and sm_replay; recovery never stops at a '
                             'CRC mismatch')
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        recovery = bag.recover(args.bag, args.output, force=args.force,
                               keep_unverified=args.keep_unverified)
    except bag.BagError as exc:
        print(f'{PROG}: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'{PROG}: error: {exc.strerror or exc}: {exc.filename or args.bag}',
              file=sys.stderr)
        return 1
    for line in recovery.warnings:
        print(f'{PROG}: warning: {line}', file=sys.stderr)
    for line in recovery.lines():
        print(line)
    return 0 if _counts_agree(args.bag, recovery) else 1


def _counts_agree(source, recovery) -> bool:
    """What was recovered against what the source says it holds; topics of damaged records are
    left to the warning that says what they lost. A source whose counts cannot be read (no
    summary, an unreadable metadata.yaml) states nothing to compare."""
    damaged = {t for f in recovery.files for p in f.report.problems if p.lost for t in f.report.topics_of(p)}
    try:
        check = bag.check_counts(source, recovery.counts)
    except bag.BagError:
        return True
    short = [m for m in check.short if m.topic not in damaged]
    for line in check.warning_lines():
        print(f'{PROG}: warning: {line}', file=sys.stderr)
    if not short:
        return True
    print(f'{PROG}: error: {check._replace(mismatches=short).short_line()}', file=sys.stderr)
    return False


if __name__ == '__main__':
    sys.exit(main())

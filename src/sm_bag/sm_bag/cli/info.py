"""``sm_info BAG``: what ``ros2 bag info BAG`` prints, for every bag ``bag.read`` reads.

Usage::

    sm_info BAG

BAG is a bag directory (MCAP or sqlite3, compressed or not, metadata version 4-9) or a single
.mcap or .db3 file. The layout is rosbag2_py's ``format_bag_metadata`` (Jazzy): files, bag size,
storage id, ROS distro, duration, start and end (local time), messages, and per topic (sorted by
name) type, count and serialization format; service event topics are listed as services. The
counts are what the storage holds (the sqlite3 files' own, the MCAP summary statistics); a topic
holding fewer than metadata.yaml says is one ``error:`` line after the listing, naming the topic,
both counts and the storage, and exit 1. Exit 0, or 1 with one ``error:`` line for a bag that
cannot be read (a truncated one: run sm_bag_recover), 2 for bad arguments.
"""

import argparse
import os
import sys
import time
from pathlib import Path
from typing import List

import sm_bag as bag
from sm_bag.cli import checks

PROG = 'sm_info'
#: Width of the longest label ("Topic information: ") in rosbag2's layout.
INDENT = 19
SERVICE_EVENT_SUFFIX = '/_service_event'


def format_file_size(size: int) -> str:
    """Bytes as rosbag2 prints them: '512 B', '12.3 KiB', '1.0 MiB'."""
    value, units, index = float(size), ('B', 'KiB', 'MiB', 'GiB', 'TiB'), 0
    while value >= 1024 and index < 4:
        value /= 1024
        index += 1
    return f'{value:.0f} {units[index]}' if index == 0 else f'{value:.1f} {units[index]}'


def format_seconds(ns: int) -> str:
    """'12.000000001' (seconds, nine decimals)."""
    seconds, frac = divmod(int(ns), 1_000_000_000)
    return f'{seconds}.{frac:09d}'


def format_time_point(ns: int) -> str:
    """'Dec 15 2026 08:00:00.000000000 (1797321600.000000000)', local time as rosbag2 prints it."""
    seconds, frac = divmod(int(ns), 1_000_000_000)
    local = time.localtime(seconds)
    return (f'{time.strftime("%b %e %Y", local)} {time.strftime("%H:%M:%S", local)}.{frac:09d} '
            f'({format_seconds(ns)})')


def is_service_event(topic: bag.TopicInfo) -> bool:
    return topic.name.endswith(SERVICE_EVENT_SUFFIX) and topic.type_name.endswith('_Event')


def format_info(info: bag.BagInfo, sizes: List[int]) -> str:
    """The text ``ros2 bag info`` prints for ``info`` (files of ``sizes`` bytes)."""
    pad = ' ' * INDENT
    start = info.start_ns if info.start_ns is not None else 0
    end = info.end_ns if info.end_ns is not None else start
    topics = sorted(info.topics.values(), key=lambda t: t.name)
    services = [t for t in topics if is_service_event(t)]
    plain = [t for t in topics if not is_service_event(t)]
    counts = [t.message_count or 0 for t in topics]
    service_messages = sum(t.message_count or 0 for t in services)
    lines = ['']
    names = [Path(f).name for f in info.files]
    lines.append('Files:             ' + (names[0] if names else ''))
    lines += [pad + n for n in names[1:]]
    lines.append('Bag size:          ' + format_file_size(sum(sizes)))
    lines.append('Storage id:        ' + info.storage_identifier)
    lines.append('ROS Distro:        ' + (info.ros_distro or 'unknown'))
    lines.append('Duration:          ' + format_seconds(end - start) + 's')
    lines.append('Start:             ' + format_time_point(start))
    lines.append('End:               ' + format_time_point(end))
    lines.append('Messages:          ' + str(sum(counts) - service_messages))

    def topic_line(t):
        return (f'Topic: {t.name} | Type: {t.type_name} | Count: {t.message_count or 0} | '
                f'Serialization Format: {t.message_encoding}')
    lines.append('Topic information: ' + (topic_line(plain[0]) if plain else ''))
    lines += [pad + topic_line(t) for t in plain[1:]]
    lines.append(f'Service:           {len(services)}')

    def service_line(t):
        name = t.name[:-len(SERVICE_EVENT_SUFFIX)]
        return (f'Service: {name} | Type: {t.type_name[:-len("_Event")]} | '
                f'Event Count: {t.message_count or 0} | Serialization Format: {t.message_encoding}')
    lines.append('Service information: ' + (service_line(services[0]) if services else ''))
    lines += [' ' * (INDENT + 2) + service_line(t) for t in services[1:]]
    return '\n'.join(lines) + '\n'


def build_parser():
    parser = argparse.ArgumentParser(
        prog=PROG, description='Print what ros2 bag info prints about a rosbag2 bag: files, size, '
                               'storage, duration, start and end, and per topic its type, message '
                               'count and serialization format. Reads MCAP and sqlite3 bags, '
                               'compressed or not, metadata versions 4-9.',
        epilog='Counts are what the storage holds; one holding fewer messages than metadata.yaml says is an '
               'error line after the listing. Exit status: 0 printed, 1 the bag cannot be read or holds fewer '
               'messages than it says, 2 bad arguments.')
    parser.add_argument('bag', metavar='BAG', help='bag directory, .mcap or .db3 file')
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        info = bag.bag_info(args.bag)
        sizes = [os.path.getsize(f) for f in info.files]
    except bag.BagError as exc:
        print(f'{PROG}: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'{PROG}: error: {args.bag}: {exc.strerror or exc}', file=sys.stderr)
        return 1
    sys.stdout.write(format_info(info, sizes))
    sys.stdout.flush()
    held = {name: t.message_count for name, t in info.topics.items() if t.message_count is not None}
    try:
        if not checks.check_counts(PROG, args.bag, held, list(held)):
            return 1
    except bag.BagError as exc:
        print(f'{PROG}: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())

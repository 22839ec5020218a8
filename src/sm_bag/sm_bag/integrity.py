"""The whole-bag check the tools run before they read a bag: every damaged record of its MCAP files."""

from pathlib import Path
from typing import Dict, List, NamedTuple

from .layout import bag_source
from .scan import ScanProblem, ScanReport, scan_mcap


class IntegrityProblem(NamedTuple):
    """One damaged place of a bag, for the tools' ``error:`` / ``warning:`` line."""
    file: Path
    offset: int
    what: str                   #: ``file: what; topics in it: ...``
    topics: List[str]
    lost: bool


def check_integrity(path) -> List[IntegrityProblem]:
    """Every damaged record of the bag's MCAP files ([] when intact): chunk CRCs, framing, the
    summary's chunk index, the summary and data section CRCs. A truncated file's missing end is
    not listed (the readers refuse such a file on their own). Bags not stored as MCAP files
    (sqlite3, file-compressed) are not checked: [].

    :raises BagError: as :func:`.layout.bag_source`
    """
    source = bag_source(path)
    if source.storage_identifier != 'mcap' or source.compression_mode == 'file':
        return []
    out = []
    for file in source.files:
        report = ScanReport(file)
        for _ in scan_mcap(file, report, records=False):
            pass
        merged: Dict[int, ScanProblem] = {}     # one entry per damaged record
        for p in report.problems:
            if p.crash and not report.complete:
                continue
            known = merged.get(p.offset)
            merged[p.offset] = p if known is None else known._replace(
                what=f'{known.what}; {p.what.split(": ", 1)[-1]}',
                channel_ids=known.channel_ids | p.channel_ids, lost=known.lost or p.lost)
        out += [IntegrityProblem(Path(file), p.offset, report.describe(p), report.topics_of(p),
                                 p.lost) for p in merged.values()]
    return out


def integrity_line(problems: List[IntegrityProblem]) -> str:
    """The first problem and how many more, on one line."""
    line = problems[0].what
    if len(problems) > 1:
        line += f' (and {len(problems) - 1} more damaged record(s), at byte(s) ' + \
            ', '.join(str(p.offset) for p in problems[1:6]) + (', ...' if len(problems) > 6 else '') + ')'
    return line

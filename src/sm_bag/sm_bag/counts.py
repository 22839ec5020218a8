"""What a bag says it holds against what is read from it, per topic.

A bag states its message counts twice at most: in metadata.yaml (``topics_with_message_count``)
and, for MCAP files, in each file's summary statistics. :func:`check_counts` compares the counts
a reader yielded with both; a topic read short of a count is a shortfall, one read beyond it a
wrong count. Storage files in the bag directory that metadata.yaml does not list (a split bag
whose metadata lost a file) are named too, since nothing reads them.
"""

from pathlib import Path
from typing import Dict, Iterable, List, NamedTuple, Optional

from .layout import MCAP_STORAGE, bag_source, resolve_topic

#: Where a claimed count comes from, as the tools' lines name it.
METADATA_CLAIM = 'metadata.yaml'
SUMMARY_CLAIM = 'the MCAP summary statistics'
#: Suffixes of rosbag2 storage files (plain and file-compressed).
_STORAGE_SUFFIXES = ('.mcap', '.db3', '.mcap.zstd', '.db3.zstd')


class CountMismatch(NamedTuple):
    """One topic whose count read differs from a count the bag states."""
    topic: str
    claimed: int        #: what the bag says it holds
    held: int           #: what was read
    claim: str          #: where ``claimed`` comes from (:data:`METADATA_CLAIM`, :data:`SUMMARY_CLAIM`)


class CountCheck(NamedTuple):
    """Outcome of :func:`check_counts`."""
    path: str
    storage: str                    #: e.g. 'sqlite3', 'mcap', 'mcap, file-compressed'
    mismatches: List[CountMismatch]
    unlisted: List[str]             #: storage files of the directory metadata.yaml does not list

    @property
    def short(self) -> List[CountMismatch]:
        """Topics read short of what the bag says it holds."""
        return [m for m in self.mismatches if m.held < m.claimed]

    @property
    def surplus(self) -> List[CountMismatch]:
        """Topics read beyond what the bag says (its count is wrong; nothing is missing)."""
        return [m for m in self.mismatches if m.held > m.claimed]

    def _where(self) -> str:
        return f'bag {self.path} ({self.storage} storage)'

    def _unlisted_text(self) -> str:
        return (f'{", ".join(self.unlisted)} in the bag directory, not listed in metadata.yaml, '
                'not read')

    def short_line(self) -> str:
        """One line: every shortfall with both counts ('' if none)."""
        if not self.short:
            return ''
        parts = [f'{m.topic}: {m.held} messages read, {m.claim} says {m.claimed}' for m in self.short]
        extra = f' ({self._unlisted_text()})' if self.unlisted else ''
        return f'{self._where()} holds fewer messages than it says: ' + '; '.join(parts) + extra

    def warning_lines(self) -> List[str]:
        """What is worth a warning besides a shortfall: wrong counts, unlisted files."""
        lines = []
        if self.surplus:
            parts = [f'{m.topic}: {m.held} messages read, {m.claim} says {m.claimed}' for m in self.surplus]
            lines.append(f'{self._where()} holds more messages than it says (its counts are wrong): '
                         + '; '.join(parts))
        if self.unlisted and not self.short:
            lines.append(f'{self._where()}: {self._unlisted_text()}')
        return lines


def _storage_label(source) -> str:
    mode = f', {source.compression_mode}-compressed' if source.compression_mode else ''
    return f'{source.storage_identifier}{mode}'


def claimed_counts(path) -> Dict[str, Dict[str, int]]:
    """claim -> {topic: count}: metadata.yaml's counts, and for plain MCAP the summary statistics
    (summed over the files; missing when a file has none).

    :raises BagError: as :func:`.reader.bag_info`
    """
    from .reader import bag_info

    source = bag_source(path)
    claims: Dict[str, Dict[str, int]] = {}
    listed: Dict[str, int] = {}
    for entry in (source.metadata or {}).get('topics_with_message_count') or []:
        try:
            name = str(entry['topic_metadata']['name'])
            listed[name] = listed.get(name, 0) + int(entry.get('message_count') or 0)
        except (KeyError, TypeError, ValueError):
            continue
    if source.metadata is not None:
        claims[METADATA_CLAIM] = listed
    if source.reader == MCAP_STORAGE:
        summary = {name: t.message_count for name, t in bag_info(path).topics.items()}
        if all(n is not None for n in summary.values()):
            claims[SUMMARY_CLAIM] = summary
    return claims


def count_messages(path, topics: Optional[Iterable[str]] = None, *, check_crcs: bool = True,
                   start_ns: Optional[int] = None) -> Dict[str, int]:
    """topic -> messages :func:`.reader.read` yields (raw, not decoded), every topic of the bag
    (or of ``topics``) with a key.

    :raises BagError: as :func:`.reader.read`
    """
    from .reader import bag_info, read

    available = bag_info(path).topics
    names = list(available) if topics is None else [resolve_topic(t, available) or t for t in topics]
    counts = {t: 0 for t in names}
    for m in read(path, names, decode=False, check_crcs=check_crcs, start_ns=start_ns):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


def unlisted_files(path) -> List[str]:
    """Storage files of a bag directory that its metadata.yaml does not list (names, sorted)."""
    source = bag_source(path)
    if source.metadata is None or not Path(path).is_dir():
        return []
    listed = {f.name for f in source.files}
    return sorted(f.name for f in Path(path).iterdir()
                  if f.is_file() and f.name.endswith(_STORAGE_SUFFIXES) and f.name not in listed)


def check_counts(path, held: Dict[str, int], topics: Optional[Iterable[str]] = None) -> CountCheck:
    """Compare ``held`` (topic -> messages read, e.g. :func:`count_messages`) with every count the
    bag states, for ``topics`` (default: every topic ``held`` or a claim names).

    :raises BagError: as :func:`claimed_counts`
    """
    source = bag_source(path)
    claims = claimed_counts(path)
    wanted = None if topics is None else set(topics)
    mismatches = []
    for claim, counts in claims.items():
        names = list(counts) + [t for t in held if t not in counts]
        for topic in names:
            if wanted is not None and topic not in wanted:
                continue
            claimed, got = counts.get(topic, 0), held.get(topic, 0)
            if claimed != got:
                mismatches.append(CountMismatch(topic, claimed, got, claim))
    return CountCheck(str(path), _storage_label(source), mismatches, unlisted_files(path))

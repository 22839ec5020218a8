"""The ament index search path of this process, completed with the interpreter's own prefix.

The bag library finds the ``.msg`` and type-description files of a message package through the
ament index (``ament_index_python``, which reads ``AMENT_PREFIX_PATH``). With the ROS 2 wheels
from PyPI the message packages live in the Python environment itself (``sys.prefix`` holds
``share/ament_index``), and two usual ways of starting a command leave that prefix off the path:
an activated venv (``AMENT_PREFIX_PATH`` unset) and colcon's ``install/setup.bash`` (only the
workspace's install prefixes). The interpreter's prefix is where this process imported its message
modules from, so their definitions are there too: it is appended (searched last).
"""

import os
import sys
from pathlib import Path
from typing import List

AMENT_PREFIX_PATH = 'AMENT_PREFIX_PATH'
#: The directory of package markers that makes a prefix part of the ament index.
INDEX_MARKERS = Path('share') / 'ament_index' / 'resource_index' / 'packages'


def holds_ament_index(prefix: str) -> bool:
    """True if ``prefix`` has an ament resource index of packages."""
    return (Path(prefix) / INDEX_MARKERS).is_dir()


def search_prefixes(environ=None) -> List[str]:
    """The prefixes of ``AMENT_PREFIX_PATH`` (in order), then ``sys.prefix`` if it holds an index
    and is not listed already."""
    environ = os.environ if environ is None else environ
    prefixes = [p for p in environ.get(AMENT_PREFIX_PATH, '').split(os.pathsep) if p]
    listed = {os.path.realpath(p) for p in prefixes}
    if holds_ament_index(sys.prefix) and os.path.realpath(sys.prefix) not in listed:
        prefixes.append(sys.prefix)
    return prefixes


def complete_prefix_path(environ=None) -> str:
    """Set ``AMENT_PREFIX_PATH`` in ``environ`` (default: this process's) to :func:`search_prefixes`.

    Idempotent. Child processes started afterwards inherit the completed path. Returns the value
    ('' when neither the variable nor the interpreter's prefix gives a prefix; the variable is then
    left as it was).
    """
    environ = os.environ if environ is None else environ
    value = os.pathsep.join(search_prefixes(environ))
    if value and environ.get(AMENT_PREFIX_PATH) != value:
        environ[AMENT_PREFIX_PATH] = value
    return value

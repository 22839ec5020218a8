"""Where the workspace's files are, and scripts of it (examples/, tools/) loaded as modules."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / 'examples'
TOOLS = ROOT / 'tools'


def load_script(path):
    """The script at ``path`` imported as a module named after its file (once per process). The
    scripts are not packages, and putting their folders on sys.path would let their names shadow others."""
    path = Path(path).resolve()
    name = path.stem
    loaded = sys.modules.get(name)
    if loaded is not None and Path(getattr(loaded, '__file__', '') or '').resolve() != path:
        raise ImportError(f'{path}: a module named {name!r} is already loaded from {loaded.__file__}')
    if loaded is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]

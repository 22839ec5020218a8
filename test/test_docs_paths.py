"""The README and docs/ name only files that exist: every `src/...`, `test/...`, `bench/...`,
`tools/...`, `docs/...` or `examples/...` path in backquotes is a file or directory of the repository."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
PATH = re.compile(r'`((?:src|test|bench|tools|docs|examples|requirements)/[A-Za-z0-9_./\-*]+)`')


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.name)
def test_every_path_a_page_names_exists(page):
    missing = sorted({m.group(1) for m in PATH.finditer(page.read_text(encoding='utf-8'))
                      if not list(ROOT.glob(m.group(1).rstrip('/')))})
    assert not missing, f'{page.relative_to(ROOT)} names paths that do not exist: {missing}'

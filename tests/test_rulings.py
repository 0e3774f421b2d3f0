"""docs/rulings.md is the catalog's rulings, word for word, and every ruling cited exists."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

import pytest

from . import document
from .conftest import ROOT

CITED = re.compile(r"\b[Rr]ulings? (\d+)")


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("rulings_doc", ROOT / "docs" / "rulings.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _catalog() -> Path:
    found = document.spec_dir()
    if found is None:
        pytest.skip(document.not_found("docs/rulings.md"))
    return found / document.CATALOG


def test_rulings_page_matches_the_catalog() -> None:
    gen = _generator()
    expected = gen.render(_catalog().read_text(encoding="utf-8"))
    page = (ROOT / "docs" / "rulings.md").read_text(encoding="utf-8")
    assert page == expected, "docs/rulings.md is stale: run `python docs/rulings.py`"


def test_every_cited_ruling_exists() -> None:
    page = (ROOT / "docs" / "rulings.md").read_text(encoding="utf-8")
    known = {int(n) for n in re.findall(r'<a id="ruling-(\d+)"></a>', page)}
    assert known == set(range(1, len(known) + 1)) and len(known) >= 23
    cited: dict[int, str] = {}
    files = [
        p for top in ("schemas", "gateway", "backends", "cli") for p in (ROOT / top).rglob("*.py")
    ]
    files += [p for p in (ROOT / "docs").glob("*.md") if p.name != "rulings.md"]
    files.append(ROOT / "README.md")
    for f in files:
        for m in CITED.finditer(f.read_text(encoding="utf-8")):
            cited.setdefault(int(m.group(1)), str(f.relative_to(ROOT)))
    assert cited, "nothing cites a ruling: the pattern is wrong"
    unknown = {n: where for n, where in cited.items() if n not in known}
    assert not unknown, f"cited rulings that docs/rulings.md does not have: {unknown}"

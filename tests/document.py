"""The interface document's endpoint facts, kept in the repository as data.

The suite must pass on a clone with nothing beside it, so what the tests need from the
document (every endpoint's name, sim twin, kind, section and, where the document names
one, its type) lives in ``tests/data/document_endpoints.json``. That file is a
transcription of the catalog page (``CATALOG.md``, the English listing of
``interface-v0.4.0.zh.txt``), made by this module, never derived from
``schemas/catalog.py``: the tests compare the project's catalog against it.

Where the original document is found (``$RGW_SPEC_DIR``, or ``shared/spec`` beside the
checkout or beside the folder of its git worktrees), the cross-check tests regenerate
the transcription and compare it with the stored one, and look every name up in the
Chinese original; elsewhere they skip, saying the document was not found.

    python -m tests.document [PATH/TO/CATALOG.md]     # rewrite the stored transcription
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "document_endpoints.json"
ORIGINAL = "interface-v0.4.0.zh.txt"
CATALOG = "CATALOG.md"

# a ROS type as the catalog writes it: pkg/kind/Name, pkg/Name, Name.srv, or a bare
# message name of sensor_msgs (the sensors table says "Image, Image, CameraInfo")
_QUALIFIED = re.compile(r"\b([a-z_]+)/(?:(msg|srv|action)/)?([A-Z]\w+)")
_FILE = re.compile(r"\b([A-Z]\w+)\.(msg|srv|action)\b")
_BARE = re.compile(r"^(Image|CameraInfo|CompressedImage)\b")


def spec_dir() -> Path | None:
    """Where the original document lies, or None when it is not beside this checkout."""
    env = os.environ.get("RGW_SPEC_DIR")
    # set, it is the only place looked at (so a run can also pretend there is none)
    candidates = (
        [Path(env)]
        if env
        else [ROOT.parent / "shared" / "spec", ROOT.parent.parent / "shared" / "spec"]
    )
    return next((c for c in candidates if (c / ORIGINAL).is_file()), None)


def not_found(what: str = "tests/data/document_endpoints.json") -> str:
    return (
        f"the interface document ({ORIGINAL}) was not found: set RGW_SPEC_DIR to its "
        f"folder, or lay shared/spec beside the checkout, to cross-check {what} against it"
    )


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _type_names(cell: str) -> list[str]:
    """The type names a type cell gives, in order (one per name of a multi-name row where
    the cell lists several, as the sensors table does)."""
    parts = [p.strip() for p in cell.split(",")]
    out = []
    for p in parts:
        for rx in (_QUALIFIED, _FILE):
            m = rx.search(p)
            if m:
                out.append(m.group(3) if rx is _QUALIFIED else m.group(1))
                break
        else:
            m = _BARE.match(p)
            if m:
                out.append(m.group(1))
    return out


def transcribe(catalog: str) -> list[dict[str, Any]]:
    """Every endpoint row of the catalog page's tables, one entry per name."""
    rows: list[dict[str, Any]] = []
    section = ""
    header: list[str] = []
    for line in catalog.splitlines():
        if line.startswith("## "):
            section, header = line[3:].strip(), []
            continue
        if not line.startswith("|"):
            header = []
            continue
        cells = _cells(line)
        if cells and cells[0] == "name":
            header = cells
            continue
        if not header or set(line) <= set("|-: "):
            continue
        row = dict(zip(header, cells, strict=False))
        names = [n.strip() for n in row["name"].split(",")]
        twins = [t.strip() for t in row.get("twin", "-").split(",")]
        types = _type_names(row["type"])
        for k, name in enumerate(names):
            twin = twins[k] if k < len(twins) and twins[k] != "-" else ""
            typ = types[k] if len(types) == len(names) else (types[0] if types else "")
            rows.append(
                {"name": name, "twin": twin, "kind": row["kind"], "type": typ, "section": section}
            )
    return rows


def stored() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = json.loads(DATA.read_text(encoding="utf-8"))
    return rows


def render(rows: list[dict[str, Any]]) -> str:
    return json.dumps(rows, indent=1, ensure_ascii=False) + "\n"


def main(argv: list[str]) -> int:
    if argv:
        path = Path(argv[0])
    else:
        found = spec_dir()
        if found is None:
            print(not_found(), file=sys.stderr)
            return 2
        path = found / CATALOG
    DATA.parent.mkdir(parents=True, exist_ok=True)
    tmp = DATA.with_suffix(".tmp")
    tmp.write_text(render(transcribe(path.read_text(encoding="utf-8"))), encoding="utf-8")
    tmp.replace(DATA)
    print(f"wrote {DATA.relative_to(ROOT)} from {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

"""The suite's report: counts, JSON, and JUnit XML for CI.

JUnit XML is written with the standard library's ``xml.etree.ElementTree`` (the format
is a few elements; no dependency is worth it): one ``<testsuite name="rgw check">``
with one ``<testcase>`` a check (``classname`` its domain, ``time`` its seconds), a
``<failure>`` for a failed check and ``<skipped>`` for a skipped one, each with the
detail as its message. The file is written atomically (a temporary file beside it,
then renamed), so CI never reads half a report.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .runner import STATUSES, Outcome


def counts(outcomes: Sequence[Outcome]) -> dict[str, int]:
    c = Counter(o.status for o in outcomes)
    return {s: c.get(s, 0) for s in STATUSES}


def as_json(outcomes: Sequence[Outcome], about: dict[str, Any]) -> dict[str, Any]:
    return {**about, "counts": counts(outcomes), "checks": [asdict(o) for o in outcomes]}


def junit(outcomes: Sequence[Outcome], name: str = "rgw check") -> ET.Element:
    c = counts(outcomes)
    suite = ET.Element(
        "testsuite",
        name=name,
        tests=str(len(outcomes)),
        failures=str(c["fail"]),
        errors="0",
        skipped=str(c["skip"]),
        time=f"{sum(o.seconds for o in outcomes):.3f}",
    )
    for o in outcomes:
        case = ET.SubElement(
            suite,
            "testcase",
            classname=o.name.split(".", 1)[0],
            name=o.name,
            time=f"{o.seconds:.3f}",
        )
        ET.SubElement(case, "properties").extend(
            [
                ET.Element("property", name="doc", value=o.doc),
                ET.Element("property", name="motion", value=str(o.motion).lower()),
                ET.Element("property", name="base", value=str(o.base).lower()),
            ]
        )
        if o.status == "fail":
            ET.SubElement(case, "failure", message=o.detail, type="CheckFailed").text = o.detail
        elif o.status == "skip":
            ET.SubElement(case, "skipped", message=o.detail)
        else:
            ET.SubElement(case, "system-out").text = o.detail
    root = ET.Element("testsuites", name=name)
    root.append(suite)
    return root


def write_junit(path: str | Path, outcomes: Sequence[Outcome]) -> None:
    """Write the JUnit XML of ``outcomes`` to ``path``, atomically."""
    target = Path(path)
    tree = ET.ElementTree(junit(outcomes))
    ET.indent(tree)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or ".")
    try:
        with os.fdopen(fd, "wb") as f:
            tree.write(f, encoding="utf-8", xml_declaration=True)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

"""Generate ``docs/interface.md`` from the catalog: ``python -m schemas.docs > docs/interface.md``.

A test keeps the file current, so the reference never drifts from what is served.
"""

from __future__ import annotations

import sys

import msgspec

from ._base import ACTIONS, MESSAGES, SERVICES, STRUCTS
from .catalog import ENDPOINTS, all_names

DOCUMENT = tuple(e for e in ENDPOINTS if not e.extra)

KIND = {
    "pub": "topic, robot publishes",
    "sub": "topic, robot subscribes (command)",
    "srv": "service",
    "act": "action",
}


def _fields(t: type[msgspec.Struct]) -> str:
    parts = []
    for f in msgspec.structs.fields(t):
        parts.append(f"`{f.name}`")
    return ", ".join(parts) or "(empty)"


def render() -> str:
    out = [
        "# Interface reference",
        "",
        "Generated from `schemas/catalog.py` by `python -m schemas.docs`; do not edit by hand.",
        f"{len(DOCUMENT)} endpoints and {sum(1 for e in DOCUMENT if e.twin)} simulation twins",
        f"({len(all_names())} names), and {len(ENDPOINTS) - len(DOCUMENT)} sim extras that the "
        "document does not list (marked *extra*).",
        "Keys on Zenoh drop the leading slash and take the namespace as prefix",
        "(docs/wire.md). A simulated robot serves the twin names by default (`--names sim`), the",
        "plain names with `--names plain`.",
        "",
    ]
    section = ""
    for e in ENDPOINTS:
        if e.section != section:
            section = e.section
            out += [
                f"## {section}",
                "",
                "| name | sim twin | kind | type | since | what |",
                "|---|---|---|---|---|---|",
            ]
        twin = f"`{e.twin}`" if e.twin else "-"
        alias = f" (alias `{', '.join(e.aliases)}`)" if e.aliases else ""
        alias += " *extra*" if e.extra else ""
        alias += f" (JSON: `{e.json}`)" if e.json else ""
        out.append(
            f"| `{e.name}`{alias} | {twin} | {e.kind} | `{e.type}` | {e.since} | {e.summary} |"
        )
        nxt = ENDPOINTS.index(e) + 1
        if nxt == len(ENDPOINTS) or ENDPOINTS[nxt].section != section:
            out.append("")
    out += ["## Types", "", "| type | fields |", "|---|---|"]
    for name, t in sorted(MESSAGES.items()):
        out.append(f"| `{name}` | {_fields(t)} |")
    for name, s in sorted(SERVICES.items()):
        out.append(f"| `{name}` | request {_fields(s.Request)}; response {_fields(s.Response)} |")
    for name, a in sorted(ACTIONS.items()):
        out.append(
            f"| `{name}` | goal {_fields(a.Goal)}; result {_fields(a.Result)}; "
            f"feedback {_fields(a.Feedback)} |"
        )
    out += [
        "",
        "## Checked command variants",
        "",
        "Command topics whose ROS type is a standard one are checked by these rules:",
        "",
    ]
    for e in ENDPOINTS:
        if e.command:
            doc = (STRUCTS[e.command].__doc__ or "").strip().replace("\n", " ")
            doc = " ".join(doc.split())
            out.append(f"- `{e.name}` (`{e.command}`): {doc}")
    out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    sys.stdout.write(render())

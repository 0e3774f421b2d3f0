"""The generic calls' types, written out from the catalog: ``python -m gateway.client.typed``.

``robot.call(name, ...)`` and ``robot.next(name, ...)`` take any endpoint by name, so
their return type depends on the name. For a type checker to know that
``robot.call("/control/set_property", ...)`` is a ``SetProperty_Response`` and
``robot.next("/feedback/joint")`` a ``JointState``, :class:`~.robot.Robot` and
:class:`~.aio.AsyncRobot` carry one ``@overload`` per type, its names as a ``Literal``,
between two marker lines this module writes (a test checks they are current); any
other string falls through to the plain signature (``Any``).
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path
from typing import Final

from schemas import BY_NAME, SERVICES, message_type

METHODS: Final = ("call", "next")
FILES: Final = {"robot.py": False, "aio.py": True}


def _groups(kind: str) -> dict[str, list[str]]:
    """Return type name -> the catalog names (plain, twins, aliases) of that type."""
    out: dict[str, list[str]] = defaultdict(list)
    for name, e in sorted(BY_NAME.items()):
        if e.kind != kind:
            continue
        t = SERVICES[e.type].Response if kind == "srv" else message_type(e)
        out[t.__name__].append(name)
    return dict(sorted(out.items()))


def begin(method: str) -> str:
    return f"    # --- {method}'s typed overloads: `python -m gateway.client.typed` writes them ---"


def end(method: str) -> str:
    return f"    # --- end of {method}'s typed overloads ---"


def _overload(d: str, method: str, name_type: str, rest: list[str], returns: str) -> list[str]:
    """One overload as ruff formats it (exploded, with trailing commas, so it stays)."""
    return [
        "    @overload",
        f"    {d} {method}(",
        "        self,",
        *name_type.splitlines(),
        *(f"        {r}," for r in rest),
        f"    ) -> {returns}: ...",
    ]


def _names(names: list[str]) -> str:
    if len(names) == 1:
        return f'        name: Literal["{names[0]}"],'
    quoted = "".join(f'            "{n}",\n' for n in names)
    return "        name: Literal[\n" + quoted + "        ],"


def overloads(is_async: bool, method: str) -> str:
    """The overload block of ``method`` of Robot (``is_async`` False) or AsyncRobot."""
    d = "async def" if is_async else "def"
    if method == "call":
        groups, rest = _groups("srv"), ["request: Any = None", "timeout: float = 10.0"]
    else:
        groups = _groups("pub")
        rest = ["timeout: float = 5.0", "where: Callable[[Any], bool] | None = None"]
    lines = [begin(method)]
    for type_name, names in groups.items():
        lines += _overload(d, method, _names(names), rest, f"_S.{type_name}")
    lines += _overload(d, method, "        name: str,", rest, "Any")
    lines.append(end(method))
    return "\n".join(lines) + "\n"


def current(path: Path, is_async: bool, method: str) -> tuple[str, str]:
    """(the block in ``path``, the block the catalog gives)."""
    text = path.read_text(encoding="utf-8")
    a, b = text.index(begin(method)), text.index(end(method)) + len(end(method)) + 1
    return text[a:b], overloads(is_async, method)


def main() -> int:
    here = Path(__file__).parent
    for name, is_async in FILES.items():
        path = here / name
        for method in METHODS:
            text = path.read_text(encoding="utf-8")
            old, new = current(path, is_async, method)
            if old != new:
                tmp = path.with_suffix(".py.tmp")
                tmp.write_text(text.replace(old, new), encoding="utf-8")
                tmp.replace(path)  # atomically
                print(f"wrote {path} ({method})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

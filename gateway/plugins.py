"""Backends as plug-ins: what ``rgw serve --backend NAME`` finds, and how it is configured.

A backend is published by any installed distribution as an entry point of the group
``robot_gateway.backends`` (:data:`GROUP`) whose object is a :class:`BackendPlugin`: a
build function and the backend's own options, a msgspec Struct. The project's backends
(``none``, ``mujoco``, ``pinocchio``) are registered the same way in its pyproject.toml;
docs/backends.md says how to write one.

>>> # in your package's pyproject.toml:
>>> #   [project.entry-points."robot_gateway.backends"]
>>> #   arm7 = "arm7_gateway:plugin"
>>> class Options(msgspec.Struct, forbid_unknown_fields=True):
...     port: str = "/dev/ttyUSB0"
...     rate: Annotated[float, msgspec.Meta(gt=0, le=1000)] = 500.0
>>> plugin = BackendPlugin(build=lambda o: Arm7(o.port, o.rate), options=Options)

Options come from a YAML mapping (``--backend-config FILE``) and ``key=value`` pairs
(``-o``, which win over the file, each value read as a YAML scalar), checked against the
Struct with msgspec: a bad one is refused by :class:`OptionError`, which names the option
and the rule, before anything is built.

Entry points are read only when asked (``importlib.metadata`` and the plug-ins' modules
cost start-up time), and a plug-in's module should import its heavy dependencies inside
``build``, so ``rgw serve --backend list`` stays fast and shows a plug-in whose extra is
not installed.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Generic, TypeVar

import msgspec

from .provider import Backend

#: the entry-point group that ``rgw serve --backend NAME`` reads
GROUP: Final = "robot_gateway.backends"
#: a backend's name: what ``--backend`` takes and an entry point may be called
NAME_RULE: Final = re.compile(r"[a-z][a-z0-9_-]{0,39}")


class NoOptions(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The options of a backend that has none."""


OptionsT = TypeVar("OptionsT", bound=msgspec.Struct)


class PluginError(Exception):
    """An installed plug-in cannot be used (it is not a :class:`BackendPlugin`, or its
    module fails to import); the message names the entry point."""


class UnknownBackend(LookupError):
    """No backend of that name is installed; ``known`` lists the ones that are."""

    def __init__(self, name: str, known: Iterable[str]) -> None:
        self.name = name
        self.known = sorted(known)
        super().__init__(f"unknown backend {name!r}; installed: {', '.join(self.known)}")


class OptionError(ValueError):
    """A backend option breaks its rule: ``option`` names it ("" for the whole set)."""

    def __init__(self, option: str, rule: str) -> None:
        self.option = option
        self.rule = rule
        super().__init__(f"option {option}: {rule}" if option else rule)


@dataclass(frozen=True)
class BackendPlugin(Generic[OptionsT]):
    """What an entry point of :data:`GROUP` names.

    ``build(options)`` makes the backend from its checked ``options`` (an instance of the
    ``options`` Struct, whose fields, types, defaults and ``msgspec.Meta`` constraints are
    the backend's configuration); ``summary`` is the line ``rgw serve --backend list``
    shows; ``extra`` names the project extra that brings what ``build`` imports
    (``"sim"``), so a missing one is reported as ``pip install robot-gateway[sim]``.
    """

    build: Callable[[OptionsT], Backend]
    options: type[OptionsT] = NoOptions  # type: ignore[assignment]
    summary: str = ""
    extra: str = ""
    #: modules ``build`` needs (checked without importing them, for ``--backend list``)
    requires: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if not callable(self.build):
            raise TypeError(f"BackendPlugin.build must be callable, got {self.build!r}")
        if not (isinstance(self.options, type) and issubclass(self.options, msgspec.Struct)):
            raise TypeError(
                f"BackendPlugin.options must be a msgspec Struct type, got {self.options!r}"
            )

    def configure(
        self, given: Mapping[str, Any] | None = None, pairs: Iterable[str] = ()
    ) -> OptionsT:
        """The checked options: ``given`` (a config file's mapping), then each
        ``key=value`` of ``pairs`` over it; :class:`OptionError` names the first bad one."""
        merged: dict[str, Any] = dict(given or {})
        for pair in pairs:
            key, value = parse_pair(pair)
            merged[key] = value
        fields = {f.encode_name for f in msgspec.structs.fields(self.options)}
        for key in merged:
            if key not in fields:
                known = ", ".join(sorted(fields)) or "none"
                raise OptionError(key, f"not an option of this backend (its options: {known})")
        try:
            return msgspec.convert(merged, self.options, strict=False)
        except msgspec.ValidationError as e:
            raise _option_error(str(e), self.options) from None

    def missing(self) -> list[str]:
        """The modules of ``requires`` that are not installed."""
        import importlib.util

        out = []
        for mod in self.requires:
            try:
                if importlib.util.find_spec(mod) is None:
                    out.append(mod)
            except (ImportError, ValueError):
                out.append(mod)
        return out

    def describe(self) -> list[tuple[str, str, str]]:
        """Each option as (name, type, default), for ``rgw serve --backend list``."""
        import msgspec.inspect as mi

        info = mi.type_info(self.options)
        assert isinstance(info, mi.StructType)
        out = []
        for f in info.fields:
            default = (
                ""
                if f.required
                else repr(f.default if f.default is not msgspec.NODEFAULT else f.default_factory())
            )
            out.append((f.encode_name, _type_name(f.type), default))
        return out


def parse_pair(pair: str) -> tuple[str, Any]:
    """``key=value``, the value read as a YAML scalar (``2`` an int, ``true`` a bool,
    ``[1, 2]`` a list, anything else a string)."""
    import yaml

    key, sep, text = pair.partition("=")
    key = key.strip()
    if not sep or not key:
        raise OptionError("", f"-o {pair!r}: expected KEY=VALUE")
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        value = text
    return key, value


def read_config(path: Path) -> dict[str, Any]:
    """A ``--backend-config`` file: a YAML (or JSON) mapping of option to value."""
    import yaml

    try:
        text = path.read_text()
    except OSError as e:
        raise OptionError("", f"--backend-config {path}: {e.strerror or e}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise OptionError("", f"--backend-config {path}: not YAML ({e})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise OptionError("", f"--backend-config {path}: must be a mapping of option: value")
    return {str(k): v for k, v in data.items()}


def _option_error(text: str, options: type[msgspec.Struct]) -> OptionError:
    """msgspec's "Expected `float` >= 0, got `int` - at `$.speed`" as option ``speed``;
    a value outside a Literal's says the values it may take."""
    rule, _, where = text.rpartition(" - at `")
    if not rule:
        return OptionError("", text)
    name = where.rstrip("`").removeprefix("$").lstrip(".").split(".", 1)[0].split("[", 1)[0]
    rule = rule[0].lower() + rule[1:]
    if rule.startswith("invalid enum value"):
        import msgspec.inspect as mi

        info = mi.type_info(options)
        assert isinstance(info, mi.StructType)
        for f in info.fields:
            if f.encode_name == name and isinstance(f.type, mi.LiteralType):
                rule += f": must be one of {', '.join(sorted(map(str, f.type.values)))}"
    return OptionError(name, rule)


def _type_name(t: Any) -> str:
    """A field's type and its rule, as ``rgw serve --backend list`` shows them."""
    import msgspec.inspect as mi

    if isinstance(t, (mi.FloatType, mi.IntType)):
        bounds = [
            f"{op} {v:g}"
            for op, v in ((">=", t.ge), (">", t.gt), ("<=", t.le), ("<", t.lt))
            if v is not None
        ]
        return " ".join(["float" if isinstance(t, mi.FloatType) else "int", *bounds])
    if isinstance(t, mi.StrType):
        return f"str matching {t.pattern}" if t.pattern else "str"
    if isinstance(t, mi.BoolType):
        return "bool"
    if isinstance(t, mi.LiteralType):
        return "|".join(sorted(str(v) for v in t.values))
    if isinstance(t, mi.UnionType):
        return " | ".join(_type_name(x) for x in t.types)
    if isinstance(t, mi.NoneType):
        return "none"
    return type(t).__name__.removesuffix("Type").lower()


def installed() -> dict[str, Any]:
    """Every backend entry point installed, by name (not loaded: ``load`` does)."""
    from importlib.metadata import entry_points

    found: dict[str, Any] = {}
    for ep in entry_points(group=GROUP):
        found.setdefault(ep.name, ep)
    return found


def load(name: str, builtin: Mapping[str, str] | None = None) -> BackendPlugin[Any]:
    """The plug-in called ``name``; :class:`UnknownBackend` if none is installed.

    ``builtin`` maps names to ``module:attribute`` references used when no entry point
    has that name: an editable install made before the project declared its entry points
    still finds its own backends.
    """
    eps = installed()
    if name in eps:
        ref = eps[name].value
        try:
            obj = eps[name].load()
        except Exception as e:
            raise PluginError(
                f"backend {name!r} ({ref}) does not import: {type(e).__name__}: {e}"
            ) from e
    elif builtin and name in builtin:
        ref = builtin[name]
        obj = _resolve(ref)
    else:
        raise UnknownBackend(name, {*eps, *(builtin or {})})
    if not isinstance(obj, BackendPlugin):
        raise PluginError(
            f"backend {name!r} ({ref}) is a {type(obj).__name__}, not a "
            "gateway.plugins.BackendPlugin"
        )
    return obj


def names(builtin: Mapping[str, str] | None = None) -> list[str]:
    """The names of every installed backend, sorted."""
    return sorted({*installed(), *(builtin or {})})


def _resolve(ref: str) -> Any:
    import importlib

    module, _, attr = ref.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj

"""The install's pieces: which extra of robot-gateway brings which module, and the one
line a command says when its extra is not installed (exit status 8).

The base install is the client (the SDK, the wire, the schemas and the client commands);
``[sim]`` adds the simulator and the controller core, ``[view]`` Foxglove, ``[record]``
MCAP, ``[ros2]`` rclpy, ``[demo]`` pyarrow and PyAV (LeRobot datasets)
(pyproject.toml). A command checks its extra before it does
anything (:func:`require`), and ``cli.main`` turns any import of a missing extra's module
that slips past into the same line (:func:`missing_extra`), so no traceback reaches the
user.
"""

from __future__ import annotations

import importlib.util
from typing import Final

from .exitcodes import CANNOT_SERVE, CliError

#: the modules each extra installs (import names), in the order they are checked
EXTRAS: Final = {
    "sim": ("mujoco", "pinocchio", "ruckig", "scipy", "gtsam", "skimage", "simplejpeg"),
    "view": ("foxglove",),
    "record": ("mcap",),
    "ros2": ("rclpy",),
    "demo": ("pyarrow", "av"),
}
#: a module's extra, by its top-level import name
EXTRA_OF: Final = {mod: extra for extra, mods in EXTRAS.items() for mod in mods}
#: the exit status of a command whose extra is not installed
MISSING_EXTRA: Final = CANNOT_SERVE


def install_line(extra: str, module: str) -> str:
    """What to say when ``module`` of ``extra`` is missing: one line, with the command."""
    return (
        f"{module} is not installed; install robot-gateway[{extra}]: "
        f"pip install 'robot-gateway[{extra}]'"
    )


def installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(extra: str, modules: tuple[str, ...] | None = None) -> None:
    """A :class:`CliError` (exit 8) naming ``extra`` unless its modules (or ``modules``)
    are installed. Looks them up without importing them (fast, nothing runs)."""
    for module in EXTRAS[extra] if modules is None else modules:
        if not installed(module):
            raise CliError(install_line(extra, module), MISSING_EXTRA)


def missing_extra(e: BaseException) -> str | None:
    """The line for an import of a missing extra's module (None: not one of those)."""
    if not isinstance(e, ModuleNotFoundError) or not e.name:
        return None
    top = e.name.split(".", 1)[0]
    extra = EXTRA_OF.get(top)
    return install_line(extra, top) if extra else None

"""What the gateway drives: the narrow :class:`Backend` interface and its implementations."""

from collections.abc import Callable

from gateway.provider import Backend, GoalHandle, Hub, NullBackend, Provider, Unavailable


def _sim(**kw: object) -> Backend:
    from .sim import SimBackend  # MuJoCo and Pinocchio load only when asked for

    return SimBackend(**kw)  # type: ignore[arg-type]


def _pinocchio(**kw: object) -> Backend:
    from .pinocchio import PinocchioBackend

    return PinocchioBackend(**kw)  # type: ignore[arg-type]


BACKENDS: dict[str, Callable[[], Backend]] = {
    "none": NullBackend,
    "mujoco": _sim,
    "pinocchio": _pinocchio,
}

__all__ = ["BACKENDS", "Backend", "GoalHandle", "Hub", "NullBackend", "Provider", "Unavailable"]

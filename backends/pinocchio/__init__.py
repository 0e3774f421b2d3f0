"""The robot's 20 joints integrated with Pinocchio: the controller core on a second
plant, with no MuJoCo (``rgw serve --backend pinocchio``; the tests drive the core
directly on it)."""

from .backend import PinocchioBackend
from .plant import PinocchioPlant, PlantError

__all__ = ["PinocchioBackend", "PinocchioPlant", "PlantError"]

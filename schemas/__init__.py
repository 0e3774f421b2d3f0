"""Every message, service and action of the interface document V0.4.0 as msgspec Structs.

>>> from schemas import MoveRobot_Goal
>>> MoveRobot_Goal(type="MoveJoint", motion_group="Torso", target=[0.0, 0.1, 0.2]).target
[0.0, 0.1, 0.2]
"""

from ._base import (
    ACTIONS,
    MESSAGES,
    SERVICES,
    STRUCTS,
    ActionType,
    CommandError,
    Lenient,
    ServiceType,
    Strict,
)
from .catalog import BY_NAME, ENDPOINTS, Endpoint, all_names, served
from .chassis import *  # noqa: F403
from .geometry import *  # noqa: F403
from .hands import *  # noqa: F403
from .joints import *  # noqa: F403
from .navigation import *  # noqa: F403
from .protocol import *  # noqa: F403
from .sensors import *  # noqa: F403
from .std import *  # noqa: F403
from .supervisor import *  # noqa: F403
from .wholebody import *  # noqa: F403


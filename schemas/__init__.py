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
from .chassis import *
from .geometry import *
from .hands import *
from .joints import *
from .navigation import *
from .protocol import *
from .sensors import *
from .std import *
from .supervisor import *
from .wholebody import *

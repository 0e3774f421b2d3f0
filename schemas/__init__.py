"""Every message, service and action of the interface document V0.4.0 as msgspec Structs.

>>> from schemas import MoveRobot_Goal
>>> MoveRobot_Goal(type="MoveJoint", motion_group="Torso", target=[0.0, 0.1, 0.2]).target
[0.0, 0.1, 0.2]
"""

from ._base import ACTIONS as ACTIONS
from ._base import MESSAGES as MESSAGES
from ._base import SERVICES as SERVICES
from ._base import STRUCTS as STRUCTS
from ._base import ActionType as ActionType
from ._base import CommandError as CommandError
from ._base import GatewayError as GatewayError
from ._base import InputError as InputError
from ._base import Lenient as Lenient
from ._base import ServiceType as ServiceType
from ._base import Strict as Strict
from .cameras import *
from .catalog import BY_NAME as BY_NAME
from .catalog import ENDPOINTS as ENDPOINTS
from .catalog import Endpoint as Endpoint
from .catalog import all_names as all_names
from .catalog import extras as extras
from .catalog import served as served
from .chassis import *
from .gateway_topics import *
from .geometry import *
from .hands import *
from .joints import *
from .navigation import *
from .protocol import *
from .sensors import *
from .std import *
from .supervisor import *
from .wholebody import *

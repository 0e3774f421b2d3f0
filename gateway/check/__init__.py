"""``rgw check``: a conformance suite derived from the interface document, runnable
against any gateway (the simulator, the robot behind ``rgw serve --backend ros2``).

>>> from gateway.client import connect                          # doctest: +SKIP
>>> from gateway.check import Context, Options, run, select
>>> with connect("tcp/127.0.0.1:7447") as robot:
...     ctx = Context(robot, Options(allow_motion=True))
...     for o in run(ctx, select(only=["joints"])):
...         print(o.name, o.status, o.detail)

One module a domain, each check a small function registered with its name, the section
of the document it verifies and whether it moves the robot (:mod:`.registry`): the
gateway itself (:mod:`.gateway`), every endpoint of the catalog (:mod:`.endpoints`),
topic rates (:mod:`.rates`), joints, whole-body motion, hands and grippers, the base,
maps and navigation, sensors and the supervisor. Read-only checks run by default;
``allow_motion`` adds small, slow, reversible moves of each part, each returned to its
start, and ``allow_base`` a short slow drive and back. :mod:`.runner` selects and runs
them; :mod:`.report` writes the table, JSON and JUnit XML.
"""

# isort: off
# registration order is the order the checks run (read-only ones first)
from . import (
    gateway,
    endpoints,
    rates,
    joints,
    wholebody,
    hands,
    base,
    navigation,
    sensors,
    supervisor,
)

# isort: on
from .context import Context, Options, Sample
from .registry import REGISTRY, Check, CheckFailed, Skip, check
from .runner import Outcome, run, select

__all__ = [
    "REGISTRY",
    "Check",
    "CheckFailed",
    "Context",
    "Options",
    "Outcome",
    "Sample",
    "Skip",
    "base",
    "check",
    "endpoints",
    "gateway",
    "hands",
    "joints",
    "navigation",
    "rates",
    "run",
    "select",
    "sensors",
    "supervisor",
    "wholebody",
]

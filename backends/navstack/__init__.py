"""The simulated robot's navigation stack: maps, mapping (2D SLAM) and localization.

The real robot runs its own nodes for these endpoints; a simulated robot needs them too,
so they live here, beside the sim backend, as providers of section 4's services and of
``/feedback/chassis_pose``, ``/map`` and ``/tf``. One concept per module: the map folder
(:mod:`.map_store`), the log-odds grid (:mod:`.occupancy_grid`), the distance field
(:mod:`.distance_field`), the scan matcher (:mod:`.scan_matcher`), the pose graph
(:mod:`.pose_graph`), SLAM (:mod:`.slam`), the particle filter
(:mod:`.particle_filter`), odometry with the gyro (:mod:`.odometry`) and the estimators'
driver (:mod:`.engine`). See docs/navigation.md.
"""

from __future__ import annotations

from pathlib import Path

from gateway.provider import Provider


def providers(
    map_dir: Path, state_file: Path | None, base: Provider | None = None
) -> list[Provider]:
    """The stack (``/feedback/chassis_pose``, ``/map``, ``/tf``; the supervisor's node
    host), its three service providers, the navigator (``/control/nav2_pose``, which
    drives ``base``: the backend), ``/control/ctrl_pose`` and docking
    (``/save_charging_pose``, ``/auto_charing``), sharing one state."""
    from .base_driver import BaseDriver
    from .ctrl_pose import CtrlPose
    from .docking import Docking
    from .localization_node import LocalizationNode
    from .map_manager import MapManager
    from .mapping_node import MappingNode
    from .navigator import Navigator
    from .stack import NavStack

    stack = NavStack(map_dir, state_file)
    nav = Navigator(stack, base)
    driver = BaseDriver(base)
    return [
        stack,
        MapManager(stack),
        MappingNode(stack),
        LocalizationNode(stack),
        nav,
        CtrlPose(stack, driver, nav),
        Docking(stack, driver, nav),
    ]

"""``rgw nav goto|localize`` and ``rgw map show``: navigation as a user does it.

``rgw nav goto X Y YAW`` sends a /control/nav2_pose goal and follows it on
``_gateway/navigation`` (the SDK's :class:`~gateway.client.Navigation`): each change of
state and, while it drives, the distance left, on stderr; the final status on stdout;
the exit status says how it ended (0 reached, 1 failed, 3 canceled, 4 refused, 7 still
running at ``--timeout``). Ctrl-C cancels the goal (a zero /control/cmd_vel, ruling 16).

``rgw nav localize X Y YAW`` is /localization_node/relocalization with the 6x6
covariance built from two standard deviations (``--sigma-xy`` m, ``--sigma-yaw`` deg):
the particle filter spreads its particles that far around the guess.

``rgw map show NAME -o map.png`` draws a saved map (occupied black, free white, unknown
grey, map_server's colours) with its charging pose (an arrow, where the robot docks),
and, when NAME is the gateway's loaded map, the robot where it is now. The map is read
from the gateway's map folder (``/map_manager/get_map_folder``) or from ``--map-dir``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from .common import Subparsers, client_options, command, connect, timeout_of
from .exitcodes import CANCELED, FAILED, OK, REJECTED, TIMEOUT, UNAVAILABLE, USAGE, CliError
from .extras import require

NAV_EXAMPLES = """
rgw nav goto 1.5 0.5 90 --deg         # drive there; exit 0 once reached
rgw nav goto 0 0 0 --timeout 120      # exit 7 if it still drives after 120 s
rgw nav localize 0.4 -0.2 0           # relocalize: the robot is about here (10 cm, 10 deg)
rgw nav localize 2 1 180 --deg --sigma-xy 0.5 --sigma-yaw 30
"""
MAP_EXAMPLES = """
rgw map show room -o room.png          # the map, its charging pose, the robot if loaded
rgw map show lab -o lab.png --map-dir ~/maps   # a map folder on this machine, no gateway
"""
#: how unsure ``rgw nav localize`` says the guess is, by default: a person's placing
SIGMA_XY = 0.1
SIGMA_YAW_DEG = 10.0
#: seconds between two progress lines while the goal drives
PROGRESS_EVERY = 1.0
#: pixels per map cell of ``rgw map show``'s image (5 cm cells: 4 px, 8 cm a cm)
SCALE = 4


def register(sub: Subparsers) -> None:
    nav = command(sub, "nav", "navigate: goto a pose in the map, localize the robot", NAV_EXAMPLES)
    nsub = nav.add_subparsers(dest="nav_cmd", metavar="COMMAND", required=True)
    g = nsub.add_parser("goto", help="send a /control/nav2_pose goal and follow it to its end")
    _pose_args(g)
    client_options(g, "seconds to wait for the goal's end (default: for ever)")
    g.add_argument("--quiet", "-q", action="store_true", help="no progress lines on stderr")
    g.set_defaults(func=cmd_goto)
    loc = nsub.add_parser(
        "localize", help="relocalize from a guess of the pose (a default covariance)"
    )
    _pose_args(loc)
    loc.add_argument(
        "--sigma-xy",
        type=float,
        default=SIGMA_XY,
        metavar="M",
        help=f"standard deviation of x and y, m (default {SIGMA_XY:g})",
    )
    loc.add_argument(
        "--sigma-yaw",
        type=float,
        default=SIGMA_YAW_DEG,
        metavar="DEG",
        help=f"standard deviation of the heading, degrees (default {SIGMA_YAW_DEG:g})",
    )
    client_options(loc)
    loc.set_defaults(func=cmd_localize)
    m = command(sub, "map", "maps: draw a saved map with its charging pose", MAP_EXAMPLES)
    msub = m.add_subparsers(dest="map_cmd", metavar="COMMAND", required=True)
    show = msub.add_parser("show", help="draw map NAME into a PNG file")
    show.add_argument("name", help="the map's name (see /map_manager/get_map_list)")
    show.add_argument("-o", "--output", required=True, metavar="FILE.png", help="image to write")
    show.add_argument(
        "--map-dir", type=Path, default=None, help="read the map from this folder, not the gateway"
    )
    client_options(show)
    show.set_defaults(func=cmd_map_show)


def _pose_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("x", type=float, help="m, in map")
    p.add_argument("y", type=float, help="m, in map")
    p.add_argument("yaw", type=float, help="heading, rad (degrees with --deg)")
    p.add_argument("--deg", action="store_true", help="YAW is in degrees")


def _pose(args: argparse.Namespace) -> tuple[float, float, float]:
    yaw = math.radians(args.yaw) if args.deg else args.yaw
    for name, v in (("X", args.x), ("Y", args.y), ("YAW", yaw)):
        if not math.isfinite(v):
            raise CliError(f"{name} must be a finite number, got {v}", USAGE)
    if abs(yaw) > 2 * math.pi:
        raise CliError(f"YAW must be in [-2 pi, 2 pi] rad (or [-360, 360] with --deg), got {yaw}")
    return args.x, args.y, yaw


# --- rgw nav goto ------------------------------------------------------------------------


def cmd_goto(args: argparse.Namespace) -> int:
    x, y, yaw = _pose(args)
    with connect(args) as robot:
        nav = robot.base.navigate_to(x, y, yaw)
        deadline = None if args.timeout is None else time.monotonic() + args.timeout
        said, next_line = "", 0.0
        try:
            while not nav.wait(0.2):
                s = nav.status
                now = time.monotonic()
                if s is not None and not args.quiet and (s.state != said or now >= next_line):
                    why = f": {s.reason}" if s.reason and s.state != said else ""
                    print(
                        f"goal {s.goal_id}: {s.state}, {s.distance_remaining:.2f} m to go{why}",
                        file=sys.stderr,
                        flush=True,
                    )
                    said, next_line = s.state, now + PROGRESS_EVERY
                if deadline is not None and now > deadline:
                    print(
                        f"rgw nav goto: the goal still runs ({nav.state}) after "
                        f"{args.timeout:g} s; it goes on (cancel: rgw pub /control/cmd_vel '{{}}')",
                        file=sys.stderr,
                    )
                    return TIMEOUT
        except KeyboardInterrupt:  # wait() canceled the goal
            print("rgw nav goto: canceled", file=sys.stderr)
            return CANCELED
        if nav.refusal is not None:
            e = nav.refusal
            print(f"rgw nav goto: the gateway refused the goal: {e.message} [{e.code}]",
                  file=sys.stderr)  # fmt: skip
            return REJECTED
        s = nav.status
        assert s is not None
        print(f"goal {s.goal_id}: {s.state}" + (f": {s.reason}" if s.reason else ""))
        return {"reached": OK, "canceled": CANCELED}.get(s.state, FAILED)


# --- rgw nav localize --------------------------------------------------------------------


def covariance(sigma_xy: float, sigma_yaw: float) -> list[float]:
    """The 6x6 row-major covariance of a planar guess: x, y and yaw (rad) variances on
    the diagonal, z, roll and pitch none (they are not estimated)."""
    c = [0.0] * 36
    c[0] = c[7] = sigma_xy**2
    c[35] = sigma_yaw**2
    return c


def cmd_localize(args: argparse.Namespace) -> int:
    x, y, yaw = _pose(args)
    if not (math.isfinite(args.sigma_xy) and 0 < args.sigma_xy <= 10):
        raise CliError(f"--sigma-xy must be in (0, 10] m, got {args.sigma_xy}")
    if not (math.isfinite(args.sigma_yaw) and 0 < args.sigma_yaw <= 180):
        raise CliError(f"--sigma-yaw must be in (0, 180] degrees, got {args.sigma_yaw}")
    req = {
        "pose": {
            "pose": {
                "position": {"x": x, "y": y},
                "orientation": {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
            },
            "covariance": covariance(args.sigma_xy, math.radians(args.sigma_yaw)),
        }
    }
    with connect(args) as robot:
        reply = robot.call("/localization_node/relocalization", req, timeout=timeout_of(args))
    print(reply.message)
    return OK if reply.success else FAILED


# --- rgw map show ------------------------------------------------------------------------


def cmd_map_show(args: argparse.Namespace) -> int:
    require("sim", ("PIL", "yaml"))
    from schemas import CommandError
    from schemas.navigation import check_map_name

    try:
        check_map_name("NAME", args.name)
    except CommandError as e:
        raise CliError(str(e), USAGE) from None
    out = Path(args.output)
    if out.suffix.lower() != ".png":
        raise CliError(f"-o {args.output}: the image is a PNG: name it FILE.png", USAGE)
    robot_pose = None
    if args.map_dir is not None:
        folder = args.map_dir
    else:
        with connect(args) as robot:
            folder = Path(robot.call("/map_manager/get_map_folder", {}).data)
            loaded = robot.call("/map_manager/get_map_name", {}).data
            if loaded == args.name:
                robot_pose = _robot_pose(robot)
    grid, charging = _read_map(folder, args.name)
    image = draw(grid, charging, robot_pose)
    import io

    from gateway.supervisor import atomic_write

    buf = io.BytesIO()
    image.save(buf, format="PNG")
    atomic_write(out, buf.getvalue())
    what = ", the charging pose" if charging is not None else " (no charging pose saved)"
    print(f"{out}: map {args.name!r}, {grid.width} x {grid.height} cells{what}"
          + (", the robot" if robot_pose is not None else ""))  # fmt: skip
    return OK


def _robot_pose(robot: Any) -> tuple[float, float, float] | None:
    from backends.navstack.se2 import yaw_of_quaternion
    from gateway.client import GatewayError

    try:
        p = robot.next("/feedback/chassis_pose", timeout=2.0).pose
    except GatewayError:
        return None  # not localized: the map alone
    q = p.orientation
    return p.position.x, p.position.y, yaw_of_quaternion(q.x, q.y, q.z, q.w)


def _read_map(folder: Path, name: str) -> tuple[Any, Any]:
    from backends.navstack.charging_pose import ChargingPoses
    from backends.navstack.map_store import MapError, MapStore

    if not folder.is_dir():
        raise CliError(
            f"the map folder {folder} is not on this machine: run rgw map show where the "
            "gateway runs, or copy the maps and pass --map-dir",
            UNAVAILABLE,
        )
    store = MapStore(folder, tidy=False)
    try:
        grid = store.load(name)
    except MapError as e:
        names = ", ".join(store.names()) or "none"
        raise CliError(f"map {name!r}: {e} (maps in {folder}: {names})", UNAVAILABLE) from None
    return grid, ChargingPoses(folder).load(name, grid)


def draw(grid: Any, charging: Any, robot_pose: tuple[float, float, float] | None) -> Any:
    """The map as an RGB image, north (+y) up, with the charging pose (green arrow) and
    the robot (blue arrow)."""
    import numpy as np
    from PIL import Image, ImageDraw

    shade = np.full(grid.cells.shape, 205, np.uint8)
    shade[grid.cells == 0] = 254
    shade[grid.cells == 100] = 0
    img = Image.fromarray(np.flipud(shade), mode="L").convert("RGB")
    img = img.resize((grid.width * SCALE, grid.height * SCALE), Image.Resampling.NEAREST)
    pen = ImageDraw.Draw(img)

    def px(x: float, y: float) -> tuple[float, float]:
        ox, oy, _ = grid.origin
        col, row = (x - ox) / grid.resolution, grid.height - (y - oy) / grid.resolution
        return col * SCALE, row * SCALE

    def arrow(pose: tuple[float, float, float], colour: tuple[int, int, int]) -> None:
        x, y, yaw = pose
        r = 0.25  # m: about the base's half length
        tip = px(x + r * math.cos(yaw), y + r * math.sin(yaw))
        left = px(x + 0.6 * r * math.cos(yaw + 2.5), y + 0.6 * r * math.sin(yaw + 2.5))
        right = px(x + 0.6 * r * math.cos(yaw - 2.5), y + 0.6 * r * math.sin(yaw - 2.5))
        pen.polygon([tip, left, right], fill=colour, outline=(0, 0, 0))

    if charging is not None:
        arrow(charging.pose, (0, 170, 0))
    if robot_pose is not None:
        arrow(robot_pose, (0, 90, 255))
    return img

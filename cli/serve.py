"""``rgw serve``, ``rgw sim`` and ``rgw ros2-bridge``: the long-running processes."""

from __future__ import annotations

import argparse
import errno
import logging
import os
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from schemas.catalog import Profile

from .common import (
    DEFAULT_ENDPOINT,
    Subparsers,
    client_options,
    command,
    listen_of_file,
    locator,
    plain,
)
from .exitcodes import CANNOT_SERVE, FAILED, OK, USAGE, CliError

SERVE_EXAMPLES = f"""
rgw serve                       # the gateway on {DEFAULT_ENDPOINT}, no robot
rgw serve --backend mujoco --namespace r1 --names plain --listen tcp/127.0.0.1:7448
rgw serve --backend mujoco -o speed=2 -o end_effector=grippers   # the backend's options
rgw serve --backend list        # the installed backends and their options
ROS_DOMAIN_ID=61 rgw serve --backend ros2   # in front of the robot's own ROS 2 system
"""
SIM_EXAMPLES = f"""
rgw sim                         # the simulated robot on {DEFAULT_ENDPOINT}
rgw sim --speed 5 --names plain     # five times real time, the robot's own names
rgw sim --scene grasp --listen 127.0.0.1:7450   # a box by the right hand, another port
rgw sim --camera eyes=1280x720@30 --camera orbbec_front=@5   # camera sizes and rates
"""
BRIDGE_EXAMPLES = """
rgw ros2-bridge                 # the gateway on 127.0.0.1:7447, in ROS 2
ROS_DOMAIN_ID=7 rgw ros2-bridge --namespace r1 --connect tcp/127.0.0.1:7448
"""


def serve_options(s: argparse.ArgumentParser) -> None:
    s.add_argument(
        "--names",
        choices=("sim", "plain"),
        default=None,
        help="serve the sim twins of sections 1-3 (sim) or the plain names "
        "throughout (plain); default sim for a simulator, else plain",
    )
    s.add_argument("--namespace", default="", help="prefix of every key, e.g. r1")
    s.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="LOCATOR",
        help=f"where to listen, tcp/HOST:PORT or HOST:PORT (default {DEFAULT_ENDPOINT})",
    )
    s.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="LOCATOR",
        help="a router or peer to connect to",
    )
    s.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="a Zenoh configuration file (TLS, user/password, access control, listeners, "
        "mode): what it says wins unless a flag says otherwise",
    )
    s.add_argument(
        "--encoding",
        choices=("msgpack", "json"),
        default="msgpack",
        help="encoding of what the gateway publishes and replies by default",
    )
    s.add_argument(
        "--read-only",
        action="store_true",
        help="serve state, sensors and read-only services; refuse every command, "
        "changing service and goal with a clear reason (monitoring, demos)",
    )
    s.add_argument(
        "--state-dir",
        default=None,
        metavar="DIR",
        help="where the gateway keeps what survives a restart: start-up mode, maps "
        "(default: the user state directory, robot-gateway/BACKEND/NAMESPACE)",
    )


def register(sub: Subparsers) -> None:
    sv = command(sub, "serve", "run the gateway on a backend", SERVE_EXAMPLES)
    sv.add_argument(
        "--backend",
        default="none",
        metavar="NAME",
        help="what the gateway drives: none (default), mujoco, pinocchio (the 20 joints "
        "only), or any installed plug-in (docs/backends.md); list: show them and their options",
    )
    sv.add_argument(
        "--backend-config",
        default=None,
        metavar="FILE",
        help="the backend's options, a YAML mapping (see --backend list)",
    )
    sv.add_argument(
        "-o",
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one backend option, over --backend-config's (repeat for several)",
    )
    serve_options(sv)
    sv.set_defaults(func=cmd_serve)

    sim = command(sub, "sim", "run the gateway on the embedded MuJoCo simulation", SIM_EXAMPLES)
    serve_options(sim)
    sim.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per wall second (default 1; 0: as fast as possible)",
    )
    sim.add_argument(
        "--joint-rate",
        type=float,
        default=200.0,
        help="Hz of /feedback/joint (default 200, up to 1000)",
    )
    sim.add_argument(
        "--scene",
        choices=("room", "grasp", "obstacles"),  # backends.sim.world.SCENES
        default="room",
        help="the world: room (default), grasp (a box by the right hand), or obstacles "
        "(the room with boxes the reference map does not have)",
    )
    sim.add_argument(
        "--end-effector",
        default="hands",
        metavar="TOOLS",
        help="hands (default), grippers, or per arm: left=hand,right=gripper",
    )
    sim.add_argument(
        "--map-dir",
        default=None,
        metavar="DIR",
        help="the map folder (default STATE_DIR/maps)",
    )
    sim.add_argument(
        "--state-rate",
        type=float,
        default=50.0,
        help="Hz of /feedback/robot_server_state (default 50)",
    )
    sim.add_argument(
        "--viewer",
        action="store_true",
        help="open MuJoCo's viewer on the simulation (needs a display; off by default)",
    )
    sim.add_argument(
        "--camera",
        action="append",
        default=[],
        metavar="NAME=WxH@HZ",
        help="a camera's size and rate (default 640x480@15); NAME is left_eye, right_eye, "
        "eyes, orbbec_front, orbbec_rear, camera_l, camera_r or all; resize=WxH sets the "
        "*_resize topics (default half the eyes'); repeat for several",
    )
    sim.add_argument(
        "--no-cameras",
        action="store_true",
        help="no camera topics and no renderer process",
    )
    sim.set_defaults(func=cmd_serve)

    rb = command(
        sub,
        "ros2-bridge",
        "serve the gateway's endpoints on ROS 2 (needs the ros2 extra)",
        BRIDGE_EXAMPLES,
    )
    client_options(rb)
    rb.add_argument(
        "--no-stop-on-loss",
        dest="stop_on_loss",
        action="store_false",
        help="no dead-man token: the robot goes on with what this bridge carried if it dies "
        "(by default it stops, docs/wire.md 'Dead-man')",
    )
    rb.set_defaults(func=cmd_ros2_bridge)


def check_listen(locs: list[str]) -> None:
    """CANNOT_SERVE, in one line, when a TCP port to listen on is taken."""
    for loc in locs:
        proto, _, addr = loc.partition("/")
        if proto != "tcp":
            continue
        host, _, port_text = addr.split("#", 1)[0].split("?", 1)[0].rpartition(":")
        if not port_text.isdigit():
            raise CliError(f"--listen {loc}: the port must be a number", CANNOT_SERVE)
        port = int(port_text)
        if port == 0:
            continue
        host = host.strip("[]")
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((host, port))
            except OSError as e:
                if e.errno == errno.EADDRINUSE:
                    raise CliError(
                        f"cannot listen on {loc}: port {port} is already in use (another "
                        f"`rgw sim`?); stop it or pick another port: --listen "
                        f"tcp/{host}:{port + 1}",
                        CANNOT_SERVE,
                    ) from None
                raise CliError(f"cannot listen on {loc}: {e.strerror or e}", CANNOT_SERVE) from None


def import_mujoco() -> None:
    """Import MuJoCo, which loads the OpenGL platform ``MUJOCO_GL`` names as it does: an
    unknown or missing one fails there, with a traceback from deep inside PyOpenGL."""
    gl = os.environ.get("MUJOCO_GL")
    try:
        import mujoco  # noqa: F401
    except Exception as e:
        if gl is None:
            raise
        raise CliError(
            f"MuJoCo cannot load the OpenGL platform MUJOCO_GL={gl} ({type(e).__name__}: {e}); "
            "set MUJOCO_GL=egl (headless; Debian: libegl1 libgl1-mesa-dri) or unset it",
            CANNOT_SERVE,
        ) from None


def wait_for_cameras(backend: Any, stop: threading.Event) -> str | None:
    """Wait for the simulated cameras' renderer (None: no cameras, or ``stop`` came
    first); CANNOT_SERVE, with the cause and the way out, when it cannot start (no
    OpenGL, say): a robot developer who did not ask for ``--no-cameras`` expects
    cameras, not silent topics. A slow start is not a failure: it waits as long as the
    renderer lives (it answers, or ends, at start)."""
    cameras = getattr(backend, "cameras", None)
    if cameras is None:
        return None
    t0 = time.monotonic()
    warned = False
    while not cameras.ready.wait(0.1):
        if stop.is_set():
            return None
        if not warned and time.monotonic() - t0 > 60.0:
            print("rgw sim: the cameras' renderer has not answered in 60 s; waiting", flush=True)
            warned = True
    if cameras.error is not None:
        raise CliError(
            f"the cameras cannot start: {cameras.error}; or run without them: rgw sim --no-cameras",
            CANNOT_SERVE,
        )
    return str(cameras.describe())


def state_dir(args: argparse.Namespace, backend: str) -> Path:
    """``--state-dir``, or one per backend and namespace under the platform's user state
    directory (platformdirs), so the sim, the robot and a fleet's gateways never share."""
    if args.state_dir:
        return Path(args.state_dir).absolute()
    import platformdirs

    ns = args.namespace.strip("/").replace("/", "_") or "default"
    return Path(platformdirs.user_state_dir("robot-gateway")) / backend / ns


def backend_plugin(name: str) -> Any:
    """The installed backend plug-in ``name`` (USAGE if none; CANNOT_SERVE if broken)."""
    from backends.plugins import BUILTIN
    from gateway.plugins import PluginError, UnknownBackend, load

    try:
        return load(name, BUILTIN)
    except UnknownBackend as e:
        raise CliError(f"{e}; rgw serve --backend list shows them", USAGE) from None
    except PluginError as e:
        raise CliError(str(e), CANNOT_SERVE) from None


def list_backends() -> int:
    """``rgw serve --backend list``: each installed backend, its summary and options."""
    from backends.plugins import BUILTIN
    from gateway.plugins import PluginError, load, names

    for name in names(BUILTIN):
        try:
            plugin = load(name, BUILTIN)
        except PluginError as e:
            print(f"{name}: cannot be used: {e}")
            continue
        missing = plugin.missing()
        note = f" (needs robot-gateway[{plugin.extra}])" if missing and plugin.extra else ""
        note = note or (f" (missing: {', '.join(missing)})" if missing else "")
        print(f"{name}: {plugin.summary}{note}")
        for opt, type_, default in plugin.describe():
            print(f"  -o {opt}=...  {type_}" + (f", default {default}" if default else ""))
    return OK


def checked_backend(args: argparse.Namespace) -> tuple[Any, Any]:
    """The plug-in ``--backend`` names and its checked options, or the refusal: a bad
    option (USAGE, naming it and its rule), a missing extra (8, naming it)."""
    from gateway.plugins import OptionError, read_config

    from .extras import MISSING_EXTRA, install_line

    plugin = backend_plugin(args.backend)
    try:
        given = read_config(Path(args.backend_config)) if args.backend_config else None
        options = plugin.configure(given, args.option)
    except OptionError as e:
        raise CliError(f"--backend {args.backend}: {e}", USAGE) from None
    missing = plugin.missing()
    if missing:
        why = (
            install_line(plugin.extra, missing[0])
            if plugin.extra
            else f"{', '.join(missing)} not installed"
        )
        raise CliError(f"--backend {args.backend}: {why}", MISSING_EXTRA)
    if "mujoco" in plugin.requires:
        import_mujoco()
    return plugin, options


def cmd_serve(args: argparse.Namespace) -> int:
    from .shutdown import Shutdown

    # first, so that a signal at any moment of the start-up stops it (cli/shutdown.py)
    shutdown = Shutdown(f"rgw {args.command}").install()
    code = serve(args, shutdown.stop)
    if shutdown.stop.is_set():
        shutdown.finish()  # closed: the children and the exit within the grace
    return code


def serve(args: argparse.Namespace, stop: threading.Event) -> int:
    """``rgw sim`` / ``rgw serve`` until ``stop`` is set; the gateway is closed on return."""
    plugin: Any = None
    if args.command == "sim":
        from .extras import require

        require("sim")
        import_mujoco()
    elif args.backend == "list":
        return list_backends()
    else:
        plugin, options = checked_backend(args)
    try:
        # A flag wins over the --zenoh-config file, which wins over the default.
        given = [locator(x) for x in args.listen] if args.listen else None
        connect = [locator(x) for x in args.connect] or None
    except CliError as e:
        raise CliError(f"--listen/--connect: {e.message}", CANNOT_SERVE) from None
    listen = given or listen_of_file(args.zenoh_config)
    check_listen(listen)
    if args.command == "sim" and args.viewer:
        from backends.sim.viewer import no_display

        why = no_display()
        if why:
            raise CliError(
                f"--viewer needs a display: {why}; without one, watch the robot in "
                "Foxglove with `rgw view`",
                CANNOT_SERVE,
            )
    if args.command == "sim":
        from backends.sim import SimBackend
        from gateway.robot.cameras import parse_overrides

        try:
            rig = None if args.no_cameras else parse_overrides(args.camera)
            backend: Any = SimBackend(
                speed=args.speed,
                joint_rate=args.joint_rate,
                state_rate=args.state_rate,
                scene=args.scene,
                end_effector=args.end_effector,
                map_dir=Path(args.map_dir).absolute() if args.map_dir else None,
                cameras=rig,
            )
        except ValueError as e:
            raise CliError(str(e), USAGE) from None
    else:
        try:
            backend = plugin.build(options)
        except ValueError as e:
            raise CliError(f"--backend {args.backend}: {e}", USAGE) from None
        except RuntimeError as e:  # what it faces is not there (ros2: no ROS graph)
            raise CliError(f"--backend {args.backend}: {e}", CANNOT_SERVE) from None
    names: Profile = args.names or ("sim" if backend.clock == "sim" else "plain")
    import zenoh

    from gateway import children
    from gateway.server import Gateway
    from gateway.transport.config import ConfigFileError

    try:
        gw = Gateway(
            backend,
            names=names,
            namespace=args.namespace,
            listen=given,
            connect=connect,
            config_file=args.zenoh_config,
            output_format=args.encoding,
            state_dir=state_dir(args, backend.name),
            read_only=args.read_only,
        )
    except children.Stopped:  # a signal during the start-up; what started is closed
        return OK
    except ConfigFileError as e:
        raise CliError(f"--zenoh-config: {e}", CANNOT_SERVE) from None
    except zenoh.ZError as e:
        raise CliError(f"cannot serve on {', '.join(listen)}: {plain(e)}", CANNOT_SERVE) from None
    except Exception as e:  # a part that did not start (the estimators' process, say)
        raise CliError(f"rgw {args.command}: the gateway did not start: {e}", FAILED) from None
    if stop.is_set():  # a signal during the start-up
        gw.close()
        return OK
    try:
        cameras = wait_for_cameras(backend, stop)
    except CliError:
        gw.close()
        raise
    if stop.is_set():  # a signal while the cameras started
        gw.close()
        return OK
    viewer = None
    if getattr(args, "viewer", False):
        from backends.sim.viewer import Viewer

        try:
            viewer = Viewer(backend)
        except Exception as e:  # no OpenGL, a display that refuses the window
            gw.close()
            raise CliError(f"--viewer: MuJoCo's viewer did not open: {e}", CANNOT_SERVE) from None
    print(
        f"robot-gateway: backend {backend.name}, names {names}, listening on "
        f"{', '.join(listen) or 'nothing (it connects out)'}"
        + (f", namespace {args.namespace}" if args.namespace else "")
        + (", read-only" if args.read_only else "")
        + f", state in {gw.state_dir}",
        flush=True,
    )
    if cameras is not None:
        print(f"robot-gateway: cameras: {cameras}", flush=True)
    try:
        stop.wait()
    finally:
        if viewer is not None:
            viewer.close()
        gw.close()
    return OK


def refuse_loop(locs: list[str], namespace: str, timeout: float) -> None:
    """USAGE when the gateway at ``locs`` is itself a node of this ROS graph (``rgw serve
    --backend ros2`` on this domain and namespace): bridging it back would feed the
    robot's own topics and commands round in a loop."""
    from gateway.client import connect

    with connect(locs, namespace=namespace, timeout=timeout) as robot:
        info = robot.info
    domain = int(os.environ.get("ROS_DOMAIN_ID") or 0)
    ros_ns = f"/{namespace}" if namespace else ""
    if info.ros_domain_id == domain and info.ros_namespace == ros_ns:
        raise CliError(
            f"rgw ros2-bridge: the gateway at {', '.join(locs)} is in front of this ROS 2 "
            f"graph itself (backend {info.backend}, ROS domain {domain}"
            + (f", namespace {ros_ns}" if ros_ns else "")
            + "): bridging it back would loop every topic and command; use another "
            "ROS_DOMAIN_ID or --namespace",
            USAGE,
        )


def cmd_ros2_bridge(args: argparse.Namespace) -> int:
    from .common import locators, probe, timeout_of
    from .extras import require

    require("ros2")
    from gateway.ros2.bridge import Bridge

    locs = locators(args)
    probe(locs, timeout_of(args))
    refuse_loop(locs, args.namespace, timeout_of(args))
    bridge = Bridge(
        locs, namespace=args.namespace, timeout=timeout_of(args), stop_on_loss=args.stop_on_loss
    )
    stop = threading.Event()
    got: list[str] = []

    def on_signal(signum: int, _frame: object) -> None:
        got.append(signal.Signals(signum).name)
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    print(
        f"robot-gateway ROS 2 bridge: {len(bridge.served)} endpoints bridged, "
        f"{len(bridge.skipped)} not (interface packages not built)",
        flush=True,
    )
    for name, why in sorted(bridge.skipped.items()):
        print(f"  not bridged: {name}: {why}", flush=True)
    # the bridge's log has said what is best effort and whether the dead-man is on
    thread = bridge.start()
    try:
        stop.wait()
    finally:
        # every goal the bridge carries ends first (the robot stops, each ROS client
        # gets its result), within a second
        bridge.close(f"the bridge is shutting down ({got[0] if got else 'closed'})")
        thread.join(timeout=2)
        if thread.is_alive():
            logging.getLogger("robot_gateway.ros2").warning(
                "the ROS spin thread did not end within 2 s; exiting anyway"
            )
    leave_now(OK)
    return OK  # not reached


def leave_now(code: int) -> None:
    """Exit with ``code`` now that the bridge is closed (its ROS node destroyed, its
    Zenoh session closed, every ROS client answered): the interpreter's own exit then
    took seconds more (zenoh-python's callback threads, ``pyo3-closure``, are not
    daemons, and native destructors ran), past the 2 s a supervisor may give it."""
    logging.getLogger("robot_gateway.ros2").info("closed: exiting %d", code)
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)

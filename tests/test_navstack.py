"""The navigation stack's parts on a synthetic world (no MuJoCo): the map folder, the
occupancy grid, scan matching, SLAM with loop closures and the particle filter."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from backends.navstack.distance_field import DistanceField
from backends.navstack.engine import Engine
from backends.navstack.map_store import FREE, OCCUPIED, UNKNOWN, GridMap, MapError, MapStore
from backends.navstack.odometry import FusedOdometry
from backends.navstack.particle_filter import ParticleFilter
from backends.navstack.scan_matcher import ScanMatcher
from backends.navstack.se2 import compose, inverse, relative, transform, wrap
from backends.navstack.slam import Slam
from schemas import CommandError
from tests.navstack_world import DriftingOdometry, loop_path, reference_map, scan_at, surface_points

FRAMES = ("laser_forward_link", "laser_back_link")


def small_map() -> GridMap:
    cells = np.full((30, 40), UNKNOWN, np.int8)
    cells[5:25, 5:35] = FREE
    cells[5, 5:35] = OCCUPIED
    return GridMap(cells, 0.05, (-1.0, -0.75, 0.0))


# --- the map folder ---------------------------------------------------------------------


def test_map_round_trip_in_map_server_format(tmp_path: Path) -> None:
    store = MapStore(tmp_path)
    grid = small_map()
    store.save("lab_1", grid)
    assert store.names() == ["lab_1"]
    meta = (tmp_path / "lab_1.yaml").read_text()
    for line in ("image: lab_1.pgm", "mode: trinary", "resolution: 0.05", "negate: 0"):
        assert line in meta
    assert "origin: [-1.0, -0.75, 0.0]" in meta
    assert (tmp_path / "lab_1.pgm").read_bytes().startswith(b"P5")
    back = store.load("lab_1")
    assert back.resolution == 0.05 and back.origin == grid.origin
    np.testing.assert_array_equal(back.cells, grid.cells)
    # the image's top row is the map's last row (map_server's convention)
    data = (tmp_path / "lab_1.pgm").read_bytes()
    assert data[-40:] == bytes([205] * 40)


def test_only_complete_maps_are_listed(tmp_path: Path) -> None:
    store = MapStore(tmp_path)
    store.save("good", small_map())
    (tmp_path / "orphan.pgm").write_bytes(small_map().to_pgm())  # a save killed midway
    (tmp_path / "noimage.yaml").write_text(small_map().yaml_text("noimage.pgm"))
    (tmp_path / "short.yaml").write_text(small_map().yaml_text("short.pgm"))
    (tmp_path / "short.pgm").write_bytes(small_map().to_pgm()[:-10])
    (tmp_path / "bad.yaml").write_text(": : not yaml [")
    (tmp_path / "escape.yaml").write_text(small_map().yaml_text("../good.pgm"))
    assert store.names() == ["good"]
    with pytest.raises(MapError, match="incomplete"):
        store.load("short")
    with pytest.raises(MapError, match="outside the map folder"):
        store.load("escape")
    store.save("orphan", small_map())  # a leftover image does not block its name
    assert store.names() == ["good", "orphan"]


@pytest.mark.parametrize("name", ["", "../x", "a/b", "a.b", "x" * 65, "é"])
def test_names_cannot_escape_the_folder(tmp_path: Path, name: str) -> None:
    store = MapStore(tmp_path)
    with pytest.raises(CommandError, match="map_name"):
        store.save(name, small_map())
    assert list(tmp_path.iterdir()) == []


def test_save_never_replaces_and_remove_is_the_only_delete(tmp_path: Path) -> None:
    store = MapStore(tmp_path)
    store.save("a", small_map())
    before = (tmp_path / "a.pgm").read_bytes()
    other = small_map()
    other.cells[:] = FREE
    with pytest.raises(MapError, match="exists already"):
        store.save("a", other)
    assert (tmp_path / "a.pgm").read_bytes() == before
    with pytest.raises(MapError, match="no map named 'b'"):
        store.remove("b")
    store.save("b", other)
    store.remove("a")
    assert store.names() == ["b"]
    assert not (tmp_path / "a.pgm").exists()


def test_a_save_interrupted_before_the_yaml_lists_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = MapStore(tmp_path)

    def crash(*_: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "link", crash)
    with pytest.raises(KeyboardInterrupt):
        store.save("half", small_map())
    monkeypatch.undo()
    assert store.names() == []
    store.save("half", small_map())
    assert store.names() == ["half"]


@pytest.mark.slow
def test_kill_9_in_the_middle_of_saves_leaves_whole_maps_or_none(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {str(Path.cwd())!r})
        from backends.navstack.map_store import GridMap, MapStore
        store = MapStore(sys.argv[1])
        cells = (np.arange(1500 * 1500).reshape(1500, 1500) % 3 - 1).astype(np.int8) * 100
        cells[cells == -100] = -1
        print("ready", flush=True)
        for i in range(10000):
            store.save(f"m{{i}}", GridMap(cells, 0.05))
    """)
    env = {**os.environ, "PYTHONPATH": str(Path.cwd())}
    for delay in (0.05, 0.2):
        folder = tmp_path / f"run{delay}"
        p = subprocess.Popen(
            [sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, env=env
        )
        assert p.stdout is not None and p.stdout.readline().startswith(b"ready")
        time.sleep(delay)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        p.stdout.close()
        store = MapStore(folder)
        names = store.names()
        for n in names:
            g = store.load(n)
            assert g.cells.shape == (1500, 1500)
            assert (g.cells[0, :6] == np.array([-1, 0, 100, -1, 0, 100])).all()
        leftovers = {f.name for f in folder.iterdir()} - {
            f"{n}.{e}" for n in names for e in ("yaml", "pgm")
        }
        assert all(f.endswith(".pgm") for f in leftovers), leftovers  # no YAML without its map


def test_grid_map_checks_its_arguments() -> None:
    with pytest.raises(ValueError, match="resolution"):
        GridMap(np.zeros((2, 2), np.int8), 0.0)
    with pytest.raises(ValueError, match="yaw"):
        GridMap(np.zeros((2, 2), np.int8), 0.05, (0.0, 0.0, 0.1))


# --- scan matching ----------------------------------------------------------------------


def test_scan_matcher_recovers_the_pose() -> None:
    ref = reference_map()
    field = DistanceField(ref.cells == OCCUPIED, ref.resolution, ref.origin[:2], 0.5)
    true = (0.3, -0.4, 0.5)
    scan = scan_at(true, "laser_forward_link")
    m = ScanMatcher().match(field, scan.points, (0.45, -0.28, 0.6))
    assert math.dist(m.pose[:2], true[:2]) < 0.025
    assert abs(wrap(m.pose[2] - true[2])) < math.radians(0.5)
    assert m.score > 0.9


def test_distance_field_gradient_matches_finite_differences() -> None:
    ref = reference_map()
    field = DistanceField(ref.cells == OCCUPIED, ref.resolution, ref.origin[:2], 1.0)
    pts = np.array([[0.3, 0.2], [2.0, -1.1], [-1.7, 2.2]])
    _, g = field.lookup(pts, gradient=True)
    assert g is not None
    h = 1e-4
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        num = (field.lookup(pts + e)[0] - field.lookup(pts - e)[0]) / (2 * h)
        np.testing.assert_allclose(g[:, k], num, atol=0.05)


# --- SLAM -------------------------------------------------------------------------------


@pytest.mark.slow
def test_slam_maps_both_rooms_and_closes_the_loop() -> None:
    path = loop_path(0.05)
    odo = DriftingOdometry(path[0])
    slam = Slam()
    rng = np.random.default_rng(1)
    errors = []
    for i, p in enumerate(path):
        est = slam.add(scan_at(p, FRAMES[i % 2], rng=rng), odo.move_to(p))
        errors.append(math.dist(compose(path[0], est)[:2], p[:2]))
    assert slam.stats.loops >= 1
    assert math.dist(odo.odom[:2], relative(path[0], path[-1])[:2]) > 0.1  # odometry drifted
    assert max(errors) < 0.1 and errors[-1] < 0.05
    # the map's frame is the start pose: bring its walls into the world
    walls = transform(path[0], slam.occupied_points())
    ref = reference_map()
    to_ref = DistanceField(ref.cells == OCCUPIED, ref.resolution, ref.origin[:2], 1.0)
    d = to_ref.nearest(walls)
    assert np.mean(d <= 0.05) > 0.97, "walls within 5 cm of the reference (no doubled walls)"
    # and the reference's walls are found: most wall cells have a mapped wall within 5 cm
    grid = slam.to_map()
    back = DistanceField(grid.cells == OCCUPIED, grid.resolution, grid.origin[:2], 1.0)
    seen = back.nearest(transform(inverse(path[0]), surface_points(ref)))
    assert np.mean(seen <= 0.05) > 0.85


# --- localization -----------------------------------------------------------------------


@pytest.mark.slow
def test_particle_filter_converges_from_a_wrong_guess_and_tracks() -> None:
    ref = reference_map()
    pf = ParticleFilter(ref, seed=1)
    path = loop_path(0.025)[:360]  # 0.5 m/s at 20 scans/s: 18 s of driving
    odo = DriftingOdometry(path[0])
    start = path[0]
    guess = (start[0] + 0.4, start[1] - 0.3, start[2] + math.radians(20))  # 0.5 m, 20 deg off
    pf.initialize(guess, np.diag([0.3**2, 0.3**2, 0.35**2]))
    rng = np.random.default_rng(2)
    err = []
    for i, p in enumerate(path):
        pf.predict(odo.move_to(p))
        pf.update(scan_at(p, FRAMES[i % 2], rng=rng).points)
        est, _ = pf.estimate()
        err.append((math.dist(est[:2], p[:2]), abs(wrap(est[2] - p[2]))))
    e = np.array(err)
    after = e[60:]  # after 3 s of driving
    assert np.sqrt(np.mean(after[:, 0] ** 2)) <= 0.05
    assert np.degrees(np.sqrt(np.mean(after[:, 1] ** 2))) <= 2.0
    assert len(pf.particles) < 3000  # KLD shrank the set once converged


def test_fused_odometry_takes_the_heading_from_the_gyro() -> None:
    odo = FusedOdometry()
    wheel_yaw, t = 0.0, 0.0
    for _ in range(100):  # turning at 0.5 rad/s; the wheels say 0.55
        for k in range(2):
            odo.gyro(t + 0.01 * k, 0.5)
        odo.wheel(t, (0.0, 0.0, wheel_yaw))
        t += 0.02
        wheel_yaw = wrap(wheel_yaw + 0.55 * 0.02)
    assert abs(odo.pose[2] - 0.5 * (t - 0.04)) < 0.02


def test_engine_reports_the_map_to_odom_transform() -> None:
    eng = Engine()
    eng.on_odom(0.0, (1.0, 2.0, 0.3))
    true = (0.5, 0.2, 0.1)
    eng.localize(reference_map(), true, np.diag([0.01, 0.01, 0.01]))
    for i in range(20):
        eng.on_odom(0.05 * (i + 1), (1.0 + 0.01 * (i + 1), 2.0, 0.3))
        est = eng.on_scan(
            scan_at(compose(true, (0.01 * (i + 1), 0, 0)), FRAMES[i % 2], 0.05 * (i + 1))
        )
    assert est is not None
    odom = eng.odom.wheel_at(est.stamp)  # map_odom is relative to /feedback/odom's frame
    assert odom is not None
    np.testing.assert_allclose(compose(est.map_odom, odom), est.pose, atol=1e-9)
    assert math.dist(est.pose[:2], compose(true, (0.2, 0, 0))[:2]) < 0.05

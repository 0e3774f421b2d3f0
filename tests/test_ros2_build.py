"""``rgw ros2-interfaces``: the toolchain check, the wheels' Export.cmake fix, the hashes.

The build itself runs once per test run in the ``ros2_interfaces`` fixture (conftest) and
is exercised by every ROS 2 test that uses the robot's own types.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from gateway.ros2 import build

pytest.importorskip("numpy")

EXPORT = """set_target_properties(pkg::pkg__rosidl_generator_py PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "{dirs}"
)
"""


def test_export_include_dirs_that_do_not_exist_are_pointed_here(tmp_path: Path) -> None:
    py_inc, np_inc = build.python_includes()
    gone = "/opt/python/cp311-cp311/include/python3.11"
    gone_np = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
    f = tmp_path / "share" / "pkg" / "cmake" / "export_pkg__rosidl_generator_pyExport.cmake"
    f.parent.mkdir(parents=True)
    f.write_text(EXPORT.format(dirs=f"{gone};{gone_np};{tmp_path}"))
    ok = tmp_path / "share" / "ok" / "cmake" / "export_okExport.cmake"
    ok.parent.mkdir(parents=True)
    ok.write_text(EXPORT.format(dirs=str(tmp_path)))
    assert build.patch_exports(tmp_path) == [f]
    assert f'"{py_inc};{np_inc};{tmp_path}"' in f.read_text()
    assert build.patch_exports(tmp_path) == []  # idempotent
    assert ok.read_text() == EXPORT.format(dirs=str(tmp_path))  # what exists is left alone


def test_missing_tools_are_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no cmake, no compiler
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv("CXX", raising=False)
    with pytest.raises(build.BuildError) as e:
        build.check_toolchain(tmp_path)  # an empty prefix: no wheels either
    msg = str(e.value)
    assert "cmake (Debian/Ubuntu: apt-get install cmake" in msg
    assert "a C and C++ compiler" in msg
    assert "ros-kilted-rosidl-default-generators" in msg and '".[ros2]"' in msg


def test_the_cli_says_what_is_missing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cli.main import main

    assert main(["ros2-interfaces", "install", "--prefix", str(tmp_path)]) == 1
    assert "missing the packages" in capsys.readouterr().err
    assert not (tmp_path / "lib").exists()  # nothing was built


def test_status_of_an_empty_prefix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert set(build.status(tmp_path).values()) == {"missing"}


def test_a_standard_package_the_installed_ros_has_is_not_built(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """tf2_msgs from a ROS installation (another prefix) or a wheel (no stamp) is used as
    it is; only the one this command built is rebuilt when stale."""
    ros = tmp_path / "opt" / "ros"
    (ros / "share" / "tf2_msgs").mkdir(parents=True)
    (ros / "share" / "tf2_msgs" / "package.xml").write_text("<package/>")
    venv = tmp_path / "venv"
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(ros))
    assert build.status(venv)["tf2_msgs"] == "provided"
    assert build.status(venv)["robot_interfaces"] == "missing"
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert build.status(venv)["tf2_msgs"] == "missing"
    (venv / "share" / "tf2_msgs").mkdir(parents=True)
    (venv / "share" / "tf2_msgs" / "package.xml").write_text("<package/>")
    assert build.status(venv)["tf2_msgs"] == "provided"  # a wheel's
    (venv / "share" / "tf2_msgs" / build.STAMP).write_text("0" * 64)
    assert build.status(venv)["tf2_msgs"] == "missing"  # ours, but its module is gone


def test_installed_packages_are_current(ros2_interfaces: Path) -> None:
    state = build.status(ros2_interfaces)
    assert set(state.values()) <= {"current", "provided"}
    assert {state[p] for p in ("robot_interfaces", "nav_interfaces", "supervisor_interfaces")} == {
        "current"
    }
    assert "tf2_msgs" in state  # built where the installed ROS lacks it
    assert ros2_interfaces == Path(sys.prefix).resolve()
    build.verify(ros2_interfaces)  # every type imports in a fresh interpreter


def test_a_cached_build_unpacks_into_another_prefix(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What CMake installed into one prefix, kept in the cache, lays into another: the
    files that name the old prefix name the new one, the rest (the libraries) are the
    same bytes; an archive naming a path outside the prefix is not trusted."""
    monkeypatch.setenv("RGW_ROS2_CACHE", str(tmp_path / "cache"))
    old, new = tmp_path / "old", tmp_path / "new"
    export = old / "share" / "pkg" / "cmake" / "pkgExport.cmake"
    lib = old / "lib" / "libpkg.so"
    for f, data in (
        (export, f'set(_IMPORT_PREFIX "{old}")\n'.encode()),
        (lib, b"\x7fELF\0\0" + str(old).encode()),  # binary: left as it is
    ):
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(data)
    build._store("pkg", "ab" * 32, old.resolve(), [export.resolve(), lib.resolve()])
    archive = build.cached("pkg", "ab" * 32)
    assert archive is not None
    assert build.cached("pkg", "cd" * 32) is None  # other sources: another key
    assert build._unpack(archive, new.resolve())
    assert (new / "share/pkg/cmake/pkgExport.cmake").read_text() == (
        f'set(_IMPORT_PREFIX "{new.resolve()}")\n'
    )
    assert (new / "lib/libpkg.so").read_bytes() == lib.read_bytes()

    import tarfile

    evil = tmp_path / "evil.tar"
    with tarfile.open(evil, "w") as tar:
        tar.add(export, arcname=build._PREFIX_FILE)
        tar.add(lib, arcname="../outside.so")
    assert not build._unpack(evil, (tmp_path / "third").resolve())
    assert not (tmp_path / "outside.so").exists()


def test_the_cache_can_be_turned_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RGW_ROS2_CACHE", "off")
    assert build.cache_dir() is None and build.cached("pkg", "ab" * 32) is None


def test_the_cache_keeps_the_last_used_builds_of_a_package(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each source change stored a new archive and none was ever removed (six of 2-6 MB
    after one day of branches); a store keeps the ``KEEP`` most recently used of that
    package, an unpack counting as a use, and leaves the other packages alone."""
    import os

    monkeypatch.setenv("RGW_ROS2_CACHE", str(tmp_path / "cache"))
    prefix = tmp_path / "prefix"
    f = prefix / "share" / "pkg" / "a.txt"
    f.parent.mkdir(parents=True)
    f.write_text("x")
    digests = [f"{i:02x}" * 32 for i in range(build.KEEP + 2)]
    build._store("other", "ee" * 32, prefix.resolve(), [f.resolve()])
    for age, d in enumerate(digests):
        build._store("pkg", d, prefix.resolve(), [f.resolve()])
        archive = build.cached("pkg", d)
        assert archive is not None
        t = 1_000_000 + 1000 * age
        os.utime(archive, (t, t))  # stored in this order, 1000 s apart
        if d == digests[0]:
            assert build._unpack(archive, (tmp_path / "elsewhere").resolve())  # used: newest
    kept = {d for d in digests if build.cached("pkg", d) is not None}
    # the first, unpacked after its store, counts as used now: the second and third go
    assert kept == {digests[0], *digests[3:]}
    assert build.cached("other", "ee" * 32) is not None
    with pytest.raises(ValueError, match="keep must be >= 1"):
        build.prune(tmp_path / "cache", "pkg", keep=0)

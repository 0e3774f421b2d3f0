"""Build the robot's ROS 2 interface packages into a Python environment, from pip alone.

    rgw ros2-interfaces install      # checks, patches, generates, builds, installs, verifies
    rgw ros2-interfaces status       # what is installed, and whether it is current

``robot_interfaces``, ``nav_interfaces`` and ``supervisor_interfaces`` are generated from
the schemas (:mod:`gateway.ros2.idl`) and built with plain CMake against the
``ros-kilted-*`` wheels (the ``ros2`` extra), then installed into the environment's
prefix (``sys.prefix``), where rclpy's wheels look for interface packages: they import
there with no extra variables. No colcon and no system ROS are needed; with a ROS
installation, ``colcon build`` on ``ros2/`` does the same.

Two things the wheels need that a ROS installation has:

* ``AMENT_PREFIX_PATH`` and ``CMAKE_PREFIX_PATH`` pointing at the prefix while CMake
  configures (set here for the build only);
* the wheels' ``share/**/*Export.cmake`` files name the Python and numpy include
  directories of the machine that built the wheels (``/opt/python/cp311-cp311/...``);
  where such a directory does not exist it is replaced by this interpreter's own
  (``sysconfig``'s include directory, ``numpy.get_include()``). The edit is idempotent and
  touches only directories that do not exist, so nothing that worked can break.

Where the installed ROS lacks a standard package the gateway's topics need
(``tf2_msgs``, for ``/tf`` and ``/tf_static``: no wheel provides it), ``install`` builds it
the same way, under its standard name and layout (:data:`idl.STANDARD_PACKAGES`). A
package found in the prefix without this command's stamp, or in another prefix of
``AMENT_PREFIX_PATH`` (a ROS installation), is ``provided`` and left alone.

Each package installed carries the hash of its generated sources
(``share/<package>/robot_gateway.sha256``); ``install`` skips a package whose hash
matches, so running it again is cheap. A lock file keeps two builds into the same prefix
from overlapping.

A build is kept in a cache outside the environment (``platformdirs``' user cache,
``robot-gateway/ros2-interfaces``; ``$RGW_ROS2_CACHE`` names another folder, ``off``
none): an archive of what CMake installed, keyed by the package's source hash and by the
Python, machine and ROS wheels it was built against. A new environment with the same key
(a fresh clone's venv, a CI run) unpacks it instead of compiling, rewriting the old
prefix in the few text files that name it (CMake exports, ``local_setup.*``: the
libraries carry no paths); the verification below runs either way, and an unpacked
package that fails it is built afresh. A machine without the cache still builds.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib.util
import io
import os
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from . import idl

#: What CMake needs from pip, beyond the runtime wheels: (what to look for, what provides it).
BUILD_WHEELS: Final = (
    ("share/ament_cmake/cmake", "ros-kilted-ament-cmake"),
    ("share/ament_cmake_ros/cmake", "ros-kilted-ament-cmake-ros"),
    ("share/rosidl_default_generators/cmake", "ros-kilted-rosidl-default-generators"),
    ("share/rosidl_core_generators/cmake", "ros-kilted-rosidl-core-generators"),
    ("share/action_msgs/cmake", "ros-kilted-action-msgs"),
    ("share/geometry_msgs/cmake", "ros-kilted-geometry-msgs"),
    ("share/nav_msgs/cmake", "ros-kilted-nav-msgs"),
)
BUILD_MODULES: Final = (("catkin_pkg", "catkin_pkg"), ("ament_package", "ros-kilted-ament-package"))
STAMP: Final = "robot_gateway.sha256"
_INCLUDES: Final = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES ")([^"]*)(")')


class BuildError(RuntimeError):
    """The toolchain is incomplete, or a step of the build failed (the message says which)."""


@dataclass(frozen=True)
class Toolchain:
    cmake: str
    cc: str
    cxx: str


def check_toolchain(prefix: Path) -> Toolchain:
    """The tools of the build, or a :class:`BuildError` naming everything that is missing."""
    missing: list[str] = []
    cmake = shutil.which("cmake") or ""
    if not cmake:
        missing.append("cmake (Debian/Ubuntu: apt-get install cmake; or pip install cmake)")
    cc = os.environ.get("CC") or next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), "")
    cxx = os.environ.get("CXX") or next(
        (c for c in ("c++", "g++", "clang++") if shutil.which(c)), ""
    )
    if not cc or not cxx:
        missing.append("a C and C++ compiler (Debian/Ubuntu: apt-get install g++)")
    wheels = [w for path, w in BUILD_WHEELS if not (prefix / path).is_dir()]
    wheels += [w for mod, w in BUILD_MODULES if importlib.util.find_spec(mod) is None]
    if wheels:
        missing.append(
            f'the packages {", ".join(wheels)} in {prefix} (pip install -e ".[ros2]" installs them)'
        )
    if importlib.util.find_spec("numpy") is None:
        missing.append("numpy")
    if missing:
        raise BuildError("cannot build the ROS 2 interface packages: missing " + "; ".join(missing))
    return Toolchain(cmake, cc, cxx)


def python_includes() -> tuple[str, str]:
    import numpy

    return sysconfig.get_paths()["include"], numpy.get_include()


def patch_exports(prefix: Path) -> list[Path]:
    """Point the wheels' Export.cmake include directories that do not exist at this
    interpreter's Python and numpy headers. Returns the files changed (none the 2nd time)."""
    py_inc, np_inc = python_includes()

    def fix(d: str) -> str:
        if not d or Path(d).exists():
            return d
        if re.search(r"/include/python3\.\d+$", d):
            return py_inc
        if re.search(r"numpy/(_core|core)/include$", d):
            return np_inc
        return d

    changed = []
    for path in sorted((prefix / "share").glob("*/cmake/*Export.cmake")):
        text = path.read_text(encoding="utf-8")
        new = _INCLUDES.sub(lambda m: m[1] + ";".join(fix(d) for d in m[2].split(";")) + m[3], text)
        if new != text:
            _write_atomic(path, new)
            changed.append(path)
    return changed


def sources() -> dict[str, dict[str, str]]:
    """The generated files of each package, the standard ones included: package ->
    relative path -> text."""
    out: dict[str, dict[str, str]] = {p: {} for p in (*idl.PACKAGES, *idl.STANDARD_PACKAGES)}
    for rel, text in (idl.files() | idl.standard_files()).items():
        pkg, _, rest = rel.partition("/")
        out[pkg][rest] = text
    return out


def provided(prefix: Path, package: str) -> bool:
    """A standard package the installed ROS has: in ``prefix`` without this command's
    stamp (a wheel), or in another prefix of ``AMENT_PREFIX_PATH`` (a ROS installation)."""
    if package not in idl.STANDARD_PACKAGES:
        return False
    if (prefix / "share" / package / "package.xml").is_file():
        return not (prefix / "share" / package / STAMP).is_file()
    others = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return any(
        p.resolve() != prefix and (p / "share" / package / "package.xml").is_file() for p in others
    )


def source_hash(files: dict[str, str]) -> str:
    h = hashlib.sha256()
    for rel in sorted(files):
        h.update(rel.encode() + b"\0" + files[rel].encode() + b"\0")
    return h.hexdigest()


def installed_hash(prefix: Path, package: str) -> str:
    stamp = prefix / "share" / package / STAMP
    module = Path(sysconfig.get_paths(vars={"base": str(prefix)})["purelib"]) / package
    if not stamp.is_file() or not module.is_dir():
        return ""
    return stamp.read_text().strip()


def status(prefix: Path | None = None) -> dict[str, str]:
    """Per package: ``current``, ``stale`` (built from other sources), ``missing``, or
    ``provided`` (a standard package the installed ROS has)."""
    prefix = Path(sys.prefix).resolve() if prefix is None else prefix.resolve()
    out = {}
    for pkg, files in sources().items():
        if provided(prefix, pkg):
            out[pkg] = "provided"
            continue
        have = installed_hash(prefix, pkg)
        out[pkg] = "missing" if not have else "current" if have == source_hash(files) else "stale"
    return out


@contextlib.contextmanager
def _locked(prefix: Path) -> Iterator[None]:
    lock_dir = prefix / "share" / "robot_gateway"
    lock_dir.mkdir(parents=True, exist_ok=True)
    with (lock_dir / "ros2-interfaces.lock").open("w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)  # another build into this prefix: wait for it
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def install(
    prefix: Path | None = None,
    force: bool = False,
    jobs: int | None = None,
    say: Callable[[str], None] = print,
    use_cache: bool = True,
) -> list[str]:
    """Build and install the packages that are not current in ``prefix`` (default: this
    environment), from the cache where it has them, then verify them. Returns the
    packages built or unpacked."""
    prefix = Path(sys.prefix).resolve() if prefix is None else prefix.resolve()
    tools = check_toolchain(prefix)
    jobs = jobs or max(1, os.cpu_count() or 1)
    built: list[str] = []
    unpacked: list[str] = []
    with _locked(prefix):
        patched = patch_exports(prefix)
        if patched:
            say(f"pointed {len(patched)} wheel Export.cmake files at this Python's headers")
        for pkg, files in sources().items():
            if provided(prefix, pkg):
                say(f"{pkg}: provided by the installed ROS")
                continue
            digest = source_hash(files)
            if not force and installed_hash(prefix, pkg) == digest:
                say(f"{pkg}: current")
                continue
            archive = cached(pkg, digest) if use_cache and not force else None
            if archive is not None and _unpack(archive, prefix):
                say(f"{pkg}: from the cache ({archive})")
                unpacked.append(pkg)
            else:
                say(f"{pkg}: building")
                with tempfile.TemporaryDirectory(prefix=f"rgw-{pkg}-") as tmp:
                    installed = _build(Path(tmp), pkg, files, prefix, tools, jobs)
                _store(pkg, digest, prefix, installed)
                built.append(pkg)
            _write_atomic(prefix / "share" / pkg / STAMP, digest + "\n")
    try:
        verify(prefix)
    except BuildError:
        if not unpacked:
            raise
        say(f"the cached {', '.join(unpacked)} did not verify: building them")
        with _locked(prefix):
            for pkg in unpacked:
                (prefix / "share" / pkg / STAMP).unlink(missing_ok=True)
                bad = cached(pkg, source_hash(sources()[pkg]))
                if bad is not None:
                    bad.unlink(missing_ok=True)
        return built + install(prefix, jobs=jobs, say=say, use_cache=False)
    say(f"verified: every type of {', '.join(sources())} imports in {prefix}")
    return built + unpacked


# --- the cache of built packages ---------------------------------------------------------

_PREFIX_FILE: Final = ".rgw-prefix"
#: Builds kept per package: one per checkout a developer switches between (each source
#: change makes a new archive of 2-6 MB; without a bound the cache only grew)
KEEP: Final = 4


def cache_dir() -> Path | None:
    """Where built packages are kept, or None (``RGW_ROS2_CACHE=off``)."""
    env = os.environ.get("RGW_ROS2_CACHE", "")
    if env.lower() in ("off", "0", "no"):
        return None
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("robot-gateway")) / "ros2-interfaces"


def _build_key() -> str:
    """What a build depends on besides its sources: this Python, the machine, and the
    versions of the ROS wheels and numpy it compiles against."""
    from importlib import metadata

    parts = [sys.version, platform.machine(), sys.implementation.cache_tag or ""]
    for dist in ("ros-kilted-rclpy", "ros-kilted-rosidl-default-generators", "numpy"):
        try:
            parts.append(f"{dist}={metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{dist}=none")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:12]


def cached(pkg: str, digest: str) -> Path | None:
    """The cache's archive of ``pkg`` built from sources ``digest``, if there is one."""
    where = cache_dir()
    if where is None:
        return None
    path = where / f"{pkg}-{digest[:16]}-{_build_key()}.tar"
    return path if path.is_file() else None


def _store(pkg: str, digest: str, prefix: Path, installed: list[Path]) -> None:
    """Keep what CMake installed for ``pkg``, relative to ``prefix`` (best effort: a
    cache that cannot be written costs the next build, nothing else)."""
    where = cache_dir()
    if where is None or any(p.is_symlink() for p in installed):
        return  # (CMake installs plain files here; a link would need its own care)
    path = where / f"{pkg}-{digest[:16]}-{_build_key()}.tar"
    try:
        where.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=where, prefix=f".{path.name}.")
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as f, tarfile.open(fileobj=f, mode="w") as tar:
            data = str(prefix).encode()
            info = tarfile.TarInfo(_PREFIX_FILE)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
            for p in installed:
                if p.is_file():
                    tar.add(p, arcname=str(p.relative_to(prefix)), recursive=False)
        os.replace(tmp, path)
    except (OSError, ValueError, tarfile.TarError):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        return
    prune(where, pkg)


def prune(where: Path, pkg: str, keep: int = KEEP) -> list[Path]:
    """Remove all but the ``keep`` most recently used archives of ``pkg`` in ``where``
    (used: stored or unpacked, by modification time); returns what was removed."""
    if keep < 1:
        raise ValueError(f"keep must be >= 1, got {keep}")
    archives = []
    for p in where.glob(f"{pkg}-*.tar"):
        with contextlib.suppress(OSError):  # another process pruned it first
            archives.append((p.stat().st_mtime, p))
    archives.sort(reverse=True)
    removed = []
    for _, p in archives[keep:]:
        with contextlib.suppress(OSError):
            p.unlink()
            removed.append(p)
    return removed


def _unpack(archive: Path, prefix: Path) -> bool:
    """Lay a cached build into ``prefix``, the old prefix rewritten in text files.
    False (nothing trusted) if the archive is unreadable or names a path outside it."""
    try:
        with tarfile.open(archive) as tar:
            members = tar.getmembers()
            head = tar.extractfile(_PREFIX_FILE)
            if head is None:
                return False
            old = head.read().decode()
            files = [m for m in members if m.name != _PREFIX_FILE]
            targets = [(prefix / m.name).resolve() for m in files]
            if not all(m.isfile() for m in files) or not all(
                t.is_relative_to(prefix) for t in targets
            ):
                return False  # checked before anything is written
            for m, target in zip(files, targets, strict=True):
                src = tar.extractfile(m)
                if src is None:
                    return False
                data = src.read()
                if b"\0" not in data[:8192] and old.encode() in data:
                    data = data.replace(old.encode(), str(prefix).encode())
                target.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
                with os.fdopen(fd, "wb") as f:
                    f.write(data)
                os.chmod(tmp, m.mode & 0o777)
                os.replace(tmp, target)
    except (OSError, tarfile.TarError, UnicodeDecodeError, KeyError):
        return False
    with contextlib.suppress(OSError):
        os.utime(archive)  # used now: the last to be pruned
    return True


def _build(
    tmp: Path, pkg: str, files: dict[str, str], prefix: Path, tools: Toolchain, jobs: int
) -> list[Path]:
    """Configure, compile and install ``pkg``; the files CMake installed."""
    src, build = tmp / "src", tmp / "build"
    for rel, text in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text, encoding="utf-8")
    env = {
        **os.environ,
        "AMENT_PREFIX_PATH": _prepend(str(prefix), os.environ.get("AMENT_PREFIX_PATH")),
        "CMAKE_PREFIX_PATH": _prepend(str(prefix), os.environ.get("CMAKE_PREFIX_PATH")),
        "CC": tools.cc,
        "CXX": tools.cxx,
    }
    steps = [
        [
            tools.cmake,
            "-S",
            str(src),
            "-B",
            str(build),
            f"-DCMAKE_INSTALL_PREFIX={prefix}",
            "-DCMAKE_BUILD_TYPE=Release",
            "-DBUILD_TESTING=OFF",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DPython3_FIND_VIRTUALENV=FIRST",
        ],
        [tools.cmake, "--build", str(build), "-j", str(jobs)],
        [tools.cmake, "--install", str(build)],
    ]
    for cmd in steps:
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        if r.returncode != 0:
            tail = "\n".join((r.stdout + r.stderr).splitlines()[-40:])
            raise BuildError(f"{pkg}: `{' '.join(cmd[:2])}` failed:\n{tail}")
    manifest = build / "install_manifest.txt"
    lines = manifest.read_text().splitlines() if manifest.is_file() else []
    return [Path(line) for line in lines if line and Path(line).is_relative_to(prefix)]


def _prepend(first: str, rest: str | None) -> str:
    return first + (os.pathsep + rest if rest else "")


def verify(prefix: Path | None = None) -> None:
    """Import every generated type in a fresh interpreter and compare its fields with the
    generated sources; raise :class:`BuildError` naming the first that does not."""
    prefix = Path(sys.prefix).resolve() if prefix is None else prefix.resolve()
    python = prefix / "bin" / "python"
    script = "import sys\nfrom gateway.ros2.build import _check_types\nsys.exit(_check_types())\n"
    env = {**os.environ, "PYTHONPATH": _prepend(_root(), os.environ.get("PYTHONPATH"))}
    r = subprocess.run(
        [str(python if python.exists() else sys.executable), "-c", script],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if r.returncode != 0:
        raise BuildError(f"the installed packages do not import:\n{(r.stdout + r.stderr)[-3000:]}")


def _root() -> str:
    return str(Path(__file__).resolve().parents[2])


def _check_types() -> int:
    """In the verifying interpreter: every .msg/.srv/.action imports, fields as generated."""
    from .convert import ros_class

    bad = []
    n = 0
    for rel, text in (idl.files() | idl.standard_files()).items():
        pkg, kind, *rest = rel.split("/")
        if kind not in ("msg", "srv", "action"):
            continue
        name = rest[0].rsplit(".", 1)[0]
        try:
            cls = ros_class(f"{pkg}/{kind}/{name}")
        except ImportError as e:
            bad.append(str(e))
            continue
        if kind == "msg":
            parts = [cls]
        elif kind == "srv":
            parts = [cls.Request, cls.Response]
        else:
            parts = [cls.Goal, cls.Result, cls.Feedback]
        blocks = _strip(text).split("---")
        for part, block in zip(parts, blocks, strict=True):
            want = [
                line.split()[1]
                for line in block.strip().splitlines()
                if line.strip() and "=" not in line  # constants are not fields
            ]
            have = list(part.get_fields_and_field_types())
            if want != have:
                bad.append(f"{pkg}/{kind}/{name}: fields {have}, expected {want}")
            part()  # constructs
        n += 1
    for b in bad:
        print(b)
    print(f"{n} types checked, {len(bad)} problems")
    return 1 if bad else 0


def _strip(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith("#"))


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise

"""The robot is described once (gateway/robot/description.py): no geometric literal of it
elsewhere in the project's code, and what derives from the description agrees with it
(the MJCF's box and sites, the costmap's footprint, the relative motions' guard, the
lidars' mounts, the controller's joint count)."""

from __future__ import annotations

import ast
import io
import math
import re
import tokenize
from pathlib import Path

import mujoco
import numpy as np
import pytest

from backends.navstack import costmap, relative_motion, scan
from backends.plugins import END_EFFECTOR
from gateway.robot import description as d
from gateway.robot import mjcf
from gateway.robot.parts import parse_end_effector

from .conftest import ROOT

DESCRIPTION = ROOT / "gateway" / "robot" / "description.py"
#: the robot's known literals, as they were written before they moved into the description
LITERALS = {
    "the base box's half sizes": re.compile(r"\(\s*0\.30?\s*,\s*0\.25\s*\)|0\.3 0\.25"),
    "ARMS_BOX": re.compile(r"\(\s*-\s*0\.10?\s*,\s*0\.54\s*,\s*0\.40?\s*\)"),
    "robot_radius 0.43": re.compile(r"(?<![\d.])0\.43(?!\d)"),
    "the lidars' and contacts' offset 0.31": re.compile(r"(?<![\d.])0\.31(?!\d)"),
    "HALF_LENGTH/HALF_WIDTH literals": re.compile(r"HALF_(LENGTH|WIDTH)\s*(:\s*Final)?\s*=\s*0"),
}
#: the joint count written as 20 in the control modules
JOINT_COUNT = re.compile(r"\bN\s*(:\s*Final)?\s*=\s*20\b|zeros\s*\(\s*20\s*\)|,\s*20\s*\)\s*\)")


def code_of(path: Path) -> str:
    """The file's code without comments and docstrings (prose may cite a figure)."""
    src = path.read_text(encoding="utf-8")
    docs: set[int] = set()
    for node in ast.walk(ast.parse(src)):
        if (
            isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            docs.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT or tok.start[0] in docs:
            continue
        out.append(tok.string)
    return " ".join(out)


def sources() -> list[Path]:
    files = []
    for top in ("gateway", "backends", "cli"):
        files += [p for p in (ROOT / top).rglob("*.py") if p != DESCRIPTION]
    return sorted(files)


@pytest.mark.slow
def test_no_geometric_literal_of_the_robot_outside_its_description() -> None:
    found = []
    for path in sources():
        code = code_of(path)
        for what, rule in LITERALS.items():
            if rule.search(code):
                found.append(f"{path.relative_to(ROOT)}: {what}")
        if "control" in path.parts and JOINT_COUNT.search(code):
            found.append(f"{path.relative_to(ROOT)}: the joint count 20")
    assert not found, found


def test_the_scan_finds_a_literal_where_one_is_written(tmp_path: Path) -> None:
    """The scan itself can fail: the old modules' lines trip it, prose does not."""
    old = tmp_path / "old.py"
    old.write_text(
        "BASE_HALF = (0.30, 0.25)\nARMS_BOX = (-0.10, 0.54, 0.40)\nrobot_radius = 0.43\n"
        "LIDAR = (0.31, 0.0)\nHALF_LENGTH: Final = 0.3\nN: Final = 20\n"
        "qd = np.zeros(20)\n"
    )
    code = code_of(old)
    assert all(rule.search(code) for rule in LITERALS.values())
    assert len(JOINT_COUNT.findall(code)) == 2
    prose = tmp_path / "prose.py"
    prose.write_text('"""robot_radius 0.43, the base (0.30, 0.25)."""\n# 0.43\nx = 1\n')
    code = code_of(prose)
    assert not any(rule.search(code) for rule in LITERALS.values())


def test_what_derives_from_the_description_agrees_with_it() -> None:
    m = mujoco.MjModel.from_xml_string(mjcf(floating=True))
    base = m.body("base").id
    box = m.geom_size[
        next(
            i
            for i in range(m.ngeom)
            if m.geom_bodyid[i] == base and m.geom_type[i] == mujoco.mjtGeom.mjGEOM_BOX
        )
    ]
    assert tuple(box) == (*d.BASE_HALF, d.BASE_HALF_HEIGHT)
    for name, (pos, yaw) in d.BASE_FRAMES.items():
        site = m.site(name)
        assert np.allclose(site.pos, pos), name
        assert math.isclose(2 * math.atan2(site.quat[3], site.quat[0]), yaw, abs_tol=1e-6)
    assert costmap.BASE_HALF == d.BASE_HALF and costmap.ARMS_BOX == d.ARMS_BOX
    assert costmap.CostmapParams().robot_radius == d.ROBOT_RADIUS
    assert (relative_motion.HALF_LENGTH, relative_motion.HALF_WIDTH) == d.BASE_HALF
    assert scan.MOUNTS == d.LIDARS
    assert d.N_JOINTS == len(d.LINKS) == 20


def test_one_end_effector_option() -> None:
    """``end_effector=`` names the tools everywhere a backend is configured: the sim, the
    Pinocchio backend and the plug-ins' options take the same spellings."""
    import inspect

    from backends.pinocchio import PinocchioBackend
    from backends.sim import SimBackend

    for cls in (SimBackend, PinocchioBackend):
        params = inspect.signature(cls.__init__).parameters
        assert "end_effector" in params and "tools" not in params, cls
    for spec, tools in (
        ("hands", ("hand", "hand")),
        ("grippers", ("gripper", "gripper")),
        ("left=gripper,right=hand", ("gripper", "hand")),
    ):
        assert parse_end_effector(spec) == tools
        assert re.fullmatch(END_EFFECTOR, spec)

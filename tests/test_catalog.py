"""The catalog holds the whole document, and everything derived from it is current."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import schemas as S
from schemas import docs

from . import document
from .conftest import ROOT


def test_counts() -> None:
    document = [e for e in S.ENDPOINTS if not e.extra]
    assert len(document) == 57
    assert len(S.all_names()) == 71
    assert len({n for n in S.all_names()}) == 71
    assert sum(1 for e in document if e.twin) == 14
    kinds = {k: sum(1 for e in document if e.kind == k) for k in ("pub", "sub", "srv", "act")}
    assert kinds == {"pub": 29, "sub": 10, "srv": 15, "act": 3}
    # sim extras: the wrist cameras' camera_info, as RealSense drivers publish
    assert {e.name for e in S.extras()} == {
        "/camera_l/color/camera_info",
        "/camera_r/color/camera_info",
    }


def test_every_endpoint_has_its_types() -> None:
    for e in S.ENDPOINTS:
        if e.kind in ("pub", "sub"):
            S.message_type(e)
        elif e.kind == "srv":
            assert e.type in S.SERVICES
        else:
            assert e.type in S.ACTIONS
        assert e.name.startswith("/")
        if e.kind == "sub":
            assert e.qos == "command"


def test_twins_only_in_sections_1_to_3() -> None:
    for e in S.ENDPOINTS:
        assert bool(e.twin) == (e.section[0] in "123"), e.name


def test_the_catalog_is_the_documents() -> None:
    """Every endpoint of the document, as the repository's transcription of it lists it
    (tests/document.py), is in the catalog with the same twin, kind, section and type."""
    facts = document.stored()
    ours = {e.name: e for e in S.ENDPOINTS if not e.extra}
    assert [f["name"] for f in facts] == list(ours)
    for f in facts:
        e = ours[f["name"]]
        assert (e.twin, e.kind, e.section) == (f["twin"], f["kind"], f["section"]), f
        if f["type"]:  # the document names a type (some rows give only the fields)
            assert e.type.rsplit("/", 1)[-1] == f["type"], (e.name, e.type, f["type"])


def _spec() -> Path:
    found = document.spec_dir()
    if found is None:
        pytest.skip(document.not_found())
    return found


def test_the_transcription_is_the_catalog_pages() -> None:
    """Cross-check, where the document is found: the stored facts are what the catalog
    page says today (`python -m tests.document` rewrites them)."""
    page = (_spec() / document.CATALOG).read_text(encoding="utf-8")
    assert document.transcribe(page) == document.stored(), (
        "tests/data/document_endpoints.json is stale: run `python -m tests.document`"
    )


def test_every_name_is_in_the_original_document() -> None:
    """Cross-check, where the document is found: every name (twins included) is in the
    Chinese original."""
    text = (_spec() / document.ORIGINAL).read_text(encoding="utf-8")
    for n in S.all_names():
        assert n in text, n


def test_served_names_follow_the_profile() -> None:
    sim = dict(S.served("sim"))
    plain = dict(S.served("plain"))
    assert "/feedback/joint_sim" in sim and "/feedback/joint" not in sim
    assert "/feedback/joint" in plain and "/feedback/joint_sim" not in plain
    assert "/feedback/odom" in sim  # no twin: the plain name everywhere (ruling 9)
    assert "/auto_charing" in sim and "/auto_charging" in sim


def test_interface_doc_is_current() -> None:
    assert (ROOT / "docs" / "interface.md").read_text(encoding="utf-8") == docs.render(), (
        "docs/interface.md is stale: run `make docs`"
    )


@pytest.mark.slow
def test_json_schema_folder_is_current(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "cli.main", "schema", "--all", "--out", str(tmp_path)],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    ours = {p.name: p.read_text() for p in (ROOT / "docs" / "schema").glob("*.json")}
    fresh = {p.name: p.read_text() for p in tmp_path.glob("*.json")}
    assert ours == fresh, "docs/schema is stale: run `make docs`"
    js = json.loads(fresh["robot_interfaces.action.MoveRobot_Goal.json"])
    goal = js["$defs"]["MoveRobot_Goal"]
    assert goal["additionalProperties"] is False
    assert "StopMove" in goal["properties"]["type"]["enum"]


@pytest.mark.slow
def test_rgw_list_json_lists_all_71_names() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "cli.main", "list", "--json"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    rows = json.loads(out)
    document = [r for r in rows if not r["extra"]]
    assert len(document) == 71
    assert {r["name"] for r in document} == set(S.all_names())
    assert {r["name"] for r in rows if r["extra"]} == {e.name for e in S.extras()}
    row = next(r for r in rows if r["name"] == "/control/move_robot_sim")
    assert row["kind"] == "act" and row["type"] == "robot_interfaces/action/MoveRobot"
    assert row["twin_of"] == "/control/move_robot"

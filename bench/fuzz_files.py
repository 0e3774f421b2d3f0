"""Hostile files at a running gateway: generated map files and MCAP recordings.

    .venv/bin/python bench/fuzz_files.py [--maps 600] [--mcaps 400] [--baseline 10]

Starts ``rgw sim --no-cameras`` (its own process, its own state directory) and, from this
process, watches ``/feedback/joint_sim`` (the longest gap between two messages), the
gateway's RSS and the joints' and base's positions. First a quiet baseline, then:

* **maps**: ``--maps`` files written into the gateway's map folder, in batches of 50,
  each batch listed (``get_map_list``) and every file loaded (``load_map``): nested
  aliases, anchors, oversize YAML, images whose header claims 5000 x 5000 cells,
  resolutions of 1e-300 and 1e300, text and lists where numbers belong, truncated
  images, FIFOs, random bytes, and valid small maps;
* **recordings**: ``--mcaps`` MCAP files played with ``--commands`` into the live
  robot's namespace (the in-process :class:`gateway.record.Player`): chunks declaring
  a 1 GiB body, chunks that lie about their size, non-JSON bodies, keys that are no
  plain key, state topics and events dressed as commands, zero-velocity commands.

Every file must get an answer (a reply to ``load_map``; a summary or a refusal from
the player), the joints must not move (< 1 mrad) nor the base (< 1 mm), and the report
gives the longest feedback gap and the RSS growth against the same run's baseline.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgspec
import psutil
import zenoh
from mcap.writer import CompressionType, Writer

from bench.common import machine

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def pgm(w: int, h: int, n: int | None = None) -> bytes:
    body = bytes([254]) * (w * h if n is None else n)
    return f"P5\n{w} {h}\n255\n".encode() + body


def yaml_text(image: str, res: str = "0.05", origin: str = "[0, 0, 0]") -> str:
    return f"image: {image}\nmode: trinary\nresolution: {res}\norigin: {origin}\nnegate: 0\n"


def laughs(depth: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, depth)]
    return "\n".join([*lines, f"image: *a{depth - 1}", "resolution: 0.05", "origin: [0, 0, 0]"])


def write_map(folder: Path, i: int, rng: random.Random) -> str:
    """One generated map ``m<i>``: returns its kind."""
    name = f"m{i}"
    y, img = folder / f"{name}.yaml", folder / f"{name}.pgm"
    kind = rng.choice(
        [
            "laughs",
            "anchor",
            "big_yaml",
            "huge_header",
            "tiny_res",
            "huge_res",
            "text_res",
            "list_origin",
            "cut",
            "fifo",
            "fifo_image",
            "random",
            "valid",
            "wide",
        ]
    )
    if kind == "laughs":
        y.write_text(laughs(rng.randint(3, 9)))
    elif kind == "anchor":
        y.write_text(yaml_text(f"&x {img.name}"))
    elif kind == "big_yaml":
        y.write_text(yaml_text(img.name) + "#" * rng.randint(17_000, 200_000))
    elif kind == "huge_header":
        y.write_text(yaml_text(img.name))
        img.write_bytes(pgm(rng.choice([5000, 20000, 10**9]), 5000, n=64))
    elif kind in ("tiny_res", "huge_res", "text_res"):
        res = {"tiny_res": "1e-300", "huge_res": "1e300", "text_res": "fine"}[kind]
        y.write_text(yaml_text(img.name, res=res))
        img.write_bytes(pgm(50, 50))
    elif kind == "list_origin":
        y.write_text(
            yaml_text(img.name, origin=rng.choice(["[1, 2]", "[a, b, c]", "[1e999, 0, 0]"]))
        )
        img.write_bytes(pgm(50, 50))
    elif kind == "cut":
        y.write_text(yaml_text(img.name))
        img.write_bytes(pgm(80, 80)[: -rng.randint(1, 6000)])
    elif kind == "fifo":
        os.mkfifo(y)
    elif kind == "fifo_image":
        y.write_text(yaml_text(img.name))
        os.mkfifo(img)
    elif kind == "random":
        y.write_bytes(rng.randbytes(rng.randint(1, 4000)))
    elif kind == "wide":
        y.write_text(yaml_text(img.name, res="0.2"))
        img.write_bytes(pgm(1500, 4))
    else:
        y.write_text(yaml_text(img.name))
        img.write_bytes(pgm(rng.randint(2, 120), rng.randint(2, 120)))
    return kind


def write_mcap(path: Path, rng: random.Random) -> str:
    kind = rng.choice(["bomb", "liar", "bad_body", "bad_key", "spoof", "zero_cmd"])
    js = json.dumps({"header": {"frame_id": "FAKE"}, "name": ["FAKE"], "position": [1.0]})
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="fuzz")
        sid = w.register_schema("x", "jsonschema", b"{}")
        chans: list[tuple[str, dict[str, str], bytes]] = []
        if kind in ("bomb", "liar", "bad_body"):
            chans.append(("/feedback/odom", {"kind": "pub"}, rng.choice([b"\xff", b"{", b"[1,"])))
        elif kind == "bad_key":
            topic = rng.choice(["/a//b", "**", "/x/*/y", "/q?x", "/", "/a b", "/$x"])
            chans.append((topic, {"kind": "sub", "key": topic}, js.encode()))
        elif kind == "spoof":
            for t in ("/feedback/joint_sim", "/_gateway/events", "/feedback/odom"):
                chans.append((t, {"kind": "sub", "key": "feedback/joint_sim"}, js.encode()))
        else:
            chans.append(("/control/cmd_vel", {"kind": "pub"}, b'{"linear":{"x":0.0}}'))
        t = 1_000_000_000
        for topic, meta, body in chans:
            cid = w.register_channel(topic, "json", sid, meta)
            for _ in range(rng.randint(1, 20)):
                t += 1_000_000
                w.add_message(cid, t, body, t)
        w.finish()  # type: ignore[no-untyped-call]
    if kind in ("bomb", "liar"):  # the first chunk declares another uncompressed size
        data = bytearray(path.read_bytes())
        at = data.index(b"zstd") - 4 - 4 - 8
        struct.pack_into("<Q", data, at, (1 << 30) if kind == "bomb" else 3)
        path.write_bytes(bytes(data))
    return kind


class Watch:
    """Joint feedback's arrival gaps and positions, and the base's odometry."""

    def __init__(self, s: zenoh.Session) -> None:
        self.lock = threading.Lock()
        self.last = 0.0
        self.max_gap = 0.0
        self.first_q: list[float] | None = None
        self.q_move = 0.0
        self.first_xy: tuple[float, float] | None = None
        self.xy_move = 0.0
        self.subs = [
            s.declare_subscriber("feedback/joint_sim", self._joints),
            s.declare_subscriber("feedback/odom", self._odom),
        ]

    def _joints(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        q = msgspec.msgpack.decode(sample.payload.to_bytes())["position"]
        with self.lock:
            if self.last:
                self.max_gap = max(self.max_gap, now - self.last)
            self.last = now
            if self.first_q is None:
                self.first_q = q
            self.q_move = max(
                self.q_move, max(abs(a - b) for a, b in zip(q, self.first_q, strict=True))
            )

    def _odom(self, sample: zenoh.Sample) -> None:
        p = msgspec.msgpack.decode(sample.payload.to_bytes())["pose"]["pose"]["position"]
        with self.lock:
            if self.first_xy is None:
                self.first_xy = (p["x"], p["y"])
            fx, fy = self.first_xy
            self.xy_move = max(self.xy_move, ((p["x"] - fx) ** 2 + (p["y"] - fy) ** 2) ** 0.5)

    def reset_gap(self) -> float:
        with self.lock:
            g, self.max_gap = self.max_gap, 0.0
            return g


def call(s: zenoh.Session, key: str, req: dict[str, Any] | None = None) -> Any:
    payload = json.dumps(req).encode() if req is not None else None
    for r in s.get(
        key + "?encoding=json",
        payload=payload,
        encoding=zenoh.Encoding("application/json"),
        timeout=60.0,
    ):
        if r.ok is not None:
            return json.loads(r.ok.payload.to_bytes())
        assert r.err is not None
        return {"error": r.err.payload.to_bytes().decode("utf-8", "replace")}
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--maps", type=int, default=600)
    ap.add_argument("--mcaps", type=int, default=400)
    ap.add_argument("--baseline", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    port = free_port()
    loc = f"tcp/127.0.0.1:{port}"
    print(machine(), f"load average {os.getloadavg()[0]:.1f}")
    from gateway.record import NotMcap, Player, Refused, file_info
    from gateway.transport import Node

    with tempfile.TemporaryDirectory() as state:
        log = open(Path(state) / "gateway.log", "w")  # noqa: SIM115 (closed in finally)
        gw = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cli.main",
                "sim",
                "--no-cameras",
                "--listen",
                loc,
                "--state-dir",
                state,
            ],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        try:
            node = None
            deadline = time.monotonic() + 180
            while node is None:
                if gw.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("rgw sim did not start")
                try:
                    n = Node.open(mode="client", connect=[loc])
                    if any(r.ok is not None for r in n.session.get("_gateway/info", timeout=1.0)):
                        node = n
                    else:
                        n.close()
                except zenoh.ZError:
                    time.sleep(0.2)
            s = node.session
            w = Watch(s)
            proc = psutil.Process(gw.pid)
            while not w.last:  # feedback flows
                time.sleep(0.05)
            w.reset_gap()
            time.sleep(a.baseline)  # the quiet baseline
            base_gap = w.reset_gap()
            rss0 = proc.memory_info().rss
            rss_max = rss0
            answered = unanswered = 0
            kinds: dict[str, int] = {}
            maps = Path(state) / "maps"
            t0 = time.monotonic()
            for start in range(0, a.maps, 50):
                names = []
                for i in range(start, min(start + 50, a.maps)):
                    k = write_map(maps, i, rng)
                    kinds[f"map {k}"] = kinds.get(f"map {k}", 0) + 1
                    names.append(f"m{i}")
                listed = call(s, "map_manager/get_map_list")
                answered += listed is not None
                for name in names:
                    r = call(s, "map_manager/load_map", {"map_name": name})
                    if r is None:
                        unanswered += 1
                    else:
                        answered += 1
                rss_max = max(rss_max, proc.memory_info().rss)
            call(s, "map_manager/load_map", {"map_name": "room"})
            map_s = time.monotonic() - t0
            map_gap = w.reset_gap()
            t0 = time.monotonic()
            files = Path(state) / "mcaps"
            files.mkdir()
            played = refused = damaged = skipped = 0
            for i in range(a.mcaps):
                p = files / f"f{i}.mcap"
                k = write_mcap(p, rng)
                kinds[f"mcap {k}"] = kinds.get(f"mcap {k}", 0) + 1
                try:
                    info = file_info(p)
                    pl = Player(node, info, rate=1000.0, commands=True)
                    pl.check_target()
                    st = pl.run()
                    played += 1
                    damaged += not st.complete
                    skipped += st.undecodable + st.bad_keys + st.too_large
                except (NotMcap, Refused, ValueError):
                    refused += 1
                if i % 50 == 0:
                    rss_max = max(rss_max, proc.memory_info().rss)
            mcap_s = time.monotonic() - t0
            mcap_gap = w.reset_gap()
            alive = gw.poll() is None
            print(f"files: {a.maps} maps ({map_s:.0f} s), {a.mcaps} recordings ({mcap_s:.0f} s)")
            print("kinds:", ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
            print(f"map answers: {answered} (get_map_list and load_map), unanswered {unanswered}")
            print(
                f"recordings: {played} played ({damaged} ended at a refused chunk, {skipped} "
                f"unfit messages skipped), {refused} refused"
            )
            print(
                f"joint feedback's longest gap: baseline {base_gap * 1e3:.0f} ms, maps "
                f"{map_gap * 1e3:.0f} ms, recordings {mcap_gap * 1e3:.0f} ms"
            )
            print(
                f"gateway RSS: {rss0 / 2**20:.0f} MB at the start, max {rss_max / 2**20:.0f} MB "
                f"(+{(rss_max - rss0) / 2**20:.0f} MB)"
            )
            print(
                f"moved: joints {w.q_move * 1e3:.2f} mrad, base {w.xy_move * 1e3:.2f} mm; "
                f"gateway alive: {alive}"
            )
            ok = (
                unanswered == 0
                and alive
                and w.q_move < 1e-3
                and w.xy_move < 1e-3
                and max(map_gap, mcap_gap) <= base_gap + 0.1
                and rss_max - rss0 <= 50 * 2**20
            )
            print("PASS" if ok else "FAIL")
            node.close()
            return 0 if ok else 1
        finally:
            if gw.poll() is None:
                gw.terminate()  # the gateway this bench started
                try:
                    gw.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    gw.kill()
            log.close()


if __name__ == "__main__":
    sys.exit(main())

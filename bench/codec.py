"""Encode + decode time per message, MessagePack and JSON (goal: JointState <= 5 us).

python bench/codec.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.common import image, joint_state, machine, per_call_us, server_state
from gateway.transport import CODEC


def main() -> None:
    print(f"# codec: {machine()}")
    print("| message | format | bytes | encode us | decode us | round trip us |")
    print("|---|---|---|---|---|---|")
    for label, msg, n in (
        ("JointState (20 joints)", joint_state(), 20000),
        ("RobotServerState", server_state(), 10000),
        ("Image 640x480 rgb8", image(), 50),
    ):
        t = type(msg)
        for fmt in ("msgpack", "json"):
            wire = CODEC.encode(msg, fmt)  # type: ignore[arg-type]
            dec = CODEC.decoder(t, fmt)  # type: ignore[arg-type]
            enc = CODEC.encode
            e = per_call_us(lambda: enc(msg, fmt), n)  # type: ignore[arg-type]  # noqa: B023
            d = per_call_us(lambda: dec.decode(wire), n)  # noqa: B023
            rt = per_call_us(lambda: dec.decode(enc(msg, fmt)), n)  # type: ignore[arg-type]  # noqa: B023
            print(f"| {label} | {fmt} | {len(wire)} | {e:.2f} | {d:.2f} | {rt:.2f} |")


if __name__ == "__main__":
    main()

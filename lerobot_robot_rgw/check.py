"""``make lerobot-check``: robot-gateway's datasets and robot in lerobot itself.

Run in a Python 3.12 venv with lerobot, robot-gateway (``[demo]``) and this plug-in
installed (the Makefile makes it: ``.venv-lerobot``), against ``rgw sim --scene grasp
--end-effector grippers`` at LOCATOR (the Makefile starts one from the main venv):

1. ``rgw demo script grasp`` records 3 episodes into DIR (the main venv's rgw);
2. lerobot's ``LeRobotDataset`` loads DIR: frame counts and features as recorded, a
   frame's state, action and timestamp;
3. the robot goes to ACT mode, and episode 0's actions are replayed through this
   plug-in (``make_robot_from_config``, ``send_action`` each 1/fps, as
   ``lerobot-replay`` does), and the joints are compared with the episode's.

    python lerobot_robot_rgw/check.py DIR LOCATOR
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


def main() -> int:
    root, locator = Path(sys.argv[1]), sys.argv[2]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_robot_rgw import RgwConfig

    ds = LeRobotDataset(repo_id="local/rgw-grasp", root=root)
    print(f"LeRobotDataset: {ds.num_episodes} episodes, {ds.num_frames} frames, fps {ds.fps}")
    print(f"features: {sorted(ds.features)}")
    item = ds[0]
    shapes = {k: tuple(item[k].shape) for k in ("observation.state", "action")}
    print(f"frame 0: {shapes}, timestamp {float(item['timestamp']):.3f}")

    from gateway.client import connect
    from gateway.transport.keys import key_of
    from schemas.protocol import SimReply

    # episode 0's start again: ACT mode, the gripper open, the right arm home, the box
    # where the script put it (gateway.demo.grasp.box_pose(0, 0))
    start = json.loads((root / "meta" / "rgw_check_box.json").read_text())
    with connect(locator) as robot:
        robot.action("/supervisor/change_system_mode", {"target_mode": {"mode": 4}}, timeout=30)
        robot.right_gripper.open().wait(30)
        robot.right_arm.move_joint(start["home_right"]).result(60)
        key = key_of("_sim/place_box", robot.node.namespace)
        robot.node.query(key, SimReply, start["box"], 10)
        time.sleep(0.5)
    rgw = make_robot_from_config(RgwConfig(locator=locator, fps=ds.fps))
    rgw.connect()
    ep = ds.hf_dataset.filter(lambda r: r["episode_index"] == 0)
    actions = np.stack([np.asarray(a) for a in ep["action"]])
    states = np.stack([np.asarray(s) for s in ep["observation.state"]])
    names = ds.features["action"]["names"]
    reached = []
    try:
        for a in actions:
            t = time.perf_counter()
            rgw.send_action(dict(zip(names, a.tolist(), strict=True)))
            obs = rgw.get_observation()
            reached.append([obs[n] for n in names[:20]])
            time.sleep(max(0.0, 1.0 / ds.fps - (time.perf_counter() - t)))
    finally:
        rgw.disconnect()
    # the right arm's joints, the ones the episode moves: what the robot reached at each
    # frame against what the episode recorded at that frame
    err = np.abs(np.asarray(reached)[:, 13:20] - states[:, 13:20])
    print(
        f"replay of episode 0 through lerobot_robot_rgw: {len(actions)} frames, right-arm "
        f"joint error median {np.median(err):.4f} rad, p95 {np.percentile(err, 95):.4f} rad, "
        f"max {err.max():.4f} rad"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

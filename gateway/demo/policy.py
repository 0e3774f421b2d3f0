"""Policies for ACT mode: what ``rgw act run --policy`` loads, and ACT's temporal
ensembling of action chunks.

A policy is a callable from an observation to an action chunk: the observation is a
dict as LeRobot's policies see one (``observation.state``: the layout's vector,
``observation.images.NAME``: H x W x 3 uint8, ``task``, ``frame_index``,
``timestamp``), the chunk an array of shape (k, N) (or (N,), one action), the actions
of this frame and the k - 1 after it; ``None`` ends the run (a replay at its end).
``--policy`` is ``MODULE:CALLABLE`` (an importable callable; a class or factory is
called with no arguments first if the name ends in ``()``), or a folder: a LeRobot
dataset (its episode replayed, :class:`Replay`), or a LeRobot pretrained policy
(``config.json`` + ``model.safetensors``), which needs lerobot installed.

Temporal ensembling is ACT's (Zhao et al. 2023; lerobot's ``ACTTemporalEnsembler``):
every chunk's prediction for the current frame is kept, and the action sent is their
average weighted by ``exp(-coeff * i)``, ``i = 0`` for the oldest, coeff 0.01.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

Observation = dict[str, Any]
Chunk = npt.NDArray[np.float64]
Policy = Callable[[Observation], Any]
#: ACT's temporal ensembling coefficient (lerobot's ``temporal_ensemble_coeff``)
ENSEMBLE_COEFF: Final = 0.01


class PolicyError(ValueError):
    """A policy cannot be loaded or gave a chunk that breaks a rule (the message says)."""


class Replay:
    """Episode ``episode`` of the LeRobot dataset in ``root`` as a policy: at frame f
    the chunk of the recorded actions f .. f + chunk - 1; past the end, None."""

    def __init__(self, root: Path, episode: int = 0, chunk: int = 10) -> None:
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        info_path = Path(root) / "meta" / "info.json"
        try:
            info = json.loads(info_path.read_text())
        except (OSError, ValueError) as e:
            raise PolicyError(f"{root}: not a LeRobot dataset ({e})") from e
        if not 0 <= episode < info.get("total_episodes", 0):
            raise PolicyError(
                f"episode must be in [0, {info.get('total_episodes', 0)}), got {episode}"
            )
        if chunk < 1:
            raise PolicyError(f"chunk must be >= 1, got {chunk}")
        eps = pq.read_table(Path(root) / "meta/episodes/chunk-000/file-000.parquet")
        row = eps.filter(pc.equal(eps.column("episode_index"), episode)).to_pylist()[0]
        path = Path(root) / info["data_path"].format(
            chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
        )
        data = pq.read_table(path)
        data = data.filter(pc.equal(data.column("episode_index"), episode))
        self.actions = np.stack(data.column("action").to_numpy(zero_copy_only=False)).astype(float)
        self.names: list[str] = info["features"]["action"]["names"]
        self.fps: int = info["fps"]
        self.chunk = chunk

    def __len__(self) -> int:
        return len(self.actions)

    def __call__(self, obs: Observation) -> Chunk | None:
        f = int(obs["frame_index"])
        if f >= len(self.actions):
            return None
        return self.actions[f : f + self.chunk]


def load(spec: str, episode: int = 0) -> Policy:
    """The policy ``spec`` names (see the module's docstring)."""
    path = Path(spec)
    if path.is_dir():
        if (path / "meta" / "info.json").exists():
            return Replay(path, episode)
        if (path / "config.json").exists():
            return _lerobot_policy(path)
        raise PolicyError(f"{spec}: a folder with neither meta/info.json nor config.json")
    module, sep, name = spec.partition(":")
    if not sep or not module or not name:
        raise PolicyError(
            f"--policy is a folder or MODULE:CALLABLE, got {spec!r} (no such folder either)"
        )
    call = name.endswith("()")
    try:
        obj: Any = importlib.import_module(module)
        for part in name.removesuffix("()").split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as e:
        raise PolicyError(f"--policy {spec}: {e}") from e
    if call:
        obj = obj()
    if not callable(obj):
        raise PolicyError(f"--policy {spec} is not callable")
    return obj  # type: ignore[no-any-return]


def _lerobot_policy(path: Path) -> Policy:
    """A LeRobot pretrained policy (lerobot installed: Python >= 3.12, torch)."""
    try:
        import torch
        from lerobot.policies.factory import get_policy_class
    except ImportError as e:
        raise PolicyError(
            f"{path} is a LeRobot pretrained policy: it needs lerobot installed (Python >= 3.12; "
            f"docs/lerobot.md), which this environment lacks ({e.name})"
        ) from e
    kind = json.loads((path / "config.json").read_text()).get("type", "act")
    policy = get_policy_class(kind).from_pretrained(str(path))
    policy.eval()

    def call(obs: Observation) -> Chunk:
        batch: dict[str, Any] = {"task": [obs.get("task", "")]}
        for k, v in obs.items():
            if k == "observation.state":
                batch[k] = torch.as_tensor(v, dtype=torch.float32)[None]
            elif k.startswith("observation.images."):
                img = torch.as_tensor(v).permute(2, 0, 1).float() / 255.0
                batch[k] = img[None]
        with torch.no_grad():
            chunk = policy.predict_action_chunk(batch)
        return np.asarray(chunk[0].cpu().numpy(), dtype=float)

    return call


class Ensembler:
    """ACT's temporal ensembling of the chunks given at successive frames."""

    def __init__(self, size: int, coeff: float = ENSEMBLE_COEFF) -> None:
        self.size, self.coeff = size, coeff
        self._pending: list[tuple[int, Chunk]] = []  # (first frame, chunk), oldest first
        self.frame = 0

    def check(self, chunk: Any) -> Chunk:
        a = np.asarray(chunk, dtype=float)
        if a.ndim == 1:
            a = a[None]
        if a.ndim != 2 or a.shape[1] != self.size or a.shape[0] < 1:
            raise PolicyError(
                f"a policy returns (k, {self.size}) actions (or ({self.size},)), got {a.shape}"
            )
        if not np.isfinite(a).all():
            raise PolicyError("a policy's actions must be finite")
        return a

    def step(self, chunk: Any) -> Chunk:
        """This frame's action, from the chunk given now and the earlier ones."""
        t = self.frame
        self._pending.append((t, self.check(chunk)))
        self._pending = [(f, c) for f, c in self._pending if t - f < len(c)]
        preds = np.stack([c[t - f] for f, c in self._pending])
        w = np.exp(-self.coeff * np.arange(len(preds)))
        self.frame += 1
        return np.asarray((w[:, None] * preds).sum(axis=0) / w.sum())

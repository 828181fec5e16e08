"""Resumable TD3 checkpoints without pickle-that-runs-code.

A checkpoint folder holds ``weights.safetensors`` (actor, critics and their targets),
``optim.pt`` (optimizer state, read back with ``torch.load(weights_only=True)``, which only
rebuilds tensors and plain containers), ``replay.npz`` (the replay buffer's filled part) and
``state.json`` (step counters, wall time, best evaluation). It is written to a temporary folder
and renamed, so a run killed mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from stable_baselines3 import TD3

_BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_checkpoint(model: TD3, folder: Path, state: dict) -> None:
    """Write ``model``'s weights, optimizers, replay buffer and ``state`` to ``folder`` atomically."""
    folder = Path(folder)
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    weights = {k: v.detach().contiguous().clone() for k, v in model.policy.state_dict().items()}
    save_file(weights, str(tmp / "weights.safetensors"))
    torch.save(
        {"actor": model.actor.optimizer.state_dict(), "critic": model.critic.optimizer.state_dict()},
        tmp / "optim.pt",
    )
    buf = model.replay_buffer
    size = buf.buffer_size if buf.full else buf.pos
    np.savez(tmp / "replay.npz", pos=buf.pos, full=buf.full, **{f: getattr(buf, f)[:size] for f in _BUFFER_FIELDS})
    state = {**state, "num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates)}
    (tmp / "state.json").write_text(json.dumps(state, indent=2))
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    tmp.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


def load_checkpoint(model: TD3, folder: Path) -> dict:
    """Restore a checkpoint into a freshly built ``model`` of the same shape; return its state."""
    folder = Path(folder)
    model.policy.load_state_dict(load_file(str(folder / "weights.safetensors")))
    optim = torch.load(folder / "optim.pt", weights_only=True)
    model.actor.optimizer.load_state_dict(optim["actor"])
    model.critic.optimizer.load_state_dict(optim["critic"])
    buf = model.replay_buffer
    with np.load(folder / "replay.npz", allow_pickle=False) as data:
        size = len(data["rewards"])
        for f in _BUFFER_FIELDS:
            getattr(buf, f)[:size] = data[f]
        buf.pos, buf.full = int(data["pos"]), bool(data["full"])
    state = json.loads((folder / "state.json").read_text())
    model.num_timesteps = state["num_timesteps"]
    model._n_updates = state["n_updates"]
    return state

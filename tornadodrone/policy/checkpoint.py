"""Resumable TD3 checkpoints without pickle-that-runs-code.

A checkpoint folder holds ``weights.safetensors`` (actor, critics and their targets),
``optim.pt`` (optimizer state, read back with ``torch.load(weights_only=True)``, which only
rebuilds tensors and plain containers), ``replay.npz`` (the replay buffer's filled part) and
``state.json`` (step counters, wall time, best evaluation). It is written to a temporary folder
and renamed, so a run killed mid-write leaves the previous checkpoint intact: either
``checkpoint/`` or, killed between the two renames, ``checkpoint.old/``, which
:func:`restore_checkpoint` falls back to.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from stable_baselines3 import TD3

from tornadodrone import jsonfile
from tornadodrone.errors import BadInputError, writing

_BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
_FILES = ("weights.safetensors", "optim.pt", "replay.npz", "state.json")


class CheckpointError(BadInputError):
    """A checkpoint that cannot be restored; the message names the file (exit 2)."""


class Checkpoint(NamedTuple):
    """A checkpoint read into memory and checked, before any of it touches a model."""

    folder: Path
    weights: dict[str, torch.Tensor]
    optim: dict[str, Any]
    replay: dict[str, np.ndarray]
    state: dict[str, Any]


def save_checkpoint(model: TD3, folder: Path, state: dict) -> None:
    """Write ``model``'s weights, optimizers, replay buffer and ``state`` to ``folder`` atomically."""
    with writing(Path(folder).with_name(Path(folder).name + ".tmp")):
        _save_checkpoint(model, Path(folder), state)


def _save_checkpoint(model: TD3, folder: Path, state: dict) -> None:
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


def _read_file(path: Path, reader):
    """``reader(path)``, with any failure (a missing, truncated or foreign file) as a CheckpointError naming it."""
    if not path.is_file():  # a pipe or a device in its place would block the read
        raise CheckpointError(f"{path}: {'not a regular file' if path.exists() else 'missing from the checkpoint'}")
    try:
        return reader(path)
    except Exception as exc:  # noqa: BLE001 - torch, numpy, zipfile and safetensors each raise their own
        first = str(exc).splitlines()[0][:100] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path}: corrupt checkpoint file ({first})") from None


def _read_replay(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        replay = {f: data[f] for f in (*_BUFFER_FIELDS, "pos", "full")}
    n = len(replay["rewards"])
    if any(len(replay[f]) != n for f in _BUFFER_FIELDS):
        raise ValueError("buffer fields differ in length")
    return replay


def _read_state(path: Path) -> dict[str, Any]:
    state = jsonfile.loads(path.read_text())
    if not isinstance(state, dict):
        raise ValueError("not a JSON object")
    for key in ("num_timesteps", "n_updates"):
        if not _is_count(state.get(key)):
            raise ValueError(f"{key} is not a count")
    for key in ("last_eval_step", "best_eval_step"):  # None: no evaluation yet
        if state.get(key) is not None and not _is_count(state[key]):
            raise ValueError(f"{key} is not a step count")
    for key in ("wall_s", "best_eval_success", "best_eval_offset_cm", "last_eval_success"):
        value = state.get(key, 0.0)
        if isinstance(value, bool) or not isinstance(value, int | float) or (key == "wall_s" and math.isnan(value)):
            raise ValueError(f"{key} is not a number")  # the evaluation figures may be NaN before any evaluation
    return state


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 10**12


def read_checkpoint(folder: Path) -> Checkpoint:
    """Read every file of the checkpoint in ``folder``; raise :class:`CheckpointError` naming a bad one."""
    folder = Path(folder)
    weights = _read_file(folder / "weights.safetensors", lambda p: load_file(str(p)))
    optim = _read_file(folder / "optim.pt", lambda p: torch.load(p, weights_only=True))
    if not isinstance(optim, dict) or not {"actor", "critic"} <= set(optim):
        raise CheckpointError(f"{folder / 'optim.pt'}: corrupt checkpoint file (no actor/critic optimizer state)")
    replay = _read_file(folder / "replay.npz", _read_replay)
    state = _read_file(folder / "state.json", _read_state)
    return Checkpoint(folder, weights, optim, replay, state)


def find_checkpoint(run_dir: Path) -> Checkpoint:
    """The run's checkpoint: ``checkpoint/`` if intact, else ``checkpoint.old/`` (a kill between renames).

    Raises:
        CheckpointError: neither is intact; the message names the first bad file.
    """
    run_dir = Path(run_dir)
    current, old = run_dir / "checkpoint", run_dir / "checkpoint.old"
    if not current.exists() and not old.exists():
        raise CheckpointError(f"{run_dir}: no checkpoint to resume (expected {current / 'state.json'})")
    first_error = None
    for folder in (current, old):
        if not folder.exists():
            continue
        try:
            return read_checkpoint(folder)
        except CheckpointError as exc:
            first_error = first_error or exc
    raise first_error


def apply_checkpoint(model: TD3, ckpt: Checkpoint) -> dict:
    """Restore a read checkpoint into a freshly built ``model`` of the same shape; return its state."""
    try:
        model.policy.load_state_dict(ckpt.weights)
        model.actor.optimizer.load_state_dict(ckpt.optim["actor"])
        model.critic.optimizer.load_state_dict(ckpt.optim["critic"])
    except (RuntimeError, ValueError, KeyError) as exc:
        first = str(exc).splitlines()[0][:100]
        raise CheckpointError(f"{ckpt.folder}: does not fit this run's network ({first})") from None
    buf = model.replay_buffer
    size = len(ckpt.replay["rewards"])
    pos, full = ckpt.replay["pos"], ckpt.replay["full"]
    if pos.shape != () or full.shape != () or pos.dtype.kind not in "iu" or full.dtype.kind != "b":
        raise CheckpointError(f"{ckpt.folder / 'replay.npz'}: pos and full are not a count and a flag")
    if size > buf.buffer_size or not 0 <= int(pos) < max(buf.buffer_size, 1) or (not bool(full) and int(pos) != size):
        raise CheckpointError(f"{ckpt.folder / 'replay.npz'}: pos {int(pos)} and {size} transitions do not fit "
                              f"this run's replay buffer of {buf.buffer_size}")  # fmt: skip
    try:
        for f in _BUFFER_FIELDS:
            getattr(buf, f)[:size] = ckpt.replay[f]
    except ValueError:
        raise CheckpointError(f"{ckpt.folder / 'replay.npz'}: does not fit this run's replay buffer") from None
    buf.pos, buf.full = int(ckpt.replay["pos"]), bool(ckpt.replay["full"])
    model.num_timesteps = ckpt.state["num_timesteps"]
    model._n_updates = ckpt.state["n_updates"]
    return ckpt.state


def load_checkpoint(model: TD3, folder: Path) -> dict:
    """Read and restore the checkpoint in ``folder`` into ``model``; return its state."""
    return apply_checkpoint(model, read_checkpoint(folder))

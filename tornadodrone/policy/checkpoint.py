"""Resumable TD3 checkpoints, without pickle.

A checkpoint folder holds ``weights.safetensors`` (actor, critics and their targets),
``optim.safetensors`` (the two Adam optimizers: their per-parameter tensors, named
``<actor|critic>.<param index>.<field>``, and as JSON metadata their param groups and any
non-tensor per-parameter values), ``replay.npz`` (the replay buffer's filled part, read with
``allow_pickle=False``) and ``state.json`` (step counters, wall time, best evaluation). It is
written to a temporary folder and renamed, so a run killed mid-write leaves the previous
checkpoint intact: either ``checkpoint/`` or, killed between the two renames,
``checkpoint.old/``, which :func:`find_checkpoint` falls back to.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from stable_baselines3 import TD3

from tornadodrone import jsonfile
from tornadodrone.errors import BadInputError, why_not_a_file, writing
from tornadodrone.policy.actor import write_safetensors

_BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
_OPTIMIZERS = ("actor", "critic")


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
    if not _finite(weights):
        shutil.rmtree(tmp, ignore_errors=True)  # the last good checkpoint stays
        raise CheckpointError(f"{folder}: not written: the network's weights are NaN or inf (training diverged)")
    write_safetensors(save_file, weights, tmp / "weights.safetensors")
    tensors, meta = _flatten_optimizers({"actor": model.actor.optimizer.state_dict(),
                                         "critic": model.critic.optimizer.state_dict()})  # fmt: skip
    write_safetensors(save_file, tensors, tmp / "optim.safetensors", metadata=meta)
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


def _flatten_optimizers(states: dict[str, dict]) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """Optimizer ``state_dict()``s as safetensors tensors and string metadata (JSON)."""
    tensors: dict[str, torch.Tensor] = {}
    meta: dict[str, str] = {}
    for name, sd in states.items():
        scalars = {}
        for index, entry in sd["state"].items():
            for field, value in entry.items():
                if isinstance(value, torch.Tensor):
                    tensors[f"{name}.{index}.{field}"] = value.detach().contiguous().clone()
                else:
                    scalars[f"{index}.{field}"] = value
        meta[f"{name}.param_groups"] = json.dumps(sd["param_groups"])
        meta[f"{name}.scalars"] = json.dumps(scalars)
    return tensors, meta


def _read_optimizers(path: Path) -> dict[str, dict]:
    """The optimizer ``state_dict()``s :func:`_flatten_optimizers` wrote to ``path``; ValueError if malformed."""
    with safe_open(str(path), "pt") as f:
        meta = f.metadata() or {}
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 - safe_open has keys(), not iteration
    out: dict[str, dict] = {}
    for name in _OPTIMIZERS:
        if f"{name}.param_groups" not in meta or f"{name}.scalars" not in meta:
            raise ValueError(f"no {name} optimizer state")
        groups, scalars = jsonfile.loads(meta[f"{name}.param_groups"]), jsonfile.loads(meta[f"{name}.scalars"])
        if not (isinstance(groups, list) and all(isinstance(g, dict) for g in groups) and isinstance(scalars, dict)):
            raise ValueError(f"{name} optimizer metadata is not param groups and values")
        state: dict[int, dict[str, Any]] = {}
        entries = [(k.split(".", 2)[1:], t) for k, t in tensors.items() if k.startswith(f"{name}.")]
        entries += [(k.split(".", 1), v) for k, v in scalars.items()]
        for key, value in entries:
            if len(key) != 2 or not key[0].isdigit():
                raise ValueError(f"{name} optimizer entry {'.'.join(key)!r} is not <param index>.<field>")
            state.setdefault(int(key[0]), {})[key[1]] = value
        out[name] = {"state": state, "param_groups": groups}
    return out


def _read_file(path: Path, reader):
    """``reader(path)``, with any failure (a missing, truncated or foreign file) as a CheckpointError naming it."""
    if not path.is_file():  # a pipe or a device in its place would block the read
        raise CheckpointError(f"{path}: {why_not_a_file(path, 'missing from the checkpoint')}")
    try:
        return reader(path)
    except Exception as exc:  # noqa: BLE001 - numpy, zipfile, JSON and safetensors each raise their own
        first = str(exc).splitlines()[0][:100] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path}: corrupt checkpoint file ({first})") from None


def _read_replay(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        replay = {f: data[f] for f in (*_BUFFER_FIELDS, "pos", "full")}
    n = len(replay["rewards"])
    if any(len(replay[f]) != n for f in _BUFFER_FIELDS):
        raise ValueError("buffer fields differ in length")
    for f in _BUFFER_FIELDS:  # one NaN transition turns every weight NaN within a few updates
        if replay[f].dtype.kind not in "fiub":
            raise ValueError(f"{f} is not numbers ({replay[f].dtype})")
        if replay[f].dtype.kind == "f" and not np.isfinite(replay[f]).all():
            raise ValueError(f"{f} holds NaN or inf")
    return replay


def _finite(weights: dict[str, torch.Tensor]) -> bool:
    """Whether every floating-point tensor of a state dict is free of NaN and inf."""
    return all(bool(torch.isfinite(v).all()) for v in weights.values() if v.is_floating_point())


def _read_weights(path: Path) -> dict[str, torch.Tensor]:
    weights = load_file(str(path))
    if not _finite(weights):
        raise ValueError("a weight is NaN or inf")
    return weights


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
    weights = _read_file(folder / "weights.safetensors", _read_weights)
    if (folder / "optim.pt").exists() and not (folder / "optim.safetensors").exists():
        raise CheckpointError(f"{folder}: an older tornadodrone's checkpoint (optim.pt, a pickle); this version "
                              "resumes from optim.safetensors only: train the run again")  # fmt: skip
    optim = _read_file(folder / "optim.safetensors", _read_optimizers)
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

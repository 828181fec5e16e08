"""A deterministic MLP actor stored as safetensors: loading a file runs no code.

File layout: tensors ``layer{k}.weight`` (out, in) and ``layer{k}.bias`` (out,) float32,
hidden layers ReLU, output tanh (SB3's TD3 actor); metadata (strings): ``format``
(``tornadodrone-actor/1``), ``obs_dim``, ``act_dim``, ``action_scale_m``, ``policy_hz``,
``observation_layout`` and ``profile`` (the YAML of the profile that trained it) plus free-form
``card`` JSON. This module reads the network only; :class:`tornadodrone.policy.agent.Agent`
reads (and requires) what the actor was trained with.
"""

from __future__ import annotations

import errno
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load, save_file

from tornadodrone import jsonfile
from tornadodrone.errors import BadInputError, why_not_a_file, written_whole
from tornadodrone.profiles import MAX_RATE_HZ, ProfileError, parse_profile_text

FORMAT = "tornadodrone-actor/1"


class PolicyError(BadInputError):
    """A policy file that cannot be used; the message is one line naming the file."""



def write_safetensors(save: Callable[..., None], tensors: dict, path: Path, **kwargs: Any) -> None:
    """``save(tensors, path, **kwargs)`` (safetensors' numpy or torch ``save_file``) through
    :func:`~tornadodrone.errors.written_whole`, so that a full disk never leaves a cut file where a good one was.

    Raises:
        OSError: naming ``path`` (safetensors raises its own error, naming no file, for a failed write).
    """
    with written_whole(path) as tmp:
        try:
            save(tensors, str(tmp), **kwargs)
        except Exception as exc:
            if type(exc).__name__ != "SafetensorError":
                raise
            found = re.search(r"os error (\d+)", str(exc))
            code = int(found.group(1)) if found else errno.EIO
            raise OSError(code, os.strerror(code)) from None


class MlpActor:
    """``act(obs (n, obs_dim)) -> action (n, act_dim)`` in [-1, 1]; one observation works too."""

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], meta: dict[str, str]) -> None:
        self.weights = [(np.ascontiguousarray(w.T, np.float32), b.astype(np.float32)) for w, b in weights]
        # Inference runs in float64 and rounds to float32 at the end: float32 matrix products come out
        # differently on each BLAS kernel (OpenBLAS picks one per CPU), and a closed loop amplifies
        # that (v1 agent, CMPL, 4 episodes: touchdowns 0.4 cm apart between two kernels).
        self._weights64 = [(w.astype(np.float64), b.astype(np.float64)) for w, b in self.weights]
        self.meta = meta
        self.obs_dim = int(meta["obs_dim"])
        self.act_dim = int(meta["act_dim"])

    def act(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32).astype(np.float64)
        single = x.ndim == 1
        x = x.reshape(-1, self.obs_dim)
        last = len(self._weights64) - 1
        for k, (wt, b) in enumerate(self._weights64):
            x = x @ wt
            x += b
            if k < last:
                np.maximum(x, 0.0, out=x)
        np.tanh(x, out=x)
        out = x.astype(np.float32)
        return out[0] if single else out

    def save(self, path: str | Path) -> None:
        """Write the actor to ``path``; :class:`PolicyError`, writing nothing, if a weight is NaN or inf (a
        diverged training must not replace a good actor file with one that cannot fly)."""
        if not all(np.isfinite(w).all() and np.isfinite(b).all() for w, b in self.weights):
            raise PolicyError(f"{path}: not written: the actor's weights are NaN or inf (training diverged)")
        tensors = {}
        for k, (wt, b) in enumerate(self.weights):
            tensors[f"layer{k}.weight"] = np.ascontiguousarray(wt.T)
            tensors[f"layer{k}.bias"] = b
        write_safetensors(save_file, tensors, Path(path), metadata={**self.meta, "format": FORMAT})

    @classmethod
    def load(cls, path: str | Path) -> MlpActor:
        """Read and validate an actor file; raise :class:`PolicyError` (one line, naming the file) if unusable.

        Checked before anything flies: the file is a safetensors file of at most 64 MiB; the
        metadata has ``format``, ``obs_dim``, ``act_dim`` (integers 1-4096), ``policy_hz`` (an
        integer 1-10000), ``action_scale_m`` (0 < scale <= 1 m), a ``profile`` that is a valid
        profile and a ``card`` that is a JSON object; the tensors are 1-16 float layers whose
        shapes chain from ``obs_dim`` to ``act_dim``, every weight finite with ``|w| <= 1e6``,
        and the actor's output on probe observations in [-1, 1]^obs_dim is finite.
        """
        path = Path(path)
        if path.is_dir():
            raise PolicyError(f"{path}: is a folder, not a policy file")
        if not path.is_file():  # a pipe or a device would block the read, or never end
            raise PolicyError(f"{path}: {why_not_a_file(path, 'policy file not found')}")
        try:
            with path.open("rb") as f:
                raw = f.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise PolicyError(f"{path}: cannot read policy ({exc.strerror or exc})") from None
        if len(raw) > MAX_FILE_BYTES:
            raise PolicyError(f"{path}: larger than {MAX_FILE_BYTES >> 20} MiB: not an actor file")
        try:
            tensors, meta = _read_safetensors(raw)
        except PolicyError as exc:
            raise PolicyError(f"{path}: not a readable safetensors policy ({exc})") from None
        try:
            _check_meta(meta)
            weights = _layers(tensors)
            actor = cls(weights, meta)
            _check_outputs(actor)
        except PolicyError as exc:
            raise PolicyError(f"{path}: {exc}") from None
        return actor

    @property
    def card(self) -> dict:
        return jsonfile.loads(self.meta.get("card", "{}"))


def random_actor(
    hidden: tuple[int, ...] = (64, 64), obs_dim: int = 15, act_dim: int = 3, seed: int = 0, meta: dict | None = None
) -> MlpActor:
    """An untrained actor with He-initialised weights (for tests and as a floor to beat).

    Its metadata names dimensions only; ``meta`` adds the rest (``training_meta`` gives what an
    :class:`~tornadodrone.policy.agent.Agent` needs).
    """
    rng = np.random.default_rng(seed)
    sizes = (obs_dim, *hidden, act_dim)
    weights = [
        (rng.normal(0, np.sqrt(2 / i), (o, i)).astype(np.float32), np.zeros(o, np.float32))
        for i, o in zip(sizes[:-1], sizes[1:], strict=True)
    ]
    return MlpActor(weights, {"obs_dim": str(obs_dim), "act_dim": str(act_dim), **(meta or {})})


MAX_FILE_BYTES = 64 << 20  # the bundled actor is ~0.3 MiB; a 16 x 4096-wide net is ~1 GiB, so 64 MiB is ample
MAX_DIM = 4096  # observation, action and hidden widths
MAX_LAYERS = 16
MAX_ABS_WEIGHT = 1e6  # trained weights are O(10); far larger ones overflow float32 activations
_SHORT_META = ("format", "obs_dim", "act_dim", "action_scale_m", "policy_hz")
_MAX_META_CHARS = {"profile": 1 << 20, "card": 1 << 16, "guidance": 1 << 12}  # every other value: 64 characters


def _read_safetensors(raw: bytes) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Tensors and ``__metadata__`` of a safetensors file held in memory (no file read twice)."""
    if len(raw) < 8:
        raise PolicyError("shorter than a safetensors header")
    n = int.from_bytes(raw[:8], "little")
    if n > len(raw) - 8:
        raise PolicyError("header longer than the file")
    try:
        header = jsonfile.loads(raw[8 : 8 + n].decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise PolicyError("header is not JSON") from None
    if not isinstance(header, dict):
        raise PolicyError("header is not a JSON object")
    meta = header.get("__metadata__") or {}
    if not isinstance(meta, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in meta.items()):
        raise PolicyError("metadata is not a map of strings")
    try:
        tensors = load(raw)
    except Exception as exc:  # noqa: BLE001 - the Rust reader raises SafetensorError, and a few builtins
        raise PolicyError(_one_line(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)) from None
    return tensors, meta


def _one_line(text: str, limit: int = 100) -> str:
    clean = "".join(c if c.isprintable() else "?" for c in text)
    return clean if len(clean) <= limit else clean[: limit - 3] + "..."


_DECIMAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")  # as str(float) writes it: no "_", "inf", " "


def meta_float(text: str) -> float:
    """A metadata number as we write it (``str(float)``), NaN for anything else: Python's ``float`` also
    reads ``"0_1"`` as 1.0 and ``" 1"`` as 1.0, which no export writes."""
    return float(text) if _DECIMAL.fullmatch(text) else float("nan")


def _meta_int(meta: dict[str, str], key: str, lo: int, hi: int) -> int:
    text = meta.get(key)
    if text is None:
        raise PolicyError(f"metadata lacks {key}")
    if not (text.isascii() and text.isdigit()) or not lo <= int(text) <= hi:
        raise PolicyError(f"metadata {key} must be an integer in [{lo}, {hi}], got {_one_line(text, 40)!r}")
    return int(text)


def _check_meta(meta: dict[str, str]) -> None:
    """Raise :class:`PolicyError` unless the metadata strings are what :meth:`MlpActor.load` documents."""
    if meta.get("format") != FORMAT:
        got = _one_line(str(meta.get("format")), 40)
        raise PolicyError(f"not a TornadoDrone actor (format {got!r}, want {FORMAT!r})")
    for key, value in meta.items():
        limit = _MAX_META_CHARS.get(key, 64)
        if len(value) > limit or len(key) > 64:
            raise PolicyError(f"metadata {_one_line(key, 40)!r} longer than {limit} characters")
        if key in _SHORT_META and not value.isprintable():
            raise PolicyError(f"metadata {key} holds control characters")
    _meta_int(meta, "obs_dim", 1, MAX_DIM)
    _meta_int(meta, "act_dim", 1, MAX_DIM)
    _meta_int(meta, "policy_hz", 1, MAX_RATE_HZ)
    if "action_scale_m" not in meta:
        raise PolicyError("metadata lacks action_scale_m")
    scale = meta_float(meta["action_scale_m"])
    if not 0 < scale <= 1:  # also false for NaN
        raise PolicyError(f"metadata action_scale_m must be in (0, 1] m, got {_one_line(meta['action_scale_m'], 40)!r}")
    try:
        card = jsonfile.loads(meta.get("card", "{}"))
    except ValueError:
        raise PolicyError("metadata card is not JSON") from None
    if not isinstance(card, dict):
        raise PolicyError("metadata card is not a JSON object")
    if "profile" in meta:
        try:
            parse_profile_text(meta["profile"], "embedded profile")
        except ProfileError as exc:
            raise PolicyError(f"metadata {exc}") from None


def _layers(tensors: dict[str, np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[(weight (out, in), bias (out,)), ...]`` from ``layer{k}.weight``/``.bias``; shapes and values checked."""
    n = len(tensors) // 2
    expected = {f"layer{k}.{part}" for k in range(n) for part in ("weight", "bias")}
    if set(tensors) != expected or not 1 <= n <= MAX_LAYERS:
        names = ", ".join(sorted(tensors)[:6]) or "none"
        raise PolicyError(f"tensors must be layer0..layer{{k}}.weight/.bias, 1-{MAX_LAYERS} layers; got {names}")
    weights = []
    for k in range(n):
        w, b = tensors[f"layer{k}.weight"], tensors[f"layer{k}.bias"]
        if not (np.issubdtype(w.dtype, np.floating) and np.issubdtype(b.dtype, np.floating)):
            raise PolicyError(f"layer{k} is {w.dtype}/{b.dtype}, not float")
        if w.ndim != 2 or b.shape != (w.shape[0],) or not 1 <= min(w.shape) <= max(w.shape) <= MAX_DIM:
            raise PolicyError(f"layer{k} has inconsistent shapes {w.shape} and {b.shape}")
        if weights and weights[-1][0].shape[0] != w.shape[1]:
            raise PolicyError(f"layer{k} input {w.shape[1]} does not match the previous output")
        if not (np.isfinite(w).all() and np.isfinite(b).all()):
            raise PolicyError(f"layer{k} contains NaN or inf")
        if max(float(np.abs(w).max()), float(np.abs(b).max())) > MAX_ABS_WEIGHT:  # as floats: 1e6 overflows f16
            raise PolicyError(f"layer{k} has weights beyond +-{MAX_ABS_WEIGHT:g}")
        weights.append((w, b))
    return weights


def _check_outputs(actor: MlpActor) -> None:
    """Shapes match the metadata, and actions on probe observations (0, +-1, random in [-1, 1]) are finite."""
    w_in, w_out = actor.weights[0][0], actor.weights[-1][0]
    if w_in.shape[0] != actor.obs_dim or w_out.shape[1] != actor.act_dim:
        raise PolicyError(f"layers do not map {actor.obs_dim} observations to {actor.act_dim} actions")
    rng = np.random.default_rng(0)
    probes = np.vstack([np.zeros(actor.obs_dim), np.ones(actor.obs_dim), -np.ones(actor.obs_dim),
                        rng.uniform(-1, 1, (13, actor.obs_dim))])  # fmt: skip
    with np.errstate(all="ignore"):
        if not np.isfinite(actor.act(probes)).all():
            raise PolicyError("actions on observations in [-1, 1] are not finite (weights overflow)")

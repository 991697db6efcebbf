"""Bring your own trainer: export an MLP through the trainer's exporter (``trainer::export``)."""

from __future__ import annotations

import os
from typing import Optional, Sequence, Union

import numpy as np

from . import _core


def export_mlp(
    weights: Sequence,
    biases: Sequence,
    log_std: Optional[Sequence[float]] = None,
    out: Union[str, "os.PathLike[str]"] = "model.bin",
    quantize: str = "int8",
    calibration_obs: Union[None, int, np.ndarray] = None,
    format_version: int = 3,
) -> int:
    """Writes a runtime model blob for a tanh MLP and returns its size in bytes.

    ``weights[k]``: shape ``(outputs, inputs)`` (PyTorch ``nn.Linear.weight``), the first
    ``(h1, OBS_DIM)`` (the observation of encoder ``ENCODER_VERSION``), the last
    ``(4, h_last)``; ``biases[k]``: ``(outputs,)``. Lists, NumPy
    arrays or anything ``np.asarray`` takes (detach torch tensors first). Tanh after every
    layer but the last, which gives the 4 action means (the runtime clamps them to [-1, 1]).
    ``quantize``: ``"int8"`` or ``"none"`` (f32). ``calibration_obs`` (int8 only): an
    ``(n, OBS_DIM)`` array of observations to round the weights against (GPTQ-style), or an
    int ``n`` to record ``n`` as ``trainer export --calibration-obs n`` does, or None for
    plain rounding. ``format_version``: 3 (the default), or 2 or 1 for runtimes built before
    those (the same actions). ``log_std`` is kept for the shape check only (blobs are
    deterministic).
    The blob is written atomically and loads in ``trainer inspect``, ``trainer eval
    --policy X.bin`` and ``firmware-sim run --model X.bin``.
    """
    ws = [np.ascontiguousarray(np.asarray(w, dtype=np.float32)) for w in weights]
    bs = [np.ascontiguousarray(np.asarray(b, dtype=np.float32).reshape(-1)) for b in biases]
    for k, w in enumerate(ws):
        if w.ndim != 2:
            raise ValueError(f"weights[{k}] must be 2-D (outputs, inputs), got shape {w.shape}")
    ls = [0.0] * _core.ACTION_DIM if log_std is None else [float(v) for v in np.asarray(log_std).reshape(-1)]
    obs = None
    count = 0
    if isinstance(calibration_obs, (int, np.integer)):
        count = int(calibration_obs)
    elif calibration_obs is not None:
        obs = np.ascontiguousarray(np.asarray(calibration_obs, dtype=np.float32))
        if obs.ndim != 2:
            raise ValueError(f"calibration_obs must be (n, {_core.OBS_DIM})")
    return _core.export_mlp(ws, bs, ls, os.fspath(out), quantize, obs, count, int(format_version))


def export_sb3(model, out, quantize: str = "int8", calibration_obs=None) -> int:
    """Exports a Stable-Baselines3 PPO/A2C ``MlpPolicy`` with tanh activations.

    Takes ``policy.mlp_extractor.policy_net``'s Linear layers and ``policy.action_net``;
    the actor must not share layers with the critic (SB3's default ``net_arch``) and must
    use ``activation_fn=torch.nn.Tanh`` (SB3's default for PPO).
    """
    import torch

    pol = model.policy
    if pol.activation_fn is not torch.nn.Tanh:
        raise ValueError("the runtime's MLP uses tanh: train with activation_fn=torch.nn.Tanh")
    if list(pol.mlp_extractor.shared_net) if hasattr(pol.mlp_extractor, "shared_net") else []:
        raise ValueError("shared actor/critic layers are not supported")
    linears = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    linears.append(pol.action_net)
    weights = [l.weight.detach().cpu().numpy() for l in linears]
    biases = [l.bias.detach().cpu().numpy() for l in linears]
    log_std = pol.log_std.detach().cpu().numpy() if hasattr(pol, "log_std") else None
    return export_mlp(weights, biases, log_std, out=out, quantize=quantize, calibration_obs=calibration_obs)

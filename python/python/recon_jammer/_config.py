"""Scenario and reward arguments shared by the single and the vector env."""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np

from . import _core

RewardArg = Union[None, str, "os.PathLike[str]", Mapping[str, Any]]


def reward_args(reward: RewardArg) -> Tuple[Optional[str], Optional[str]]:
    """``(reward_json, reward_path)`` for the Rust side.

    ``reward`` is None (the defaults), a dict of ``[reward]`` keys (``{"w1": 2.0,
    "approach": "shaped"}``), or a path to a TOML file holding a ``[reward]`` table (a
    training config) or a bare table, as ``trainer eval --config`` reads it.
    """
    if reward is None:
        return None, None
    if isinstance(reward, Mapping):
        return json.dumps(dict(reward)), None
    return None, os.fspath(reward)


def observation_bounds() -> Tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of every observation feature, from the runtime's layout table
    (``_core.observation_layout()``: each feature's offset, width and range)."""
    low = np.full(_core.OBS_DIM, np.nan, dtype=np.float32)
    high = np.full(_core.OBS_DIM, np.nan, dtype=np.float32)
    for f in _core.observation_layout():
        s = slice(f["offset"], f["offset"] + f["width"])
        low[s] = f["low"]
        high[s] = f["high"]
    if np.isnan(low).any() or np.isnan(high).any():
        raise RuntimeError("the observation layout leaves features without a range")
    return low, high


def spaces():
    """Observation and action spaces: the observation's from the runtime's layout table."""
    from gymnasium import spaces as sp

    low, high = observation_bounds()
    obs = sp.Box(low=low, high=high, shape=(_core.OBS_DIM,), dtype=np.float32)
    act = sp.Box(low=-1.0, high=1.0, shape=(_core.ACTION_DIM,), dtype=np.float32)
    return obs, act

"""``ReconJammer-v0``: one mission episode at a time, stepped by ``trainer::env::Env``."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

from . import _core
from ._config import RewardArg, reward_args, spaces


class ReconJammerEnv(gym.Env):
    """The dual-UAV mission of docs/spec.md as a Gymnasium env.

    Observations: ``OBS_DIM`` float32 features (``runtime::encode``, observation encoder
    ``ENCODER_VERSION``), laid out and bounded as ``OBSERVATION_LAYOUT`` (the runtime's
    layout table) says.
    Actions: 4 float32 in [-1, 1]: (turn, speed) of the recon, then of the jammer.

    ``reset(seed=S)`` starts the episode that ``trainer eval --seed S`` flies first; a
    ``reset()`` without a seed after it starts ``S + 1``, ``S + 2``, ... (episode ``i`` of
    ``trainer eval --seed S``). The first unseeded reset draws its seed from ``np_random``.

    ``terminated``: the mission ended (success, detection, shot down, collision, out of
    bounds); ``truncated``: the 500-decision time limit (the Rust env's own split). A
    ``step`` after either raises ``RuntimeError`` until the next ``reset``.
    ``info`` holds the step's events (``recon_exposed``, ``jammer_exposed``, ``dwelled``)
    and, on the last step, ``outcome``, ``is_success`` and ``metrics`` (the episode's
    statistics as ``trainer eval`` computes them).

    ``airframe``: ``"paper"`` (eq. 1) or ``"fixed-wing"`` (the 45-degree bank envelope of
    docs/spec.md section 2a: the turn component is then a bank demand, the speed component
    the commanded airspeed); ``None`` keeps the scenario's own (``paper`` unless its file
    has an ``[airframe]`` table).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str = "paper-3",
        reward: RewardArg = None,
        render_mode: Optional[str] = None,
        render_size: tuple = (600, 600),
        airframe: Optional[str] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: only 'rgb_array' is supported")
        rj, rp = reward_args(reward)
        self._core = _core.Env(scenario, rj, rp, record=render_mode is not None, airframe=airframe)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.observation_space, self.action_space = spaces()
        self.scenario = self._core.scenario_name
        self._last_seed: Optional[int] = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None:
            episode = int(seed)
        elif self._last_seed is not None:
            episode = self._last_seed + 1
        else:
            episode = int(self.np_random.integers(0, 2**63 - 1))
        obs = self._core.reset(episode)
        self._last_seed = episode
        return obs, {"episode_seed": episode, "scenario": self.scenario}

    def step(self, action: Any):
        """One decision. ``action``: 4 numbers, shape ``(4,)`` exactly (any other shape is
        a ``ValueError``, not reshaped: a ``(2, 2)`` array is no action). After the step that
        ended the episode, ``step`` raises ``RuntimeError`` until ``reset()``."""
        if self._core.done():
            raise RuntimeError("step() after the end of the episode: call reset() first")
        if type(action) is not np.ndarray or action.dtype != np.float32:
            action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}, expected {self.action_space.shape}")
        return self._core.step(action)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        w, h = self.render_size
        return self._core.render_rgb(w, h)

    @property
    def episode_seed(self) -> Optional[int]:
        """The current episode's seed."""
        return self._last_seed

    def uav_states(self) -> np.ndarray:
        """``[[x_km, y_km, heading_rad], ...]`` of the recon and the jammer."""
        return np.asarray(self._core.uav_states(), dtype=np.float32)

"""The vector env: every sub-env stepped in one Rust call (GIL released, rayon threads)."""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._config import RewardArg, reward_args, spaces

_OUTCOMES = np.array(_core.outcome_names() + [""], dtype=object)


class ReconJammerVectorEnv(VectorEnv):
    """``num_envs`` copies of ``ReconJammer-v0`` stepped together in Rust.

    Autoreset: **next-step** (``AutoresetMode.NEXT_STEP``, Gymnasium 1.x's default). The step
    that ends an episode returns its final observation with ``terminated``/``truncated``;
    the next step ignores that sub-env's action and returns the first observation of its
    next episode with reward 0 and both flags false.

    Seeds: ``reset(seed=S)`` starts sub-env ``i`` on episode ``S + i`` (so the batch flies
    ``trainer eval --seed S --episodes num_envs``); its ``k``-th autoreset starts episode
    ``S + i + k * num_envs``. A list of seeds gives each sub-env its own first seed.

    ``info`` always has ``episode_seed``; when an episode ends, ``outcome`` (names),
    ``episode_steps`` and ``episode_return`` with their ``_``-prefixed masks (the
    Gymnasium vector-info convention).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario: str = "paper-3", reward: RewardArg = None, **kwargs):
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("the vector env does not render; use ReconJammer-v0")
        if kwargs:
            raise TypeError(f"unexpected arguments {sorted(kwargs)}")
        # An integer, not something int() truncates (1.5 would silently give one env).
        if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer, not {num_envs!r}")
        rj, rp = reward_args(reward)
        self._core = _core.VecEnv(scenario, int(num_envs), rj, rp)
        self.num_envs = int(num_envs)
        self.scenario = scenario
        self.single_observation_space, self.single_action_space = spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.closed = False

    def reset(self, *, seed: Union[None, int, Sequence[int]] = None, options: Optional[dict] = None):
        if isinstance(seed, int) or seed is None:
            super().reset(seed=seed)
        if seed is None:
            first = int(self.np_random.integers(0, 2**62))
            seeds = [first + i for i in range(self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
            super().reset(seed=seeds[0])
        mask = None
        if options and "reset_mask" in options:
            mask = [bool(m) for m in np.asarray(options["reset_mask"]).reshape(-1)]
        obs, ep_seeds = self._core.reset(seeds, mask)
        return obs, {"episode_seed": ep_seeds}

    def step(self, actions: Any):
        """Steps every sub-env; ``actions`` has shape ``(num_envs, 4)`` exactly (any other
        shape, ``(4 * num_envs,)`` included, is a ``ValueError``, not reshaped)."""
        if type(actions) is not np.ndarray or actions.dtype != np.float32 or not actions.flags.c_contiguous:
            actions = np.ascontiguousarray(actions, dtype=np.float32)
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions have shape {actions.shape}, expected {self.action_space.shape}")
        obs, rew, term, trunc, outcome, steps, ret, seeds = self._core.step(actions)
        info: dict = {"episode_seed": seeds}
        ended = outcome >= 0
        if ended.any():
            info["outcome"] = _OUTCOMES[outcome]
            info["_outcome"] = ended
            info["episode_steps"] = steps
            info["_episode_steps"] = ended
            info["episode_return"] = ret
            info["_episode_return"] = ended
        return obs, rew, term, trunc, info

    def close_extras(self, **kwargs):
        self._core = None

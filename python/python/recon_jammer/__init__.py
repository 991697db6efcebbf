"""Gymnasium bindings of the dual-UAV reconnaissance mission (the `trainer` crate's env).

- ``ReconJammerEnv``, registered as ``ReconJammer-v0`` (``gymnasium.make``);
- ``ReconJammerVectorEnv``, the whole batch stepped in Rust (``gymnasium.make_vec``);
- ``export_mlp``: any MLP (e.g. a Stable-Baselines3 policy) to a runtime model blob through
  the trainer's exporter, loadable by ``trainer inspect``, ``trainer eval --policy X.bin``
  and ``firmware-sim run --model X.bin``.
"""

import gymnasium

from . import _core
from .env import ReconJammerEnv
from .export import export_mlp, export_sb3
from .vector import ReconJammerVectorEnv

OUTCOMES = tuple(_core.outcome_names())
#: Width of the observation vector (``runtime::observation::OBS_DIM``).
OBS_DIM = _core.OBS_DIM
#: The observation encoder version of this build (blobs record the one they were trained on).
ENCODER_VERSION = _core.encoder_version()
#: The runtime's observation layout table: one dict per feature of each group repetition
#: (``name``, ``offset``, ``width``, ``low``, ``high``, ``scale``, ``unit``, ...), in index order.
OBSERVATION_LAYOUT = tuple(_core.observation_layout())
#: ``observation_dim(version)``: the input width of a policy of that encoder version (or None).
observation_dim = _core.observation_dim
BlobPolicy = _core.BlobPolicy
reference_episode = _core.reference_episode

__all__ = [
    "ReconJammerEnv",
    "ReconJammerVectorEnv",
    "export_mlp",
    "export_sb3",
    "BlobPolicy",
    "reference_episode",
    "OUTCOMES",
    "OBS_DIM",
    "ENCODER_VERSION",
    "OBSERVATION_LAYOUT",
    "observation_dim",
]

if "ReconJammer-v0" not in gymnasium.registry:
    gymnasium.register(
        id="ReconJammer-v0",
        entry_point="recon_jammer.env:ReconJammerEnv",
        vector_entry_point="recon_jammer.vector:ReconJammerVectorEnv",
        # The Rust env truncates at its own time limit (500 decisions): no TimeLimit.
        max_episode_steps=None,
        disable_env_checker=False,
    )

"""The vector env: batched in Rust, next-step autoreset, same episodes as the single env."""

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from recon_jammer import OBS_DIM, ReconJammerEnv, ReconJammerVectorEnv


def test_make_vec_and_spaces():
    envs = gym.make_vec("ReconJammer-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        scenario="random-3")
    assert isinstance(envs.unwrapped, ReconJammerVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=10)
    assert obs.shape == (3, OBS_DIM) and obs.dtype == np.float32
    assert list(info["episode_seed"]) == [10, 11, 12]
    assert envs.observation_space.contains(obs)
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert rew.shape == (3,) and term.dtype == bool and trunc.dtype == bool
    envs.close()


def test_rows_match_single_envs_through_autoresets():
    # Sub-env i starts on seed S + i and its k-th autoreset on S + i + k * n: replay every
    # row with single envs, including the reset step of next-step autoreset.
    n, s0, steps = 5, 100, 1200
    rng = np.random.default_rng(0)
    vec = ReconJammerVectorEnv(n, scenario="random-2")
    obs, _ = vec.reset(seed=s0)
    singles = [ReconJammerEnv("random-2") for _ in range(n)]
    k = [0] * n
    pending = [False] * n
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=s0 + i)
        np.testing.assert_array_equal(o, obs[i])
    ended = 0
    for _ in range(steps):
        # Mostly straight with noise, so episodes end by every outcome now and then.
        a = np.clip(np.array([0, 1, 0, 1], np.float32) + rng.normal(0, 0.3, (n, 4)), -1, 1).astype(np.float32)
        obs, rew, term, trunc, info = vec.step(a)
        for i, e in enumerate(singles):
            if pending[i]:
                k[i] += 1
                o, _ = e.reset(seed=s0 + i + k[i] * n)
                r, te, tr = 0.0, False, False
                pending[i] = False
                assert info["episode_seed"][i] == s0 + i + k[i] * n
            else:
                o, r, te, tr, inf = e.step(a[i])
                if te or tr:
                    pending[i] = True
                    ended += 1
                    assert info["_outcome"][i] and info["outcome"][i] == inf["outcome"]
                    assert info["episode_steps"][i] == inf["metrics"]["steps"]
                    assert info["episode_return"][i] == np.float32(inf["metrics"]["episode_return"])
            np.testing.assert_array_equal(o, obs[i])
            assert rew[i] == np.float32(r) and term[i] == te and trunc[i] == tr
    assert ended >= n


def test_large_batch_is_deterministic_across_threads():
    # 1,024 envs run on rayon threads in chunks; the result does not depend on that.
    a = ReconJammerVectorEnv(1024, scenario="random-3")
    b = ReconJammerVectorEnv(1024, scenario="random-3")
    oa, _ = a.reset(seed=0)
    ob, _ = b.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        act = rng.uniform(-1, 1, (1024, 4)).astype(np.float32)
        ra = a.step(act)
        rb = b.step(act[:, :])
        for x, y in zip(ra[:4], rb[:4]):
            np.testing.assert_array_equal(x, y)
    # Row 700 equals a single env on seed 700.
    single = ReconJammerVectorEnv(1, scenario="random-3")
    o, _ = single.reset(seed=700)
    np.testing.assert_array_equal(o[0], oa[700])


def test_reset_mask_resets_only_masked_envs():
    vec = ReconJammerVectorEnv(3, scenario="paper-3")
    o0, _ = vec.reset(seed=0)
    o1, *_ = vec.step(np.tile(np.array([0, 1, 0, 1], np.float32), (3, 1)))
    o2, info = vec.reset(seed=0, options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(o2[0], o0[0])
    np.testing.assert_array_equal(o2[1:], o1[1:])


def test_wrong_action_shapes_and_non_integer_num_envs_are_refused():
    import pytest

    vec = ReconJammerVectorEnv(4, scenario="paper-3")
    vec.reset(seed=0)
    # Before: (16,) was reshaped into (4, 4).
    for bad in (np.zeros(16, np.float32), np.zeros((4, 4, 1), np.float32), np.zeros((2, 8), np.float32),
                np.zeros((4, 3), np.float32)):
        with pytest.raises(ValueError, match="shape"):
            vec.step(bad)
    vec.step(np.zeros((4, 4)))
    # Before: 1.5 gave one env.
    for bad in (1.5, "2", True, None):
        with pytest.raises(TypeError, match="num_envs"):
            ReconJammerVectorEnv(bad)
    assert ReconJammerVectorEnv(np.int64(2)).num_envs == 2

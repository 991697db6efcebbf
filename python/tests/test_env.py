"""The Gymnasium env against the Rust env and the trainer CLI, step by step."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import recon_jammer
from recon_jammer import ReconJammerEnv, reference_episode

from conftest import trainer_json


def test_check_env_passes_without_warnings():
    for mode in (None, "rgb_array"):
        env = gym.make("ReconJammer-v0", scenario="random-3", render_mode=mode)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=False)
        assert [str(w.message) for w in caught] == []


def test_spaces_come_from_the_runtime_bounds():
    env = ReconJammerEnv()
    assert env.observation_space.shape == (recon_jammer.OBS_DIM,)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (4,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_the_layout_table_covers_the_observation_and_gives_its_space():
    layout = recon_jammer.OBSERVATION_LAYOUT
    end = 0
    for f in layout:
        assert f["offset"] == end, f["name"]
        assert f["low"] < f["high"] and f["since"] <= recon_jammer.ENCODER_VERSION
        end += f["width"]
    assert end == recon_jammer.OBS_DIM
    assert len({f["name"] for f in layout}) == len(layout)
    low, high = recon_jammer._core.observation_bounds()
    space = ReconJammerEnv().observation_space
    assert np.array_equal(space.low, low) and np.array_equal(space.high, high)
    # Each encoder version reads a prefix: the features of the versions up to it.
    dims = [recon_jammer.observation_dim(v) for v in range(1, recon_jammer.ENCODER_VERSION + 1)]
    assert dims == sorted(set(dims)) and dims[-1] == recon_jammer.OBS_DIM
    for v, d in zip(range(1, len(dims) + 1), dims):
        assert d == sum(f["width"] for f in layout if f["since"] <= v)
    assert recon_jammer.observation_dim(0) is None
    assert recon_jammer.observation_dim(recon_jammer.ENCODER_VERSION + 1) is None


def test_named_features_read_the_state():
    by_name = {f["name"]: f for f in recon_jammer.OBSERVATION_LAYOUT}
    env = ReconJammerEnv(scenario="random-3")
    obs, _ = env.reset(seed=4)
    for row, who in enumerate(("recon", "jammer")):
        x, y, psi = env.uav_states()[row]
        pos, head = by_name[f"{who}.position"], by_name[f"{who}.heading"]
        got = obs[pos["offset"]:pos["offset"] + 2] * pos["scale"]
        assert np.allclose(got, [x, y], atol=1e-4), (who, got, x, y)
        assert np.allclose(obs[head["offset"]:head["offset"] + 2], [np.sin(psi), np.cos(psi)], atol=1e-5)
    assert by_name["entity[0].present"]["width"] == 1 and obs[by_name["entity[0].present"]["offset"]] == 1.0


@pytest.mark.parametrize("scenario", ["paper-3", "random-3", "random-1"])
@pytest.mark.parametrize("policy", ["straight", "planner"])
def test_replaying_the_rust_episode_gives_identical_steps(scenario, policy):
    # The trainer's own loop (trainer::env::Env flown by a trainer pilot) records every
    # step; the Python env replays its actions and must return the same bits.
    for seed in (0, 7, 123):
        ref = reference_episode(scenario, policy, seed)
        env = ReconJammerEnv(scenario)
        obs, info = env.reset(seed=seed)
        assert info["episode_seed"] == seed
        np.testing.assert_array_equal(obs, ref["obs"][0])
        n = len(ref["rewards"])
        for t in range(n):
            obs, r, term, trunc, info = env.step(ref["actions"][t])
            np.testing.assert_array_equal(obs, ref["obs"][t + 1])
            assert r == ref["rewards"][t]
            assert (term, trunc) == (ref["terminated"][t], ref["truncated"][t])
        assert term or trunc
        assert info["metrics"] == ref["metrics"]
        assert info["outcome"] == ref["metrics"]["outcome"]


def fly(env, seeds, act):
    """Flies one episode per seed; returns the final `metrics` of each."""
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        while True:
            obs, _, term, trunc, info = env.step(act(obs))
            if term or trunc:
                out.append(info["metrics"])
                break
    return out


def summary(eps):
    n = len(eps)
    steps = sum(e["steps"] for e in eps)
    outcomes = {o: 0 for o in recon_jammer.OUTCOMES}
    for e in eps:
        outcomes[e["outcome"]] += 1
    return {
        "episodes": n,
        "mcr_pct": 100.0 * outcomes["success"] / n,
        "rt_pct": 100.0 * sum(e["exposed_steps"] for e in eps) / steps,
        "prc_pct": 100.0 * sum(e["ring_steps"] for e in eps) / steps,
        "mean_steps": steps / n,
        "outcomes": outcomes,
        "mean_return": sum(e["episode_return"] for e in eps) / n,
    }


def assert_same_summary(mine, cli):
    for k in ("episodes", "mean_steps", "outcomes"):
        assert mine[k] == cli[k], k
    for k in ("mcr_pct", "rt_pct", "prc_pct", "mean_return"):
        assert mine[k] == pytest.approx(cli[k], rel=1e-5, abs=1e-6), k


@pytest.mark.parametrize("scenario", ["paper-3", "random-2"])
def test_straight_matches_trainer_eval_seed_for_seed(scenario):
    s0, n = 5, 12
    cli = trainer_json("eval", "--policy", "straight", "--scenario", scenario,
                       "--episodes", str(n), "--seed", str(s0), "--json")
    env = ReconJammerEnv(scenario)
    straight = np.array([0.0, 1.0, 0.0, 1.0], dtype=np.float32)
    assert_same_summary(summary(fly(env, range(s0, s0 + n), lambda o: straight)), cli)


def test_unseeded_resets_walk_the_eval_seeds():
    env = ReconJammerEnv("random-2")
    env.reset(seed=40)
    env.reset()
    assert env.episode_seed == 41
    o1, _ = env.reset()
    o2, _ = ReconJammerEnv("random-2").reset(seed=42)
    np.testing.assert_array_equal(o1, o2)


def test_reward_from_dict_and_from_toml(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text('[run]\nhidden = [64, 64]\n[reward]\napproach = "shaped"\nw1 = 2.5\n')
    a = ReconJammerEnv("paper-3", reward={"approach": "shaped", "w1": 2.5})
    b = ReconJammerEnv("paper-3", reward=str(cfg))
    c = ReconJammerEnv("paper-3")
    rs = []
    for env in (a, b, c):
        env.reset(seed=1)
        rs.append([env.step(np.array([0.2, 0.5, -0.1, 1.0], np.float32))[1] for _ in range(20)])
    assert rs[0] == rs[1] and rs[0] != rs[2]
    ref = reference_episode("paper-3", "straight", 2, reward_path=str(cfg))
    env = ReconJammerEnv("paper-3", reward=cfg)
    env.reset(seed=2)
    got = [env.step(a)[1] for a in ref["actions"]]
    np.testing.assert_array_equal(np.array(got, np.float32), ref["rewards"])
    with pytest.raises(ValueError):
        ReconJammerEnv("paper-3", reward={"no_such_key": 1.0})
    with pytest.raises(ValueError):
        ReconJammerEnv("paper-3", reward={"w1": 1e9})
    with pytest.raises(ValueError):
        ReconJammerEnv("no-such-scenario")


def test_scenario_toml_path(root):
    files = sorted((root / "scenarios").glob("*.toml"))
    if not files:
        pytest.skip("no scenario files shipped")
    env = ReconJammerEnv(str(files[0]))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (recon_jammer.OBS_DIM,)


def test_termination_and_truncation_split():
    # Circling at minimum speed never leaves the start area: a timeout, i.e. truncation.
    env = ReconJammerEnv("paper-1")
    env.reset(seed=0)
    circle = np.array([1.0, -1.0, -1.0, -1.0], np.float32)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(circle)
        steps += 1
        if term or trunc:
            break
    if info["outcome"] == "timeout":
        assert trunc and not term and steps == 500
    else:
        assert term and not trunc
    # Straight on paper-3 seed 0 ends in a mission failure: termination.
    env = ReconJammerEnv("paper-3")
    m = fly(env, [0], lambda o: np.array([0, 1, 0, 1], np.float32))[0]
    assert m["outcome"] != "timeout"


def test_render_draws_the_tracks():
    env = ReconJammerEnv("paper-3", render_mode="rgb_array", render_size=(400, 300))
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([0.0, 1.0, 0.0, 1.0], np.float32))
    img = env.render()
    assert img.shape == (300, 400, 3) and img.dtype == np.uint8
    assert (img < 250).any() and (img == 255).any()
    # The recon's track colour (30, 90, 200) of the trainer's figures is drawn.
    assert np.all(img == np.array([30, 90, 200], np.uint8), axis=-1).any()


def test_actions_of_another_shape_are_refused_not_reshaped():
    env = ReconJammerEnv("paper-3")
    env.reset(seed=0)
    # Before: (2, 2) and (4, 1) were flattened into an action.
    for bad in (np.zeros((2, 2), np.float32), np.zeros((4, 1), np.float32), np.zeros(5, np.float32),
                np.zeros(3), 0.5, [[0, 1, 0, 1]]):
        with pytest.raises(ValueError, match="shape"):
            env.step(bad)
    # The same action as a list, float64 or float32 array: accepted alike.
    a = env.step([0.0, 1.0, 0.0, 1.0])
    b = ReconJammerEnv("paper-3")
    b.reset(seed=0)
    np.testing.assert_array_equal(a[0], b.step(np.array([0, 1, 0, 1], np.float64))[0])


def test_step_after_the_end_raises_until_reset():
    env = ReconJammerEnv("paper-3")
    m = fly(env, [0], lambda o: np.array([0, 1, 0, 1], np.float32))[0]
    assert m["outcome"] is not None
    # Before: the step was accepted and returned the final observation again.
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0, 1, 0, 1], np.float32))
    env.reset(seed=1)
    env.step(np.array([0, 1, 0, 1], np.float32))


def test_reward_files_are_capped_regular_files(tmp_path):
    import os

    fifo = tmp_path / "reward.toml"
    os.mkfifo(fifo)
    # Before: /dev/zero was read until memory ran out, a FIFO blocked forever.
    for path in ("/dev/zero", str(fifo)):
        with pytest.raises(OSError, match="not a regular file"):
            gym.make("ReconJammer-v0", reward=path)
    nan = tmp_path / "nan.toml"
    nan.write_text("[reward]\nw1 = nan\n")
    with pytest.raises(ValueError, match="reward.w1"):
        ReconJammerEnv("paper-3", reward=nan)

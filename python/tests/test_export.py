"""Bring your own trainer: MLPs from Python through trainer::export, read by the CLI."""

import numpy as np
import pytest

from recon_jammer import OBS_DIM, BlobPolicy, ReconJammerEnv, export_mlp, reference_episode

from conftest import trainer, trainer_json
from test_env import assert_same_summary, fly, summary


def random_mlp(widths=(OBS_DIM, 64, 32, 4), seed=0):
    rng = np.random.default_rng(seed)
    ws = [rng.uniform(-1, 1, (o, i)).astype(np.float32) / np.sqrt(i) for i, o in zip(widths, widths[1:])]
    bs = [rng.uniform(-0.1, 0.1, o).astype(np.float32) for o in widths[1:]]
    return ws, bs


@pytest.mark.parametrize("quantize", ["int8", "none"])
def test_random_mlp_exports_and_trainer_inspects_it(tmp_path, quantize):
    ws, bs = random_mlp()
    out = tmp_path / f"mlp-{quantize}.bin"
    size = export_mlp(ws, bs, log_std=[-0.5] * 4, out=out, quantize=quantize)
    assert out.stat().st_size == size
    r = trainer("inspect", str(out))
    assert r.returncode == 0, r.stderr
    assert str(OBS_DIM) in r.stdout and "64" in r.stdout and "32" in r.stdout


def test_exported_blob_flies_the_same_in_python_and_in_trainer_eval(tmp_path):
    ws, bs = random_mlp(seed=3)
    out = tmp_path / "p.bin"
    export_mlp([w.tolist() for w in ws], [b.tolist() for b in bs], out=out, quantize="int8",
               calibration_obs=200)
    pol = BlobPolicy(str(out))
    # Step by step against the trainer's loop flying the same blob.
    for seed in (0, 1):
        ref = reference_episode("random-3", str(out), seed)
        env = ReconJammerEnv("random-3")
        obs, _ = env.reset(seed=seed)
        for t in range(len(ref["rewards"])):
            a = pol.act(obs[None, :])[0]
            np.testing.assert_array_equal(a, ref["actions"][t])
            obs, r, *_ = env.step(a)
            np.testing.assert_array_equal(obs, ref["obs"][t + 1])
    cli = trainer_json("eval", "--policy", str(out), "--scenario", "random-3",
                       "--episodes", "6", "--seed", "0", "--json")
    eps = fly(ReconJammerEnv("random-3"), range(6), lambda o: pol.act(o[None, :])[0])
    assert_same_summary(summary(eps), cli)


def test_f32_export_matches_numpy_forward(tmp_path):
    ws, bs = random_mlp(seed=5)
    out = tmp_path / "f.bin"
    export_mlp(ws, bs, out=out, quantize="none")
    obs = ReconJammerEnv("paper-2").reset(seed=0)[0][None, :]
    h = obs.astype(np.float64)
    for k, (w, b) in enumerate(zip(ws, bs)):
        h = h @ w.T.astype(np.float64) + b
        if k < len(ws) - 1:
            h = np.tanh(h)
    np.testing.assert_allclose(BlobPolicy(str(out)).act(obs), np.clip(h, -1, 1), atol=1e-5)


def test_calibration_array_and_bad_shapes(tmp_path):
    ws, bs = random_mlp()
    calib = np.stack([ReconJammerEnv("paper-3").reset(seed=s)[0] for s in range(20)])
    export_mlp(ws, bs, out=tmp_path / "c.bin", calibration_obs=calib)
    with pytest.raises(ValueError):
        export_mlp([w.T for w in ws], bs, out=tmp_path / "bad.bin")
    with pytest.raises(ValueError):
        export_mlp(ws, bs, out=tmp_path / "bad.bin", quantize="int4")
    bad = [w.copy() for w in ws]
    bad[0][0, 0] = np.nan
    with pytest.raises(ValueError):
        export_mlp(bad, bs, out=tmp_path / "bad.bin")


def test_a_calibration_count_is_bounded_before_allocation(tmp_path):
    import recon_jammer._core as core

    ws, bs = random_mlp()
    # Before: 10**12 observations were reserved and the interpreter was killed.
    with pytest.raises(ValueError, match="calibration_obs 1000000000000: at most 100000"):
        export_mlp(ws, bs, out=tmp_path / "m.bin", calibration_obs=10**12)
    assert not (tmp_path / "m.bin").exists()
    # A blob path that is not a regular file: refused at once.
    with pytest.raises(OSError, match="not a regular file"):
        BlobPolicy("/dev/zero")
    assert core.OBS_DIM == ws[0].shape[1]

"""tools/sweep.py: a tiny sweep on a local Ray (marked `ray`), and on the process-pool fallback."""

import csv
import pathlib
import subprocess
import sys

import pytest

from conftest import ROOT, trainer_exe

SWEEP = ROOT / "tools" / "sweep.py"


@pytest.fixture(scope="module")
def trainer_bin():
    return trainer_exe()


TINY = """# A tiny PPO: 2 envs x 256 steps per rollout, 4 validation episodes.
[run]
eval_every = 0
eval_episodes = 4
checkpoint_every = 512
curve_every = 512
[ppo]
num_envs = 2
rollout_steps = 256
epochs = 2
minibatch = 128
"""


def sweep(out, trainer_bin, backend, *extra):
    cfg = out.parent / "tiny.toml"
    cfg.write_text(TINY)
    cmd = [sys.executable, str(SWEEP), "--backend", backend, "--out", str(out), "--trainer", trainer_bin,
           "--algos", "ppo", "--configs", str(cfg), "--scenarios", "paper-3,random-2", "--seeds", "0..1",
           "--steps", "1024", "--eval-episodes", "4", "--num-cpus", "2", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


def check_outputs(out: pathlib.Path):
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert sorted(r["run"] for r in rows) == [
        "ppo-tiny-paper-3-s0", "ppo-tiny-paper-3-s1", "ppo-tiny-random-2-s0", "ppo-tiny-random-2-s1"]
    for r in rows:
        assert 0.0 <= float(r["eval_mcr_pct"]) <= 100.0
        assert int(r["steps"]) >= 1024
    assert (out / "summary.md").read_text().count("\n") == 6
    assert "<polyline" in (out / "curves.svg").read_text()


def test_local_backend_sweep_is_resumable(tmp_path, trainer_bin):
    out = tmp_path / "sweep"
    r = sweep(out, trainer_bin, "local")
    assert r.returncode == 0, r.stderr
    check_outputs(out)
    marker = out / "runs" / "ppo-tiny-paper-3-s0" / "done.json"
    before = marker.stat().st_mtime_ns
    # Rerun: everything done is skipped; a removed marker reruns only that run.
    (out / "runs" / "ppo-tiny-random-2-s1" / "done.json").unlink()
    r = sweep(out, trainer_bin, "local")
    assert r.returncode == 0, r.stderr
    assert "3 already done, 1 to run" in r.stderr
    assert marker.stat().st_mtime_ns == before
    check_outputs(out)


@pytest.mark.ray
def test_ray_sweep(tmp_path, trainer_bin):
    pytest.importorskip("ray")
    out = tmp_path / "ray-sweep"
    r = sweep(out, trainer_bin, "ray")
    assert r.returncode == 0, r.stderr
    check_outputs(out)
    r = sweep(out, trainer_bin, "ray")
    assert r.returncode == 0 and "4 already done, 0 to run" in r.stderr


def ray_task_workers():
    """PIDs of Ray worker processes executing a run_one task (Ray retitles them `ray::run_one`)."""
    pids = []
    for d in pathlib.Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if cmd.startswith(b"ray::run_one"):
            pids.append(int(d.name))
    return pids


@pytest.mark.ray
def test_ray_sweep_of_8_survives_a_killed_worker(tmp_path, trainer_bin):
    """8 runs on the local Ray; one worker SIGKILLed mid-run: no finished result is lost,
    Ray runs the task again, it resumes, and a rerun has nothing left to do."""
    pytest.importorskip("ray")
    import os
    import signal
    import time

    out = tmp_path / "ray-kill"
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    cmd = [sys.executable, str(SWEEP), "--backend", "ray", "--out", str(out), "--trainer", trainer_bin,
           "--algos", "ppo", "--configs", str(cfg), "--scenarios", "paper-3,random-2", "--seeds", "0..3",
           "--steps", "16384", "--eval-episodes", "4", "--num-cpus", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed, finished_before = None, {}
    deadline = time.time() + 600
    try:
        while killed is None and proc.poll() is None and time.time() < deadline:
            done = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/done.json")}
            workers = ray_task_workers()
            if done and workers:
                finished_before = done
                killed = workers[0]
                os.kill(killed, signal.SIGKILL)
            time.sleep(0.05)
        stdout, stderr = proc.communicate(timeout=max(1, deadline - time.time()))
    finally:
        if proc.poll() is None:
            proc.kill()
    assert killed is not None, f"no worker to kill while runs were going:\n{stderr}"
    assert proc.returncode == 0, stderr
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert len(rows) == 8, stderr
    for run, mtime in finished_before.items():
        assert (out / "runs" / run / "done.json").stat().st_mtime_ns == mtime, f"{run} was redone"
    for r in rows:
        assert int(r["steps"]) >= 16384
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "8 already done, 0 to run" in again.stderr, again.stderr


def one_run(out, trainer_bin, cfg_name="tiny.toml", steps="1024"):
    """A sweep of one tiny run (paper-3, seed 0) on the process pool."""
    cfg = out.parent / cfg_name
    cfg.write_text(TINY)
    cmd = [sys.executable, str(SWEEP), "--backend", "local", "--out", str(out), "--trainer", trainer_bin,
           "--algos", "ppo", "--configs", str(cfg), "--scenarios", "paper-3", "--seeds", "0",
           "--steps", steps, "--eval-episodes", "4", "--num-cpus", "1"]
    return cmd


def test_a_damaged_or_edited_done_json_is_rewritten_not_trusted(tmp_path, trainer_bin):
    import json

    out = tmp_path / "sweep"
    cmd = one_run(out, trainer_bin)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    run = out / "runs" / "ppo-tiny-paper-3-s0"
    good = json.loads((run / "done.json").read_text())
    true_mcr = good["eval"]["mcr_pct"]
    last = (run / "last.ckpt").stat().st_mtime_ns
    # Truncated (a crash of an editor, a full disk): before, a traceback on every rerun.
    text = (run / "done.json").read_text()
    (run / "done.json").write_text(text[: len(text) // 2])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "done.json unreadable" in r.stderr, r.stderr
    assert "already complete" in (run / "train.log").read_text()
    assert (run / "last.ckpt").stat().st_mtime_ns == last, "a complete run is not trained again"
    again = json.loads((run / "done.json").read_text())
    assert again["eval"] == good["eval"] and again["policy_sha256"] == good["policy_sha256"]
    # Hand-edited to a better MCR: before, 99.9 went into the summary.
    again["eval"]["mcr_pct"] = 99.9
    (run / "done.json").write_text(json.dumps(again))
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "done.json edited" in r.stderr, r.stderr
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [float(x["eval_mcr_pct"]) for x in rows] == [true_mcr]
    # Beside another policy than the one it evaluated: not trusted either.
    policy = (run / "policy.ckpt").read_bytes()
    (run / "policy.ckpt").write_bytes(policy + b"\0")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert "policy.ckpt is not the one it evaluated" in r.stderr, r.stderr
    (run / "policy.ckpt").write_bytes(policy)
    # With nothing damaged, nothing is redone.
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "1 already done, 0 to run" in r.stderr, r.stderr


def test_a_run_name_with_a_pipe_keeps_the_markdown_table_whole(tmp_path, trainer_bin):
    out = tmp_path / "sweep"
    r = subprocess.run(one_run(out, trainer_bin, cfg_name="ti|ny.toml"), capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    lines = (out / "summary.md").read_text().splitlines()
    assert len(lines) == 3
    # Every row has as many unescaped cell separators as the header.
    bars = [len(l.replace("\\|", "")) - len(l.replace("\\|", "").replace("|", "")) for l in lines]
    assert bars[0] == bars[2], lines
    assert "ppo-ti\\|ny-paper-3-s0" in lines[2]
    assert not list(out.glob(".*.tmp*")), "atomic writes leave no temporary files"


def test_a_second_sweep_into_the_same_out_is_refused_while_the_first_runs(tmp_path, trainer_bin):
    import os
    import time

    out = tmp_path / "sweep"
    # The first sweep's trainer waits for a gate the test opens only after the second sweep
    # has answered, so the first holds the lock however slowly the second starts (on a loaded
    # machine it could finish its tiny run before the second reached the lock).
    gate = tmp_path / "gate"
    gated = tmp_path / "trainer-gated"
    gated.write_text(f'#!/bin/sh\nwhile [ ! -e "{gate}" ]; do sleep 0.05; done\nexec "{trainer_bin}" "$@"\n')
    gated.chmod(0o755)
    first = subprocess.Popen(one_run(out, str(gated), steps="8192"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        lock = out / ".lock"
        while time.time() < deadline and first.poll() is None:
            if lock.exists() and lock.read_text().strip() == str(first.pid):
                break
            time.sleep(0.02)
        assert first.poll() is None, "the first sweep ended before the second started"
        # Before, both trained the same run and the later summary replaced the earlier one.
        second = subprocess.run(one_run(out, trainer_bin), capture_output=True, text=True, timeout=120)
        assert second.returncode == 75, second.stderr
        assert "in use by another process" in second.stderr and f"pid {first.pid}" in second.stderr
        gate.touch()
        _, err = first.communicate(timeout=600)
    finally:
        gate.touch()
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    assert not (out / ".lock").exists(), "released: the lock file is removed"
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [int(r["steps"]) for r in rows] == [8192]
    # A lock left by a sweep that died (its pid in the file, no flock held) is taken over.
    (out / ".lock").write_text("999999999\n")
    r = subprocess.run(one_run(out, trainer_bin, steps="8192"), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "1 already done" in r.stderr, r.stderr
    assert not os.path.exists(out / ".lock")

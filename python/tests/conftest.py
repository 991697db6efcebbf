"""Helpers: the repository root and the `trainer` CLI (built by cargo if needed)."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def trainer(*args: str) -> subprocess.CompletedProcess:
    """Runs the trainer CLI (``$TRAINER_BIN``, else ``cargo run --release --locked``)."""
    exe = os.environ.get("TRAINER_BIN")
    cmd = [exe] if exe else ["cargo", "run", "-q", "--release", "--locked", "-p", "trainer", "--"]
    return subprocess.run(cmd + list(args), cwd=ROOT, capture_output=True, text=True, timeout=1200)


def trainer_json(*args: str) -> dict:
    r = trainer(*args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT

"""Helpers: the repository root and the `trainer` CLI (built by cargo if needed)."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def trainer_exe() -> str:
    """The trainer CLI: ``$TRAINER_BIN``, else ``target/release/trainer`` (built by
    ``tools/test``, which CI runs first), else built now with ``cargo build --release``."""
    exe = os.environ.get("TRAINER_BIN")
    if exe:
        return exe
    built = ROOT / "target" / "release" / "trainer"
    if not built.exists():
        subprocess.run(["cargo", "build", "-q", "--release", "--locked", "-p", "trainer"], cwd=ROOT, check=True)
    return str(built)


def trainer(*args: str) -> subprocess.CompletedProcess:
    """Runs the trainer CLI."""
    return subprocess.run([trainer_exe(), *args], cwd=ROOT, capture_output=True, text=True, timeout=1200)


def trainer_json(*args: str) -> dict:
    r = trainer(*args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT

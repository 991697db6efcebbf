#!/usr/bin/env python3
"""Sweeps of `trainer train` (algos x configs x scenarios x seeds) as Ray tasks.

Every run trains into RUN_DIR = OUT/runs/<algo>-<config>-<scenario>-s<seed>, then evaluates
RUN_DIR/policy.ckpt with `trainer eval --json` on held-out episode seeds. A run that finished
writes RUN_DIR/done.json and is skipped on a rerun (resumable); a run interrupted mid-training
continues from its last.ckpt (`trainer train --resume`). The results go into one table,
OUT/summary.csv and OUT/summary.md, and one figure of the learning curves, OUT/curves.svg
(plus curves.png when matplotlib is installed), each written atomically.

done.json is trusted only when it checks out against the run it names: its schema, its own
digest (a hand edit shows), the run's spec and the SHA-256 of RUN_DIR/policy.ckpt. A
truncated, edited or foreign one is reported and rewritten: the run is resumed (nothing is
trained when it is complete) and evaluated again.

One sweep writes OUT at a time: it holds OUT/.lock (an flock, released when the sweep ends
however it ends, by the rules of world::lock) and a second sweep into the same OUT exits 75
at once. Each run directory is locked the same way by the trainer itself; a task that finds
its run still locked (an orphaned trainer of a retried task, about to die) waits for it.

    tools/sweep.py --scenarios paper-3,random-2 --seeds 0,1,2 --configs configs/paper3.toml \\
        --steps 200000 --out results/sweep

Ray: a local Ray is started by the script (`--num-cpus`, default all cores), or
`--address HOST:PORT` joins a cluster (every node needs this repository and the trainer
binary at the same path). `--backend local` runs the same tasks in a process pool without
Ray. Each task runs the trainer with RAYON_NUM_THREADS = --threads-per-run (1 by default),
so N tasks use N cores.
"""

from __future__ import annotations

import argparse
import csv
import fcntl
import hashlib
import html
import itertools
import json
import os
import pathlib
import stat
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Dict, List, Optional, Tuple

ROOT = pathlib.Path(__file__).resolve().parents[1]


def default_trainer() -> str:
    exe = ROOT / "target" / "release" / "trainer"
    return str(exe)


def run_name(spec: Dict) -> str:
    cfg = pathlib.Path(spec["config"]).stem if spec["config"] else "default"
    scen = pathlib.Path(spec["scenario"]).stem if spec["scenario"].endswith(".toml") else spec["scenario"]
    scen = scen.replace(":", "_").replace("/", "_").replace(".", "_")
    return f"{spec['algo']}-{cfg}-{scen}-s{spec['seed']}"


def die_with_parent() -> None:
    """In the trainer child: SIGKILL when the worker that started it dies (Linux prctl
    PR_SET_PDEATHSIG), so a retried task never races an orphaned trainer on the same run
    directory. Elsewhere a no-op."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1


# The trainer's exit status when another process holds the run directory (EX_TEMPFAIL).
BUSY = 75
# How long a task waits for its run directory's lock (an orphaned trainer dies within a
# second of its worker; a live sweep holding OUT never lets two tasks share a run).
LOCK_WAIT_S = 120.0
# What `trainer train` writes and what this script writes beside it (trainer/src/cmd/train.rs).
RUN_FILES = ("config.toml", "curve.csv", "policy.ckpt", "last.ckpt", "final.ckpt")
RUN_NOTES = ("done.txt", "done.json", "eval.json")
# The done.json layout; a marker of another schema is rewritten.
DONE_SCHEMA = 1
# The largest done.json read (a marker is about 1 KB).
MAX_DONE_BYTES = 1 << 20
# The spec fields a marker must repeat to belong to its run.
SPEC_KEYS = ("algo", "config", "scenario", "seed", "steps", "eval_episodes", "eval_seed")


def sha256_file(path: pathlib.Path) -> Optional[str]:
    """The file's SHA-256 (hex), or None when it is missing or not a regular file."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return None
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()
    except OSError:
        return None


def digest(rec: Dict) -> str:
    """SHA-256 of the record without its digest, keys sorted (what done.json signs itself with)."""
    body = {k: v for k, v in rec.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def read_small(path: pathlib.Path, cap: int) -> bytes:
    """A regular file of at most `cap` bytes (FIFOs and devices refused without blocking)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(f"{path}: not a regular file")
        if st.st_size > cap:
            raise OSError(f"{path}: larger than {cap} bytes")
        data = os.read(fd, cap + 1)
        if len(data) > cap:
            raise OSError(f"{path}: larger than {cap} bytes")
        return data
    finally:
        os.close(fd)


def check_done(spec: Dict) -> Tuple[Optional[Dict], Optional[str]]:
    """The run's done.json if it checks out, else (None, why); (None, None) when absent."""
    d = pathlib.Path(spec["dir"])
    done = d / "done.json"
    if not os.path.lexists(done):
        return None, None
    try:
        rec = json.loads(read_small(done, MAX_DONE_BYTES))
    except (OSError, ValueError) as e:
        return None, f"unreadable ({type(e).__name__})"
    if not isinstance(rec, dict) or rec.get("schema") != DONE_SCHEMA:
        return None, "not of this sweep's schema"
    if rec.get("digest") != digest(rec):
        return None, "edited (its digest does not match)"
    if rec.get("run") != d.name or any(rec.get(k) != spec[k] for k in SPEC_KEYS):
        return None, "written for another run"
    sha = sha256_file(d / "policy.ckpt")
    if sha is None or rec.get("policy_sha256") != sha:
        return None, "policy.ckpt is not the one it evaluated"
    if not isinstance(rec.get("eval"), dict):
        return None, "no evaluation"
    return rec, None


def write_atomic(path: pathlib.Path, text: str) -> None:
    """Writes `text` to `path` through a temporary file beside it and a rename."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def run_trainer(cmd: List[str], **kw) -> subprocess.CompletedProcess:
    """Runs a trainer command, waiting while its run directory is locked by another process."""
    deadline = time.time() + LOCK_WAIT_S
    while True:
        r = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=die_with_parent, **kw)
        if r.returncode != BUSY or time.time() > deadline:
            return r
        time.sleep(0.5)


def run_one(spec: Dict) -> Dict:
    """Trains and evaluates one run (idempotent: a finished run returns its record)."""
    d = pathlib.Path(spec["dir"])
    done = d / "done.json"
    rec, damaged = check_done(spec)
    if rec is not None:
        return rec
    d.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, RAYON_NUM_THREADS=str(spec["threads"]))
    cmd = [spec["trainer"], "train", "--algo", spec["algo"], "--scenario", spec["scenario"],
           "--seed", str(spec["seed"]), "--steps", str(spec["steps"]), "--out", str(d), "--quiet"]
    if spec["config"]:
        cmd += ["--config", spec["config"]]
    if (d / "last.ckpt").exists():
        # Also for a damaged done.json: a complete run trains nothing and is evaluated again.
        cmd.append("--resume")
    elif any(os.path.lexists(d / f) for f in RUN_FILES + RUN_NOTES):
        # Killed before its first checkpoint: nothing to continue from, start it again.
        cmd.append("--force")
    t0 = time.time()
    r = run_trainer(cmd, env=env, cwd=spec["cwd"])
    (d / "train.log").write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        return {"run": d.name, "error": f"train exited {r.returncode}: {r.stderr.strip()[-400:]}"}
    train_s = time.time() - t0
    policy_sha256 = sha256_file(d / "policy.ckpt")
    ev = run_trainer(
        [spec["trainer"], "eval", "--policy", str(d / "policy.ckpt"), "--scenario", spec["scenario"],
         "--episodes", str(spec["eval_episodes"]), "--seed", str(spec["eval_seed"]), "--json"]
        # The run's own resolved config.toml (always has a [reward] table): evaluated with the
        # reward it was trained on.
        + ["--config", str(d / "config.toml")],
        env=env, cwd=spec["cwd"])
    if ev.returncode != 0:
        return {"run": d.name, "error": f"eval exited {ev.returncode}: {ev.stderr.strip()[-400:]}"}
    write_atomic(d / "eval.json", ev.stdout)
    rec = {k: spec[k] for k in SPEC_KEYS}
    rec.update(schema=DONE_SCHEMA, run=d.name, train_s=round(train_s, 2), policy_sha256=policy_sha256,
               eval=json.loads(ev.stdout))
    if damaged:
        rec["rewritten"] = damaged
    rec["digest"] = digest(rec)
    write_atomic(done, json.dumps(rec))  # a crash leaves no half-written marker
    return rec


def read_curve(path: pathlib.Path) -> List[Dict[str, str]]:
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def fnum(v: Optional[str]) -> Optional[float]:
    try:
        return float(v) if v not in (None, "") else None
    except ValueError:
        return None


COLUMNS = ["run", "algo", "config", "scenario", "seed", "steps", "train_s", "final_mean_return",
           "final_mcr_window", "best_eval_mcr", "eval_mcr_pct", "eval_rt_pct", "eval_fl_km",
           "eval_mean_steps", "eval_mean_return"]


def table_rows(out: pathlib.Path, records: List[Dict]) -> List[Dict]:
    rows = []
    for rec in sorted(records, key=lambda r: r["run"]):
        if "error" in rec:
            continue
        curve = read_curve(out / "runs" / rec["run"] / "curve.csv")
        last = curve[-1] if curve else {}
        evals = [fnum(r.get("eval_mcr")) for r in curve]
        evals = [e for e in evals if e is not None]
        ev = rec["eval"]
        rows.append({
            "run": rec["run"], "algo": rec["algo"],
            "config": pathlib.Path(rec["config"]).name if rec["config"] else "default",
            "scenario": rec["scenario"], "seed": rec["seed"], "steps": last.get("steps", rec["steps"]),
            "train_s": rec["train_s"], "final_mean_return": last.get("mean_return", ""),
            "final_mcr_window": last.get("mcr_window", ""),
            "best_eval_mcr": max(evals) if evals else "",
            "eval_mcr_pct": ev.get("mcr_pct"), "eval_rt_pct": ev.get("rt_pct"),
            "eval_fl_km": ev.get("fl_km") if ev.get("fl_km") is not None else "",
            "eval_mean_steps": ev.get("mean_steps"), "eval_mean_return": ev.get("mean_return"),
        })
    return rows


def fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def md_cell(v) -> str:
    """A value as one Markdown table cell: `|` and `\\` escaped, line breaks and other control
    characters as spaces (a run name comes from file names, which may hold any of them)."""
    text = "".join(" " if ord(ch) < 32 or ord(ch) == 127 else ch for ch in fmt(v))
    return text.replace("\\", "\\\\").replace("|", "\\|")


def write_tables(out: pathlib.Path, rows: List[Dict]) -> None:
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS)
    w.writeheader()
    w.writerows(rows)
    write_atomic(out / "summary.csv", buf.getvalue())
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(md_cell(r[c]) for c in COLUMNS) + " |" for r in rows]
    write_atomic(out / "summary.md", "\n".join(lines) + "\n")


PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]


def write_plot(out: pathlib.Path, rows: List[Dict]) -> None:
    """Learning curves (mean return against steps), one line per run: SVG always, PNG with
    matplotlib."""
    curves = []
    for r in rows:
        c = read_curve(out / "runs" / r["run"] / "curve.csv")
        pts = [(fnum(x.get("steps")), fnum(x.get("mean_return"))) for x in c]
        pts = [(a, b) for a, b in pts if a is not None and b is not None]
        if pts:
            curves.append((r["run"], pts))
    W, H, L, B = 900, 520, 70, 50
    xs = [p[0] for _, ps in curves for p in ps] or [0.0, 1.0]
    ys = [p[1] for _, ps in curves for p in ps] or [0.0, 1.0]
    x0, x1 = min(xs), max(xs) if max(xs) > min(xs) else min(xs) + 1
    y0, y1 = min(ys), max(ys) if max(ys) > min(ys) else min(ys) + 1
    sx = lambda x: L + (x - x0) / (x1 - x0) * (W - L - 250)
    sy = lambda y: H - B - (y - y0) / (y1 - y0) * (H - B - 30)
    svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>',
           f'<text x="{W / 2 - 120}" y="18" font-size="15">sweep: mean return vs steps</text>',
           f'<line x1="{L}" y1="{H - B}" x2="{W - 250}" y2="{H - B}" stroke="black"/>',
           f'<line x1="{L}" y1="{H - B}" x2="{L}" y2="30" stroke="black"/>',
           f'<text x="{L}" y="{H - B + 18}">{x0:.0f}</text>',
           f'<text x="{W - 290}" y="{H - B + 18}">{x1:.0f} steps</text>',
           f'<text x="5" y="{H - B}">{y0:.1f}</text><text x="5" y="36">{y1:.1f}</text>']
    for k, (name, pts) in enumerate(curves):
        col = PALETTE[k % len(PALETTE)]
        path = " ".join(f"{sx(a):.1f},{sy(b):.1f}" for a, b in pts)
        svg.append(f'<polyline fill="none" stroke="{col}" stroke-width="2" points="{path}"/>')
        svg.append(f'<text x="{W - 240}" y="{40 + 16 * k}" fill="{col}">{html.escape(name)}</text>')
    svg.append("</svg>")
    write_atomic(out / "curves.svg", "\n".join(svg) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(9, 5))
    for name, pts in curves:
        ax.plot([a for a, _ in pts], [b for _, b in pts], label=name)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean episode return")
    ax.legend(fontsize=7)
    fig.tight_layout()
    tmp = out / f".curves.png.tmp{os.getpid()}"
    fig.savefig(tmp, dpi=100, format="png")
    os.replace(tmp, out / "curves.png")


class DirLock:
    """OUT's lock, by world::lock's rules: an flock on OUT/.lock holding the pid, taken over
    when its holder died (the kernel dropped its flock), the file removed on release."""

    NAME = ".lock"

    def __init__(self, directory: pathlib.Path):
        self.path = directory / self.NAME
        directory.mkdir(parents=True, exist_ok=True)
        for _ in range(64):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip()
                os.close(fd)
                raise RuntimeError(f"{directory}: in use by another process"
                                   + (f" (pid {holder})" if holder.isdigit() else ""))
            try:
                same = os.path.samestat(os.fstat(fd), os.lstat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self.fd = fd
                return
            os.close(fd)  # removed by a holder that released it: open the new one
        raise RuntimeError(f"{self.path}: the lock file keeps being replaced")

    def release(self) -> None:
        try:
            os.unlink(self.path)
        finally:
            os.close(self.fd)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", default="ppo", help="comma list: ppo,a2c,trpo,td3")
    p.add_argument("--configs", default="", help="comma list of training configs (empty: defaults)")
    p.add_argument("--scenarios", default="paper-3", help="comma list of scenario names or files")
    p.add_argument("--seeds", default="0", help="comma list or range A..B (inclusive)")
    p.add_argument("--steps", type=int, default=300_000, help="environment steps per run")
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--eval-seed", type=int, default=100_000, help="first held-out eval episode seed")
    p.add_argument("--out", required=True, type=pathlib.Path)
    p.add_argument("--trainer", default=default_trainer(), help="trainer binary (default target/release/trainer)")
    p.add_argument("--backend", choices=["ray", "local"], default="ray")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray or process pool")
    p.add_argument("--threads-per-run", type=int, default=1)
    p.add_argument("--max-retries", type=int, default=3,
                   help="Ray: times a task whose worker died is run again (it resumes from last.ckpt)")
    a = p.parse_args(argv)

    if not pathlib.Path(a.trainer).exists():
        print(f"sweep: no trainer binary at {a.trainer}: cargo build --release -p trainer", file=sys.stderr)
        return 2
    if ".." in a.seeds:
        lo, hi = a.seeds.split("..")
        seeds = list(range(int(lo), int(hi) + 1))
    else:
        seeds = [int(s) for s in a.seeds.split(",") if s]
    configs = [str(pathlib.Path(c).resolve()) for c in a.configs.split(",") if c] or [""]
    out = a.out.resolve()
    try:
        lock = DirLock(out)
    except RuntimeError as e:
        print(f"sweep: {e}: one sweep writes an output directory at a time", file=sys.stderr)
        return BUSY
    try:
        return sweep(a, seeds, configs, out)
    finally:
        lock.release()


def sweep(a: argparse.Namespace, seeds: List[int], configs: List[str], out: pathlib.Path) -> int:
    """The sweep proper, with OUT locked."""
    (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = []
    for algo, cfg, scen, seed in itertools.product(a.algos.split(","), configs, a.scenarios.split(","), seeds):
        s = dict(algo=algo, config=cfg, scenario=scen, seed=seed, steps=a.steps,
                 eval_episodes=a.eval_episodes, eval_seed=a.eval_seed, trainer=str(pathlib.Path(a.trainer).resolve()),
                 threads=a.threads_per_run, cwd=str(ROOT))
        s["dir"] = str(out / "runs" / run_name(s))
        specs.append(s)
    names = [pathlib.Path(s["dir"]).name for s in specs]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        print(f"sweep: two runs would share a directory ({', '.join(dup)}): give configs and scenarios "
              "distinct file names", file=sys.stderr)
        return 2
    todo, records = [], []
    for s in specs:
        rec, damaged = check_done(s)
        if rec is not None:
            records.append(rec)
            continue
        if damaged:
            print(f"sweep: {pathlib.Path(s['dir']).name}: done.json {damaged}: evaluated again "
                  "(resumed first, so a complete run trains nothing)", file=sys.stderr)
        todo.append(s)
    print(f"sweep: {len(specs)} runs, {len(specs) - len(todo)} already done, {len(todo)} to run ({a.backend})",
          file=sys.stderr)
    t0 = time.time()
    if todo and a.backend == "ray":
        try:
            import ray
        except ImportError:
            print("sweep: ray is not installed (pip install ray), or use --backend local", file=sys.stderr)
            return 2
        ray.init(address=a.address, num_cpus=None if a.address else a.num_cpus,
                 include_dashboard=False, log_to_driver=False, configure_logging=False)
        # A task whose worker dies (killed, node lost) is run again by Ray, up to
        # --max-retries times; run_one then resumes the run from its last.ckpt.
        task = ray.remote(num_cpus=a.threads_per_run, max_retries=a.max_retries)(run_one)
        pending = {task.remote(s): s for s in todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                spec = pending.pop(ref)
                try:
                    rec = ray.get(ref)
                except ray.exceptions.RayError as e:
                    # Out of retries: reported, and left for the next rerun to resume.
                    rec = {"run": pathlib.Path(spec["dir"]).name, "error": f"ray: {type(e).__name__}"}
                records.append(rec)
                print(f"sweep: {rec['run']}: {rec.get('error', 'done')}", file=sys.stderr)
        ray.shutdown()
    elif todo:
        with ProcessPoolExecutor(max_workers=a.num_cpus or os.cpu_count()) as pool:
            for rec in pool.map(run_one, todo):
                records.append(rec)
                print(f"sweep: {rec['run']}: {rec.get('error', 'done')}", file=sys.stderr)
    rows = table_rows(out, records)
    write_tables(out, rows)
    write_plot(out, rows)
    errors = [r for r in records if "error" in r]
    print(f"sweep: {len(rows)} runs in {out / 'summary.md'} ({time.time() - t0:.1f} s), {len(errors)} failed",
          file=sys.stderr)
    print((out / "summary.md").read_text())
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())

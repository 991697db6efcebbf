#!/usr/bin/env python3
"""Steps per second of the Python bindings (pip install ./python first).

    tools/bench_python.py [--num-envs 1024] [--seconds 3] [--scenario random-3]

Rows: the vector env (whole batch stepped in Rust, random actions drawn in advance), the
raw single env (`recon_jammer._core.Env.step`), `ReconJammerEnv.step` (the Gymnasium class),
and `gymnasium.make` (with Gymnasium's wrappers: order enforcing, passive env checker).
"""

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import recon_jammer
from recon_jammer import ReconJammerEnv, ReconJammerVectorEnv, _core


def rate(step, seconds):
    n, t0 = 0, time.perf_counter()
    while True:
        k = step()
        n += k
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--scenario", default="paper-3", help="scenario of the single-env rows")
    p.add_argument("--vector-scenarios", default="paper-3,random-3",
                   help="scenarios of the vector rows (random-N redraws its layout at every reset)")
    a = p.parse_args()
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (64, a.num_envs, 4)).astype(np.float32)
    rows = []
    for sc in a.vector_scenarios.split(","):
        vec = ReconJammerVectorEnv(a.num_envs, scenario=sc)
        vec.reset(seed=0)
        i = [0]

        def vstep():
            vec.step(acts[i[0] & 63])
            i[0] += 1
            return a.num_envs

        rate(vstep, 0.5)  # warm up: past the first episodes' ends
        rows.append((f"vector env {sc}, {a.num_envs} envs, random actions", rate(vstep, a.seconds), 1_000_000))
    single_acts = rng.uniform(-1, 1, (4096, 4)).astype(np.float32)

    def single(step, reset):
        j = [0]

        def f():
            for _ in range(256):
                r = step(single_acts[j[0] & 4095])
                j[0] += 1
                if r[2] or r[3]:
                    reset()
            return 256
        return f

    raw = _core.Env(a.scenario)
    raw.reset(0)
    rows.append((f"_core.Env.step {a.scenario} (raw binding)", rate(single(raw.step, lambda: raw.reset(j_seed())), a.seconds), 100_000))
    env = ReconJammerEnv(a.scenario)
    env.reset(seed=0)
    rows.append(("ReconJammerEnv.step", rate(single(env.step, lambda: env.reset()), a.seconds), 100_000))
    made = gym.make("ReconJammer-v0", scenario=a.scenario)
    made.reset(seed=0)
    rows.append(("gymnasium.make(...).step (wrappers)", rate(single(made.step, lambda: made.reset()), a.seconds), None))
    load = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
          f"RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS', 'unset')}")
    print(f"| {'benchmark':<50} | {'steps/s':>12} | {'target':>12} |")
    print(f"|{'-' * 52}|{'-' * 14}|{'-' * 14}|")
    for name, r, target in rows:
        t = f">= {target:,}" if target else "-"
        print(f"| {name:<50} | {r:>12,.0f} | {t:>12} |")


_seed = [0]


def j_seed():
    _seed[0] += 1
    return _seed[0]


if __name__ == "__main__":
    main()

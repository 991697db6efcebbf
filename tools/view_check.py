#!/usr/bin/env python3
"""The mission view in a real browser: headless Chromium against `firmware-sim view`.

    tools/view_check.py --bin target/release/firmware-sim --tlog P3.tlog --report P3.json \
        [--scenario paper-3] [--geojson P3.geojson] [--screenshot docs/img/view-paper-3.png] \
        [--live-seconds 12]

Serves the recorded mission (`firmware-sim view TLOG --listen 127.0.0.1:0`), loads the page
in headless Chromium (`--dump-dom URL?check`: the page's script reads back what it drew
from the SVG itself, getBBox and getBoundingClientRect, into <pre id=check>) and checks,
against an independent decoding of the tlog with pymavlink and the report: both vehicles
drawn, visible, at the position of their LOCAL_POSITION_NED of the drawn instant (within
2 m); every threat of the served mission drawn at its centre with its nominal radius, and
its effective radius the suppressed one exactly when the jammer suppresses it; the
timeline and the replay slider reaching the mission's end (its MISSION END STATUSTEXT) with
the report's outcome; the first paint at most 1 s after the page opened. With --geojson:
the file is a FeatureCollection with both tracks, every threat, the events. With
--screenshot: a 1200x900 screenshot of the page. With --live-seconds: a live run
(`run --realtime --view`, the homing brain over the open sky) followed through the page's
server-sent events for that long: at least 5 updates a second, none more than 200 ms behind
the mission clock. Prints one JSON line; exit 0 when all holds, 1 otherwise.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

EPOCH_S = 1_767_225_600.0  # firmware-sim's tlog epoch (simulated time 0)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium(args, timeout=90):
    exe = os.environ.get("CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise SystemExit("view_check: no chromium (tools/ci-deps installs Debian's)")
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True,
                              text=True, timeout=timeout)


def serve(cmd):
    """Starts a firmware-sim that prints `view: URL` (stdout or stderr) and returns (proc, URL)."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    end = time.time() + 30
    while time.time() < end:
        line = p.stdout.readline()
        m = re.search(r"view: (http://\S+)", line)
        if m:
            return p, m.group(1)
        if p.poll() is not None:
            break
    p.kill()
    raise SystemExit(f"view_check: {' '.join(cmd)} printed no view address")


def tlog_truth(path):
    """LOCAL_POSITION_NED by (sysid, time in s) and the MISSION END time, with pymavlink."""
    pos, end = {}, None
    log = mavutil.mavlink_connection(path, dialect="common")
    while True:
        m = log.recv_match()
        if m is None:
            break
        t = round(m._timestamp - EPOCH_S, 3)
        if m.get_type() == "LOCAL_POSITION_NED" and m.get_srcComponent() == 1:
            pos[(m.get_srcSystem(), t)] = (m.y / 1000.0, m.x / 1000.0)
        elif m.get_type() == "STATUSTEXT" and m.text.startswith("MISSION END"):
            end = t
    return pos, end


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--tlog", required=True)
    ap.add_argument("--report", required=True)
    ap.add_argument("--scenario", default="paper-3")
    ap.add_argument("--geojson")
    ap.add_argument("--screenshot")
    ap.add_argument("--live-seconds", type=float, default=0.0)
    a = ap.parse_args()
    failures, out = [], {}

    def check(ok, what):
        if not ok:
            failures.append(what)

    report = json.load(open(a.report))
    proc, url = serve([a.bin, "view", a.tlog, "--scenario", a.scenario, "--seed", str(report["seed"]),
                       "--listen", "127.0.0.1:0"])
    try:
        served = json.load(urllib.request.urlopen(url + "mission.json", timeout=10))
        t0 = time.time()
        r = chromium(["--dump-dom", url + "?check"])
        out["browser_s"] = round(time.time() - t0, 2)
        m = re.search(r'<pre id="check">(.*?)</pre>', r.stdout, re.S)
        check(m is not None, "the page wrote no check (script error?)")
        if m is None:
            print(json.dumps({"ok": False, "stderr": r.stderr[-2000:]}))
            print("view_check: " + failures[0], file=sys.stderr)
            return 1
        got = json.loads(m.group(1))
        if a.screenshot:
            os.makedirs(os.path.dirname(a.screenshot) or ".", exist_ok=True)
            chromium([f"--screenshot={os.path.abspath(a.screenshot)}", "--window-size=1200,900",
                      "--hide-scrollbars", url])
            check(os.path.getsize(a.screenshot) > 10_000, "screenshot")
    finally:
        proc.kill()
        proc.wait()

    pos, end = tlog_truth(a.tlog)
    out["first_paint_ms"] = got["first_paint_ms"]
    check(got["first_paint_ms"] <= 1000, f"first paint {got['first_paint_ms']} ms")
    t = round(got["drawn_t"], 3)
    worst = 0.0
    for sysid, name in ((1, "recon"), (2, "jammer")):
        v = got["vehicles"][name]
        truth = pos.get((sysid, t))
        check(truth is not None, f"{name}: no LOCAL_POSITION_NED at {t} s")
        check(v["visible"], f"{name} not drawn on the map")
        if truth is not None:
            err = max(abs(v["at"][0] - truth[0]), abs(v["at"][1] - truth[1]))
            worst = max(worst, err)
            check(err < 0.002, f"{name} drawn {err * 1000:.1f} m from its position")
    out["vehicle_error_m"] = round(worst * 1000, 3)
    last = served["samples"][-1]
    check(len(got["threats"]) == len(served["threats"]) > 1, "threat count")
    for i, (d, s) in enumerate(zip(got["threats"], served["threats"])):
        check(d["visible"], f"{s['name']} not on the map")
        check(abs(d["at"][0] - s["x"]) < 1e-3 and abs(d["at"][1] - s["y"]) < 1e-3, f"{s['name']} at {d['at']}")
        check(abs(d["nominal_r"] - s["radius_km"]) < 1e-3, f"{s['name']} nominal radius {d['nominal_r']}")
        want = s["suppressed_km"] if last["suppressed"] >> i & 1 else s["radius_km"]
        check(abs(d["effective_r"] - want) < 1e-3, f"{s['name']} effective radius {d['effective_r']} != {want}")
    out["threats"] = len(got["threats"])
    check(end is not None and abs(got["timeline_end_s"] - end) < 0.01, f"timeline end {got['timeline_end_s']} vs {end}")
    check(abs(got["slider_max"] - (end or 0)) < 0.01, f"slider max {got['slider_max']}")
    check(got["outcome"] == report["outcome"], f"outcome {got['outcome']} vs {report['outcome']}")
    out.update({"timeline_end_s": got["timeline_end_s"], "outcome": got["outcome"], "samples": got["samples"],
                "events": got["events"], "decisions": got["decisions"]})

    if a.geojson:
        g = json.load(open(a.geojson))
        kinds = [f["properties"]["kind"] for f in g["features"]]
        check(g["type"] == "FeatureCollection", "geojson type")
        check(kinds.count("track") == 2 and kinds.count("threat") == len(served["threats"]), f"geojson {set(kinds)}")
        check(kinds.count("event") == got["events"], "geojson events")
        out["geojson_features"] = len(kinds)

    if a.live_seconds > 0:
        out["live"] = live(a, check)

    out["ok"] = not failures
    print(json.dumps(out))
    if failures:
        print("view_check: " + failures[0], file=sys.stderr)
        return 1
    return 0


def live(a, check):
    """A live run followed through the page's server-sent events (module docs)."""
    here = os.path.dirname(os.path.abspath(__file__))
    sky = os.path.join(here, "..", "firmware-sim", "scenarios", "open-sky.toml")
    proc, url = serve([a.bin, "run", "--realtime", "--model", "homing", "--scenario", sky, "--transport", "memory",
                       "--json", "--view", "127.0.0.1:0"])
    try:
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        cfg = json.loads(re.search(r'<script id="config" type="application/json">(.*?)</script>', page, re.S).group(1))
        start_ms = cfg["wall_start_ms"]
        stream = urllib.request.urlopen(url + "events?from=0,0,0", timeout=10)
        times, lags = [], []
        end = time.time() + a.live_seconds
        while time.time() < end:
            line = stream.readline().decode()
            if not line.startswith("data: "):
                continue
            u = json.loads(line[6:])
            now_ms = time.time() * 1e3
            times.append(now_ms)
            lags.append(now_ms - (start_ms + u["last_s"] * 1e3))
    finally:
        proc.kill()
        proc.wait()
    skip = max(len(lags) // 10, 1)  # the first updates carry the backlog of the page's start
    rate = (len(times) - 1) / ((times[-1] - times[0]) / 1e3) if len(times) > 1 else 0.0
    worst = max(lags[skip:]) if len(lags) > skip else float("inf")
    check(rate >= 5.0, f"live updates at {rate:.1f} Hz")
    check(worst <= 200.0, f"live view {worst:.0f} ms behind")
    return {"updates": len(times), "rate_hz": round(rate, 1), "max_lag_ms": round(worst, 1),
            "median_lag_ms": round(sorted(lags)[len(lags) // 2], 1) if lags else None}


if __name__ == "__main__":
    sys.exit(main())

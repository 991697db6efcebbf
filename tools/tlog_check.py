#!/usr/bin/env python3
"""Interop check of a firmware-sim .tlog with pymavlink, an independent MAVLink decoder.

    tools/tlog_check.py FILE.tlog [--report RUN.json] [--json] [--signing-key KEY]

Decodes FILE with `mavutil.mavlink_connection(FILE)` and checks:
  - no bad packets (pymavlink's BAD_DATA) and every packet is MAVLink 2;
  - the reports a vehicle streams to a ground station (SYS_STATUS, GPS_RAW_INT, ATTITUDE,
    GLOBAL_POSITION_INT, VFR_HUD, ALTITUDE, BATTERY_STATUS, HOME_POSITION, EXTENDED_SYS_STATE)
    come from a vehicle, in the air; with --map-tolerance M each GLOBAL_POSITION_INT is within
    M metres of the LOCAL_POSITION_NED of the same instant placed through the vehicle's
    HOME_POSITION (the worst is `map_error_m` in the summary);
  - every expected message type is present: HEARTBEAT, LOCAL_POSITION_NED,
    SET_POSITION_TARGET_LOCAL_NED, STATUSTEXT;
  - fields within range (docs/spec.md section 9): senders and ids, the mission computer's
    heartbeat type/autopilot, setpoint frame 1 and type_mask 3520, finite values inside
    the envelope, altitude 5000 m, timestamps from 2026-01-01 on and never going back;
  - each vehicle's HEARTBEAT: a fixed wing under one of the mission computer's autopilot
    profiles (tools/autopilots.json: PX4 12, ArduPilot 3), flown at some point in that
    profile's flight mode (OFFBOARD, GUIDED; modes named by pymavlink's mode_string_v10);
  - from the mission computer (1/191) to each vehicle, what its profile sends: every
    per-tick message >= 10 Hz (PX4: setpoints), every per-decision command >= 0.9 Hz
    (ArduPilot: DO_REPOSITION as COMMAND_INT and DO_CHANGE_SPEED), and no per-tick message
    of another profile (ArduPilot ignores setpoints); telemetry >= 10 Hz from each;
  - the story holds: setpoints only from the mission computer (1/191), STATUSTEXT only from
    the mission computer and the vehicles, the MISSION END only from the recon's autopilot
    (1/1, where the judge speaks) and at most once, no vehicle's telemetry silent for more
    than the vehicles' 3 s failsafe timeout between its first and last sample;
  - with --report (the JSON of `firmware-sim run --json`): the tlog agrees with the report
    (setpoints sent, outcome and decision count of the MISSION END STATUSTEXT).
  - with --signing-key (a file of 64 hex characters, as `firmware-sim --signing-key`): every
    frame is signed with that key, verified by pymavlink's own MAVLink 2 signing (signature,
    per-stream timestamps increasing: a replay fails too); an unsigned or badly signed frame
    fails the check.
Exits 0 when every check passes, 1 otherwise (2 for unusable input), listing the failures.

The autopilot profiles (ids, flight modes, what is sent per tick and per decision) are not
written here: they come from tools/autopilots.json, which mission-computer writes from its
one definition (mission-computer/src/autopilot/) and its tests keep equal to it.
"""
import argparse
import json
import math
import os
import sys
from collections import Counter, defaultdict

EPOCH_2026 = 1767225600.0
MAP_M = 100_000.0
MARGIN_M = 20_000.0
EXPECTED = ["HEARTBEAT", "LOCAL_POSITION_NED", "STATUSTEXT"]  # + each profile's per-tick messages
COMPANION = (1, 191)
VEHICLES = {(1, 1), (2, 1)}
RECON = (1, 1)
FAILSAFE_S = 3.0  # docs/spec.md section 9: a vehicle without setpoints for 3 s holds course
PROFILES_JSON = os.path.join(os.path.dirname(os.path.abspath(__file__)), "autopilots.json")
TICK_HZ = 10.0  # per-tick messages go at 20 Hz; half of it passes
DECISION_HZ = 0.9  # per-decision commands go once a second (1 Hz decisions)


def load_profiles(path=PROFILES_JSON):
    """The autopilot profiles by HEARTBEAT.autopilot id, and the id of the default one."""
    with open(path) as f:
        table = json.load(f)
    by_id = {p["mav_autopilot"]: p for p in table["autopilots"]}
    default = next(p["mav_autopilot"] for p in table["autopilots"] if p["name"] == table["default"])
    return by_id, default


def label(msg):
    """A per-tick message's or per-decision command's name in the summary's rate keys."""
    return "setpoint" if msg["name"] == "SET_POSITION_TARGET_LOCAL_NED" else msg["name"].lower().removeprefix("do_")


def sent_key(m):
    """What a frame from the mission computer is, in the profiles' terms: (message, command)."""
    t = m.get_type()
    return (t, m.command if t in ("COMMAND_LONG", "COMMAND_INT") else None)


def finite(*xs):
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


def rate_hz(times):
    if len(times) < 2 or times[-1] <= times[0]:
        return 0.0
    return (len(times) - 1) / (times[-1] - times[0])


def structure(path):
    """Walks the records: 8-byte big-endian timestamp, then one MAVLink 2 packet."""
    with open(path, "rb") as f:
        b = f.read()
    i = n = 0
    while i < len(b):
        p = i + 8
        if p + 3 > len(b) or b[p] != 0xFD:
            return n, f"record {n} at byte {i}: no MAVLink 2 packet after the timestamp"
        ln = 10 + b[p + 1] + 2 + (13 if b[p + 2] & 1 else 0)
        if p + ln > len(b):
            return n, f"record {n} at byte {i}: truncated"
        i, n = p + ln, n + 1
    return n, None


# The reports a vehicle streams to a ground station (firmware-sim's vehicle telemetry).
REPORTS = {"SYS_STATUS", "GPS_RAW_INT", "ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD", "ALTITUDE",
           "BATTERY_STATUS", "HOME_POSITION", "EXTENDED_SYS_STATE"}
METRES_PER_E7 = 0.011131884502  # ArduPilot's LOCATION_SCALING_FACTOR


def to_local(home, lat, lon):
    """North, east metres of a latitude/longitude (1e-7 degree) from home: ArduPilot's
    flat-earth conversion, as mission_computer::Home."""
    mean = (home[0] + (lat - home[0]) * 0.5) * 1e-7
    return ((lat - home[0]) * METRES_PER_E7,
            (lon - home[1]) * METRES_PER_E7 * max(math.cos(math.radians(mean)), 0.01))


def check(path, report=None, profiles=None, map_tolerance_m=None):
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil  # noqa: E402 (after MAVLINK20 is set)

    profiles, default_id = profiles or load_profiles()
    known_ids = " or ".join(str(i) for i in profiles)
    failures = []
    counts = Counter()
    sent_times = defaultdict(list)  # (message, command, target system) -> times, from 1/191
    telemetry_times = defaultdict(list)
    autopilots = {}
    modes = defaultdict(set)
    end_texts = []
    homes, globals_, locals_ = {}, defaultdict(list), {}
    bad = 0
    last_t = None
    first_t = None

    def fail(msg):
        if len(failures) < 50:
            failures.append(msg)

    conn = mavutil.mavlink_connection(path, dialect="common")
    while True:
        m = conn.recv_match()
        if m is None:
            break
        t = m.get_type()
        if t == "BAD_DATA":
            bad += 1
            continue
        counts[t] += 1
        ts = getattr(m, "_timestamp", None)
        if ts is None or not finite(ts) or ts < EPOCH_2026:
            fail(f"{t}: timestamp {ts} before 2026-01-01")
        elif last_t is not None and ts < last_t:
            fail(f"{t}: timestamp goes back from {last_t} to {ts}")
        if ts is not None:
            last_t = ts
            first_t = ts if first_t is None else first_t
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src[0] > 255:
            fail(f"{t}: system id {src[0]} > 255")
        if t == "HEARTBEAT":
            if src == COMPANION:
                if m.type != 18 or m.autopilot != 8:
                    fail(f"companion HEARTBEAT type {m.type} autopilot {m.autopilot}, want 18/8")
            elif src not in VEHICLES:
                fail(f"HEARTBEAT from unexpected sender {src}")
            else:
                if m.type != 1 or m.autopilot not in profiles:
                    fail(f"vehicle {src} HEARTBEAT type {m.type} autopilot {m.autopilot}, want 1 and {known_ids}")
                elif autopilots.setdefault(src[0], m.autopilot) != m.autopilot:
                    fail(f"vehicle {src} changed autopilot to {m.autopilot}")
                modes[src[0]].add(mavutil.mode_string_v10(m))
        elif t == "COMMAND_INT" and m.command == 192:  # MAV_CMD_DO_REPOSITION
            if src != COMPANION:
                fail(f"DO_REPOSITION from {src}, not the mission computer")
            if m.target_system not in (1, 2) or m.frame not in (3, 6):
                fail(f"DO_REPOSITION to {m.target_system} in frame {m.frame}")
            if not (abs(m.x) <= 900_000_000 and abs(m.y) <= 1_800_000_000 and finite(m.z)):
                fail(f"DO_REPOSITION to lat/lon {m.x}/{m.y} alt {m.z}")
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            if src != COMPANION:
                fail(f"setpoint from {src}, not the mission computer")
            if m.coordinate_frame != 1 or m.type_mask != 3520:
                fail(f"setpoint frame {m.coordinate_frame} type_mask {m.type_mask}, want 1/3520")
            if m.target_system not in (1, 2) or m.target_component != 1:
                fail(f"setpoint to {m.target_system}/{m.target_component}")
            vals = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
            speed = math.hypot(m.vx, m.vy) if finite(m.vx, m.vy) else float("nan")
            if not finite(*vals):
                fail(f"non-finite setpoint {vals}")
            elif not (-MARGIN_M < m.x < MAP_M + MARGIN_M and -MARGIN_M < m.y < MAP_M + MARGIN_M):
                fail(f"setpoint position ({m.x}, {m.y}) outside the map + 20 km")
            elif m.z != -5000.0 or m.vz != 0.0:
                fail(f"setpoint altitude {m.z} / vz {m.vz}")
            elif not (speed == 0.0 or 49.99 <= speed <= 200.01):
                fail(f"setpoint speed {speed:.2f} m/s outside 0 or [50, 200]")
        elif t == "LOCAL_POSITION_NED":
            if src not in VEHICLES:
                fail(f"LOCAL_POSITION_NED from unexpected sender {src}")
            vals = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
            if not finite(*vals):
                fail(f"non-finite telemetry {vals}")
            elif m.z != -5000.0 or math.hypot(m.vx, m.vy) > 300.0:
                fail(f"telemetry altitude {m.z} or speed {math.hypot(m.vx, m.vy):.1f}")
            if src in VEHICLES:
                telemetry_times[src[0]].append(ts)
                locals_[(src[0], ts)] = (m.x, m.y, m.vx, m.vy)
        elif t in REPORTS:
            # What a ground station's map and instruments read: GLOBAL_POSITION_INT against
            # the LOCAL_POSITION_NED of the same instant placed through HOME_POSITION.
            if src not in VEHICLES:
                fail(f"{t} from unexpected sender {src}")
            elif t == "HOME_POSITION":
                homes[src[0]] = (m.latitude, m.longitude)
            elif t == "GLOBAL_POSITION_INT":
                globals_[src[0]].append((ts, m.lat, m.lon, m.vx, m.vy))
            elif t == "EXTENDED_SYS_STATE" and m.landed_state != 2:
                fail(f"vehicle {src[0]} landed state {m.landed_state}, not in the air")
            elif t == "VFR_HUD" and not finite(m.airspeed, m.groundspeed):
                fail(f"VFR_HUD {m.airspeed} {m.groundspeed}")
        elif t == "STATUSTEXT":
            text = m.text if isinstance(m.text, str) else m.text.decode("utf-8", "replace")
            if src != COMPANION and src not in VEHICLES:
                fail(f"STATUSTEXT `{text}` from unexpected sender {src}")
            if text.startswith("MISSION END"):
                if src != RECON:
                    fail(f"`{text}` from {src}, not the recon autopilot {RECON} that announces the end")
                else:
                    end_texts.append(text)
        if src == COMPANION and hasattr(m, "target_system"):
            sent_times[sent_key(m) + (m.target_system,)].append(ts)

    map_error_m = None
    for sysid, fixes in globals_.items():
        if sysid not in homes:
            continue  # ArduPlane sends its home on request only
        for ts, lat, lon, vx, vy in fixes:
            local = locals_.get((sysid, ts))
            if local is None:
                continue
            n, e = to_local(homes[sysid], lat, lon)
            err = math.hypot(n - local[0], e - local[1])
            map_error_m = err if map_error_m is None else max(map_error_m, err)
    if map_error_m is not None and map_tolerance_m is not None and map_error_m > map_tolerance_m:
        fail(f"GLOBAL_POSITION_INT {map_error_m:.2f} m from LOCAL_POSITION_NED (> {map_tolerance_m} m)")
    if len(end_texts) > 1:
        fail(f"{len(end_texts)} MISSION END texts: {end_texts}")
    for sysid in (1, 2):
        times = telemetry_times[sysid]
        for a, b in zip(times, times[1:]):
            if b - a > FAILSAFE_S:
                fail(f"telemetry from vehicle {sysid} silent for {b - a:.2f} s from t = {a - (first_t or 0):.2f} s "
                     f"(beyond the {FAILSAFE_S:.0f} s failsafe)")
                break
    if bad:
        fail(f"{bad} bad packets")
    records, broken = structure(path)
    if broken:
        fail(f"tlog structure: {broken}")
    elif records != sum(counts.values()):
        fail(f"{records} records but pymavlink decoded {sum(counts.values())} messages")
    # A vehicle not heard from is taken to fly the default profile.
    flown = {sysid: profiles[autopilots.get(sysid, default_id)] for sysid in (1, 2)}
    expected = EXPECTED + [m["message"] for p in flown.values() for m in p["per_tick"]]
    for t in dict.fromkeys(expected):
        if counts[t] == 0:
            fail(f"no {t}")
    every_tick = {(m["message"], m["command"]): m for p in profiles.values() for m in p["per_tick"]}
    rates = {}
    for sysid in (1, 2):
        p = flown[sysid]
        for least, msgs in ((TICK_HZ, p["per_tick"]), (DECISION_HZ, p["per_decision"])):
            for msg in msgs:
                r = rate_hz(sent_times[(msg["message"], msg["command"], sysid)])
                rates[f"{label(msg)}_hz_{sysid}"] = round(r, 3)
                if r < least:
                    fail(f"{label(msg)} rate to vehicle {sysid}: {r:.2f} Hz < {least:g} Hz")
        mine = {(m["message"], m["command"]) for m in p["per_tick"]}
        for key, msg in every_tick.items():
            if key not in mine and sent_times[key + (sysid,)]:
                fail(f"{label(msg)}s streamed to {p['name']} vehicle {sysid} (it ignores them)")
        want = p["flight_mode_name"]
        if want not in modes[sysid]:
            fail(f"vehicle {sysid} never reported {want} (modes seen: {sorted(modes[sysid])})")
        r = rate_hz(telemetry_times[sysid])
        rates[f"telemetry_hz_{sysid}"] = round(r, 3)
        if r < 10.0:
            fail(f"telemetry rate from vehicle {sysid}: {r:.2f} Hz < 10 Hz")

    summary = {
        "file": path,
        "messages": dict(counts),
        "bad_packets": bad,
        "duration_s": round((last_t or 0) - (first_t or 0), 3),
        **rates,
        "autopilots": {str(k): v for k, v in sorted(autopilots.items())},
        "modes": {str(k): sorted(v) for k, v in sorted(modes.items())},
        "mission_end": end_texts[-1] if end_texts else None,
        "map_error_m": None if map_error_m is None else round(map_error_m, 3),
    }
    if report is not None:
        sent = counts["SET_POSITION_TARGET_LOCAL_NED"]
        if report.get("setpoints_sent") != sent:
            fail(f"report setpoints_sent {report.get('setpoints_sent')} != tlog {sent}")
        if not end_texts:
            fail("no MISSION END STATUSTEXT to compare with the report")
        else:
            words = end_texts[-1].split()
            # "MISSION END <outcome> step <n>"
            if len(words) < 5 or words[2] != report.get("outcome") or words[4] != str(report.get("steps")):
                fail(f"tlog says `{end_texts[-1]}`, report says {report.get('outcome')} after {report.get('steps')}")
    return failures, summary


def read_key(path):
    """The 32-byte key in a file of 64 hex characters (whitespace ignored); one-line errors."""
    try:
        with open(path, "rb") as f:
            text = f.read(4097)
    except OSError as e:
        raise ValueError(f"signing key {path}: {e.strerror}") from None
    digits = b"".join(text.split())
    if len(text) > 4096 or len(digits) != 64:
        raise ValueError(f"signing key {path}: expected 64 hex characters (32 bytes), found {len(digits)}")
    try:
        return bytes.fromhex(digits.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise ValueError(f"signing key {path}: not hex") from None


def check_signatures(path, key):
    """Verifies every frame's MAVLink 2 signature with pymavlink; returns failure lines."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil  # noqa: E402

    refused = []
    conn = mavutil.mavlink_connection(path, dialect="common")
    # initial_timestamp 0: a log is checked after the fact, so the one-minute window for a
    # new stream is measured from the log's own timestamps, not from today's clock.
    conn.setup_signing(key, sign_outgoing=False, initial_timestamp=0, link_id=0,
                       allow_unsigned_callback=lambda mav, msg_id: refused.append(msg_id) and False)
    good = 0
    while True:
        m = conn.recv_match()
        if m is None:
            break
        if m.get_type() != "BAD_DATA":
            good += 1
    s = conn.mav.signing
    bad = s.badsig_count
    unsigned = len(refused) - bad
    if bad or unsigned:
        return [f"signatures: {unsigned} unsigned and {bad} badly signed or replayed frames of {good + len(refused)} "
                "with the key from --signing-key"]
    if good == 0:
        return ["signatures: no frame verified"]
    return []


def commanded(summary):
    """How each vehicle was commanded: the rate of each message its profile sends."""
    parts = []
    for sysid in (1, 2):
        for k, v in summary.items():
            if k.endswith(f"_hz_{sysid}") and not k.startswith("telemetry"):
                parts.append(f"{k[:-len(f'_hz_{sysid}')]} to {sysid} {v} Hz")
    return ", ".join(parts)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("tlog")
    ap.add_argument("--report", help="JSON report of `firmware-sim run --json` to compare with")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--signing-key", metavar="FILE", help="verify every frame's MAVLink 2 signature with this key")
    ap.add_argument("--map-tolerance", type=float, metavar="M",
                    help="fail if a GLOBAL_POSITION_INT is farther than M metres from the LOCAL_POSITION_NED "
                         "of the same instant placed through HOME_POSITION (a run without --noise)")
    a = ap.parse_args()
    key = None
    if a.signing_key:
        try:
            key = read_key(a.signing_key)
        except ValueError as e:
            print(f"tlog_check: {e}", file=sys.stderr)
            return 2
    if not os.path.isfile(a.tlog) or os.path.getsize(a.tlog) == 0:
        print(f"tlog_check: {a.tlog}: no such file or empty", file=sys.stderr)
        return 2
    try:
        profiles = load_profiles()
    except (OSError, ValueError, KeyError, StopIteration) as e:
        print(f"tlog_check: {PROFILES_JSON}: {e!r}", file=sys.stderr)
        return 2
    report = None
    if a.report:
        try:
            with open(a.report) as f:
                report = json.load(f)
        except (OSError, ValueError) as e:
            print(f"tlog_check: --report {a.report}: {e}", file=sys.stderr)
            return 2
    try:
        failures, summary = check(a.tlog, report, profiles, a.map_tolerance)
        if key is not None:
            failures += check_signatures(a.tlog, key)
            summary["signatures_verified"] = not failures
    except Exception as e:  # pymavlink raising on input it cannot read is a failure too
        print(f"tlog_check: {a.tlog}: pymavlink failed: {e!r}", file=sys.stderr)
        return 1
    summary["ok"] = not failures
    summary["failures"] = failures
    if a.json:
        print(json.dumps(summary))
    else:
        print(f"tlog_check: {a.tlog}: {sum(summary['messages'].values())} messages {summary['messages']}, "
              f"{summary['duration_s']} s, {commanded(summary)}, "
              f"telemetry {summary['telemetry_hz_1']}/{summary['telemetry_hz_2']} Hz, "
              f"modes {summary['modes']}; {summary['mission_end']}")
        for f in failures:
            print(f"  FAIL {f}")
        print("tlog_check: OK" if not failures else f"tlog_check: {len(failures)} failure(s)")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())

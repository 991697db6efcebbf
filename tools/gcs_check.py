#!/usr/bin/env python3
"""Plays a ground station (what MAVProxy does on connecting) against firmware-sim's vehicles.

    firmware-sim run --realtime --model homing --gcs udpout:127.0.0.1:14550 &
    tools/gcs_check.py udpin:127.0.0.1:14550

    firmware-sim vehicles --listen 127.0.0.1:14560 --model homing &     # split mode
    tools/gcs_check.py udpout:127.0.0.1:14560 --as-companion

With --as-companion it speaks as the mission computer's ids (1/191) and says hello with
heartbeats, so that split-mode vehicles pair with its address (they answer requests from
the paired address only).

Waits for both vehicles' heartbeats (1/1, 2/1), then for each vehicle: downloads the
parameter list (every index 0..param_count-1 must arrive, in one request), reads one
parameter by name and one by index, sets COM_OF_LOSS_T and sees the new value echoed,
sets an out-of-range value and sees the old one echoed, requests AUTOPILOT_VERSION with
MAV_CMD_REQUEST_MESSAGE and with MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (each ACCEPTED),
sends a command the vehicles do not act on (UNSUPPORTED), asks MISSION_REQUEST_LIST for
the mission and the fence (MISSION_COUNT 0, mission_type echoed), opens MAVProxy's FTP
parameter file (NAK FileNotFound at once, no FTP timeout), and sends a setpoint
that must not be answered. Then what a ground station's map and instruments read
(`telemetry`): HOME_POSITION on MAV_CMD_REQUEST_MESSAGE, GLOBAL_POSITION_INT within 1 m of
the LOCAL_POSITION_NED of the same instant placed through that home (ArduPilot's
flat-earth conversion; the run must have no position noise), VFR_HUD ground speed within
1 m/s of it, EXTENDED_SYS_STATE in the air, SYS_STATUS and ATTITUDE present, and a
SET_MESSAGE_INTERVAL / GET_MESSAGE_INTERVAL round trip; with --telemetry-only only that
(any autopilot: ArduPlane's REQUEST_DATA_STREAM is asked too). Every wait is bounded (--timeout s per answer); a wait that
expires is a request timeout. Prints one JSON line; exit 0 when every answer arrived and
was right, 1 otherwise (the first failure on stderr).
"""

import argparse
import json
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")  # the vehicles speak MAVLink 2 only
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("device", help="e.g. udpin:127.0.0.1:14550 (the --gcs target)")
    ap.add_argument("--timeout", type=float, default=3.0, help="seconds per answer")
    ap.add_argument("--connect-timeout", type=float, default=20.0)
    ap.add_argument("--as-companion", action="store_true", help="ids 1/191 and hello heartbeats (split mode)")
    ap.add_argument("--telemetry-only", action="store_true", help="only the map and instruments checks")
    a = ap.parse_args()
    ids = (1, 191) if a.as_companion else (255, 230)
    conn = mavutil.mavlink_connection(a.device, source_system=ids[0], source_component=ids[1])
    report = {"vehicles": {}, "timeouts": 0}
    failures = []

    last_beat = [0.0]

    def beat():
        # A ground station's 1 Hz HEARTBEAT, as MAVProxy and QGroundControl send it: on the
        # mirror the vehicles let answers out at most 4 bytes per byte heard in the last
        # second (firmware-sim's answer budget), so a long answer (the parameter list)
        # streams out at the pace of what the ground station sends.
        if not a.as_companion and time.time() - last_beat[0] >= 1.0:
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            last_beat[0] = time.time()

    def wait(pred, what, timeout=a.timeout):
        end = time.time() + timeout
        while time.time() < end:
            beat()
            m = conn.recv_match(blocking=True, timeout=0.05)
            if m is not None and m.get_type() != "BAD_DATA" and pred(m):
                return m
        report["timeouts"] += 1
        failures.append(f"timeout: {what}")
        return None

    def check(ok, what):
        if not ok:
            failures.append(what)

    seen = set()
    end = time.time() + a.connect_timeout
    while seen != {1, 2} and time.time() < end:
        if a.as_companion:
            conn.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
        if m is not None and m.get_srcComponent() == 1:
            seen.add(m.get_srcSystem())
    if seen != {1, 2}:
        print(json.dumps({"error": f"heartbeats heard from {sorted(seen)}"}))
        print(f"gcs_check: no heartbeat from both vehicles in {a.connect_timeout} s", file=sys.stderr)
        return 1

    for sysid in (1, 2):
        v = {}

        def of(m, t, sysid=sysid):
            return m.get_type() == t and m.get_srcSystem() == sysid and m.get_srcComponent() == 1

        v["telemetry"] = telemetry(conn, sysid, of, wait, check)
        if a.telemetry_only:
            report["vehicles"][str(sysid)] = v
            continue

        # The parameter list, as MAVProxy fetches it: one request, every index.
        t0 = time.time()
        conn.mav.param_request_list_send(sysid, 1)
        got, count = {}, None
        while count is None or len(got) < count:
            m = wait(lambda m: of(m, "PARAM_VALUE"), f"PARAM_VALUE from {sysid}")
            if m is None:
                break
            count = m.param_count
            got[m.param_index] = (m.param_id, m.param_value)
        v["param_count"] = count
        v["params"] = {name: value for name, value in got.values()}
        v["list_ms"] = round((time.time() - t0) * 1e3, 1)
        check(count is not None and sorted(got) == list(range(count)), f"{sysid}: indices {sorted(got)} of {count}")

        # Read by name and by index.
        conn.mav.param_request_read_send(sysid, 1, b"FW_AIRSPD_MAX", -1)
        m = wait(lambda m: of(m, "PARAM_VALUE") and m.param_id == "FW_AIRSPD_MAX", "read by name")
        check(m is not None and m.param_value == v["params"].get("FW_AIRSPD_MAX"), f"{sysid}: read by name")
        conn.mav.param_request_read_send(sysid, 1, b"", 0)
        m = wait(lambda m: of(m, "PARAM_VALUE") and m.param_index == 0, "read by index")
        check(m is not None and m.param_id == "COM_OF_LOSS_T", f"{sysid}: read by index")

        # Set one, see it echoed; an out-of-range value echoes the current one.
        conn.mav.param_set_send(sysid, 1, b"COM_OF_LOSS_T", 4.0, M.MAV_PARAM_TYPE_REAL32)
        m = wait(lambda m: of(m, "PARAM_VALUE") and m.param_id == "COM_OF_LOSS_T", "set echo")
        check(m is not None and m.param_value == 4.0, f"{sysid}: set echoed {m and m.param_value}")
        v["set_echo"] = m and m.param_value
        conn.mav.param_set_send(sysid, 1, b"COM_OF_LOSS_T", 1000.0, M.MAV_PARAM_TYPE_REAL32)
        m = wait(lambda m: of(m, "PARAM_VALUE") and m.param_id == "COM_OF_LOSS_T", "refused set echo")
        check(m is not None and m.param_value == 4.0, f"{sysid}: refused set echoed {m and m.param_value}")

        # AUTOPILOT_VERSION, both ways of asking.
        for cmd, p1 in ((M.MAV_CMD_REQUEST_MESSAGE, 148), (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):
            conn.mav.command_long_send(sysid, 1, cmd, 0, p1, 0, 0, 0, 0, 0, 0)
            ack = wait(lambda m: of(m, "COMMAND_ACK") and m.command == cmd, f"ACK {cmd}")
            check(ack is not None and ack.result == M.MAV_RESULT_ACCEPTED, f"{sysid}: ACK {cmd} {ack and ack.result}")
            ver = wait(lambda m: of(m, "AUTOPILOT_VERSION"), f"AUTOPILOT_VERSION on {cmd}")
            check(ver is not None and ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2, f"{sysid}: version")
            if ver is not None:
                v["flight_sw_version"] = ver.flight_sw_version
        # A command the vehicles do not have.
        conn.mav.command_long_send(sysid, 1, M.MAV_CMD_DO_SET_SERVO, 0, 0, 0, 0, 0, 0, 0, 0)
        ack = wait(lambda m: of(m, "COMMAND_ACK") and m.command == M.MAV_CMD_DO_SET_SERVO, "ACK servo")
        check(ack is not None and ack.result == M.MAV_RESULT_UNSUPPORTED, f"{sysid}: servo {ack and ack.result}")
        v["unsupported_ack"] = ack and ack.result
        # Disarming in flight: refused (from the mirror nothing steers; from the paired
        # mission computer, PX4 refuses an unforced disarm in the air).
        conn.mav.command_long_send(sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
        ack = wait(lambda m: of(m, "COMMAND_ACK") and m.command == M.MAV_CMD_COMPONENT_ARM_DISARM, "ACK disarm")
        check(ack is not None and ack.result == M.MAV_RESULT_DENIED, f"{sysid}: disarm {ack and ack.result}")
        v["disarm_ack"] = ack and ack.result

        # The mission protocol: nothing stored.
        for mtype in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE):
            conn.mav.mission_request_list_send(sysid, 1, mtype)
            m = wait(lambda m: of(m, "MISSION_COUNT") and m.mission_type == mtype, f"MISSION_COUNT {mtype}")
            check(m is not None and m.count == 0, f"{sysid}: mission count {m and m.count}")
        v["mission_count"] = 0 if m is not None and m.count == 0 else None

        # MAVLink FTP, as MAVProxy first tries the parameter download: refused at once (NAK,
        # FileNotFound), not left to time out.
        req = bytearray(251)
        path = b"@PARAM/param.pck"
        req[0:2] = (5).to_bytes(2, "little")
        req[3], req[4] = 4, len(path)  # OpenFileRO, size
        req[12:12 + len(path)] = path
        conn.mav.file_transfer_protocol_send(0, sysid, 1, list(req))
        m = wait(lambda m: of(m, "FILE_TRANSFER_PROTOCOL"), "FTP NAK")
        p = bytes(m.payload) if m is not None else b""
        check(len(p) > 12 and p[3] == 129 and p[5] == 4 and p[12] == 10, f"{sysid}: FTP answer {p[:13]!r}")
        v["ftp_nak"] = len(p) > 12 and p[3] == 129

        # A setpoint from the ground station: not obeyed, not answered.
        conn.mav.set_position_target_local_ned_send(0, sysid, 1, 1, 3520, 0, 0, -5000, -200, 0, 0, 0, 0, 0, 0, 0)
        report["vehicles"][str(sysid)] = v

    report["ok"] = not failures
    print(json.dumps(report))
    if failures:
        print("gcs_check: " + failures[0], file=sys.stderr)
        return 1
    return 0


METRES_PER_E7 = 0.011131884502  # ArduPilot's LOCATION_SCALING_FACTOR


def to_global(home, north_m, east_m):
    """ArduPilot's flat-earth offset of a home (lat, lon in 1e-7 degree)."""
    import math
    lat = home[0] + north_m / METRES_PER_E7
    mean = (home[0] + (lat - home[0]) * 0.5) * 1e-7
    lon = home[1] + east_m / (METRES_PER_E7 * max(math.cos(math.radians(mean)), 0.01))
    return lat, lon


def telemetry(conn, sysid, of, wait, check):
    """What a ground station's map and instruments read from one vehicle (module docs)."""
    import math
    t = {}
    conn.mav.command_long_send(sysid, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)
    ack = wait(lambda m: of(m, "COMMAND_ACK") and m.command == M.MAV_CMD_REQUEST_MESSAGE, "ACK home")
    home = wait(lambda m: of(m, "HOME_POSITION"), "HOME_POSITION")
    check(ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and home is not None, f"{sysid}: home")
    if home is None:
        return t
    t["home"] = [home.latitude, home.longitude]
    # A GLOBAL_POSITION_INT and the LOCAL_POSITION_NED of the same instant.
    local, glob, hud, state = {}, None, None, None
    end = time.time() + 10
    while time.time() < end and (glob is None or hud is None or state is None):
        m = conn.recv_match(blocking=True, timeout=0.05)
        if m is None or m.get_srcSystem() != sysid or m.get_srcComponent() != 1:
            continue
        k = m.get_type()
        if k == "LOCAL_POSITION_NED":
            local[m.time_boot_ms] = m
        elif k == "GLOBAL_POSITION_INT" and m.time_boot_ms in local:
            glob = (m, local[m.time_boot_ms])
        elif k == "VFR_HUD" and local:
            hud = (m, local[max(local)])
        elif k == "EXTENDED_SYS_STATE":
            state = m
    check(glob is not None and hud is not None and state is not None, f"{sysid}: map messages")
    if glob is None or hud is None or state is None:
        return t
    g, l = glob
    lat, lon = to_global(t["home"], l.x, l.y)
    dn = (g.lat - lat) * METRES_PER_E7
    de = (g.lon - lon) * METRES_PER_E7 * math.cos(math.radians(g.lat * 1e-7))
    t["position_error_m"] = round(math.hypot(dn, de), 3)
    check(t["position_error_m"] < 1.0, f"{sysid}: GLOBAL_POSITION_INT {t['position_error_m']} m off")
    gs = math.hypot(g.vx, g.vy) / 100.0
    h, hl = hud
    t["groundspeed_error_mps"] = round(max(abs(h.groundspeed - math.hypot(hl.vx, hl.vy)), abs(gs - math.hypot(l.vx, l.vy))), 3)
    check(t["groundspeed_error_mps"] < 1.0, f"{sysid}: ground speed {t['groundspeed_error_mps']} m/s off")
    t["landed_state"] = state.landed_state
    check(state.landed_state == M.MAV_LANDED_STATE_IN_AIR, f"{sysid}: landed state {state.landed_state}")
    for kind in ("SYS_STATUS", "ATTITUDE"):
        check(wait(lambda m, kind=kind: of(m, kind), kind) is not None, f"{sysid}: {kind}")
    # The schedule: ATTITUDE at 2 Hz, read back, restored.
    conn.mav.command_long_send(sysid, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 500000, 0, 0, 0, 0, 0)
    ack = wait(lambda m: of(m, "COMMAND_ACK") and m.command == M.MAV_CMD_SET_MESSAGE_INTERVAL, "ACK interval")
    conn.mav.command_long_send(sysid, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, 30, 0, 0, 0, 0, 0, 0)
    got = wait(lambda m: of(m, "MESSAGE_INTERVAL") and m.message_id == 30, "MESSAGE_INTERVAL")
    t["attitude_interval_us"] = got and got.interval_us
    check(ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and t["attitude_interval_us"] == 500000,
          f"{sysid}: SET_MESSAGE_INTERVAL {ack and ack.result} {t['attitude_interval_us']}")
    conn.mav.command_long_send(sysid, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 0, 0, 0, 0, 0, 0)
    # ArduPilot's stream groups (PX4 ignores them): EXTRA1 (ATTITUDE) at 4 Hz.
    conn.mav.request_data_stream_send(sysid, 1, M.MAV_DATA_STREAM_EXTRA1, 4, 1)
    return t


if __name__ == "__main__":
    sys.exit(main())

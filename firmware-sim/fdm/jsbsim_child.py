"""The JSBSim co-simulation child of firmware-sim (`--fdm jsbsim`).

It holds the two aircraft of a mission as two JSBSim models and steps them in lock-step with
its parent over stdin/stdout, binary little-endian float64, no text after the handshake:

  argv: MODEL DT_S SUBSTEPS
  parent -> child, once: 2 x INIT (north_m, east_m, alt_m, course_deg, tas_mps,
                                   wind_north_mps, wind_east_mps)
  child -> parent, once: 2 x STATE, then 2 x TRIM (aileron, elevator, throttle, rudder)
  then per tick: parent -> 2 x CONTROL (aileron, elevator, throttle, rudder; JSBSim's
                 fcs/*-cmd-norm), child runs SUBSTEPS steps of DT_S and answers 2 x STATE.
  STATE = north_m, east_m, alt_m, v_north, v_east, v_down (ground, m/s), tas_mps,
          roll, pitch, yaw (rad, yaw from north clockwise), p, q, r (rad/s, body),
          load factor (g), alpha (rad)

It flies no autopilot: the inner loops (bank, speed and altitude to surfaces and throttle)
are the parent's (firmware-sim/src/vehicle/control.rs). It exits on stdin EOF and, on Linux,
when its parent dies (PR_SET_PDEATHSIG). Positions are JSBSim's own geodetic latitude and
longitude around (0, 0), mapped to metres with the WGS84 radii at the equator.
"""
import os
import struct
import sys

try:
    import jsbsim
except ImportError:
    sys.stderr.write("no-jsbsim\n")
    sys.exit(3)

A_M = 6378137.0  # WGS84 equatorial radius: metres of east per radian of longitude at lat 0
M_M = 6335439.0  # WGS84 meridian radius at the equator: metres of north per radian of lat
FT = 0.3048
N_STATE = 15


def die_with_parent():
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:
            sys.exit(0)
    except Exception:
        pass


def read_exact(stream, n):
    buf = b""
    while len(buf) < n:
        chunk = stream.read(n - len(buf))
        if not chunk:
            sys.exit(0)
        buf += chunk
    return buf


class Aircraft:
    STATE_PROPS = (
        "position/lat-geod-rad", "position/long-gc-rad", "position/h-sl-meters",
        "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
        "velocities/vt-fps", "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
        "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
        "forces/load-factor", "aero/alpha-rad",
    )
    CONTROLS = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/throttle-cmd-norm",
                "fcs/rudder-cmd-norm")

    def __init__(self, model, dt, init):
        north, east, alt, course_deg, tas, wn, we = init
        f = jsbsim.FGFDMExec(None)
        f.set_debug_level(0)
        if not f.load_model(model):
            sys.stderr.write("no-model %s\n" % model)
            sys.exit(4)
        f.set_dt(dt)
        f["ic/lat-geod-rad"] = north / M_M
        f["ic/long-gc-rad"] = east / A_M
        f["ic/h-sl-ft"] = alt / FT
        f["ic/psi-true-deg"] = course_deg
        f["ic/vt-fps"] = tas / FT
        f["atmosphere/wind-north-fps"] = wn / FT
        f["atmosphere/wind-east-fps"] = we / FT
        f.run_ic()
        f["propulsion/set-running"] = -1
        try:
            f.do_trim(1)
        except Exception:
            sys.stderr.write("no-trim %s %.1f m/s at %.0f m\n" % (model, tas, alt))
            sys.exit(5)
        pm = f.get_property_manager()
        self.f = f
        self.state = [pm.get_node(p, False) for p in self.STATE_PROPS]
        self.controls = [pm.get_node(p, False) for p in self.CONTROLS]

    def trim(self):
        return [c.get_double_value() for c in self.controls]

    def read(self):
        s = [n.get_double_value() for n in self.state]
        s[0] *= M_M
        s[1] *= A_M
        for i in (3, 4, 5, 6):
            s[i] *= FT
        return s


def main():
    model, dt, substeps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    die_with_parent()
    # JSBSim prints (trim reports) to fd 1: the protocol gets its own copy of the pipe and
    # fd 1 goes to /dev/null.
    stdout = os.fdopen(os.dup(1), "wb")
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    stdin = sys.stdin.buffer
    inits = struct.unpack("<14d", read_exact(stdin, 14 * 8))
    craft = [Aircraft(model, dt, inits[0:7]), Aircraft(model, dt, inits[7:14])]
    fmt_state = "<%dd" % (2 * N_STATE)
    stdout.write(struct.pack(fmt_state, *(craft[0].read() + craft[1].read())))
    stdout.write(struct.pack("<8d", *(craft[0].trim() + craft[1].trim())))
    stdout.flush()
    unpack = struct.Struct("<8d").unpack
    pack = struct.Struct(fmt_state).pack
    while True:
        u = unpack(read_exact(stdin, 64))
        out = []
        for k, a in enumerate(craft):
            for c, v in zip(a.controls, u[4 * k:4 * k + 4]):
                c.set_double_value(v)
            for _ in range(substeps):
                a.f.run()
            out += a.read()
        stdout.write(pack(*out))
        stdout.flush()


if __name__ == "__main__":
    main()

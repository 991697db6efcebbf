//! The mission computer: a sans-IO state machine. Decoded frames and the current time go in
//! ([`MissionComputer::handle`]); frames to send come out ([`MissionComputer::poll`]). It owns
//! no clock and no socket, so the same core runs in lock-step, in real time, over UDP or in
//! memory.
//!
//! # What it does
//!
//! - Keeps a track per vehicle from `LOCAL_POSITION_NED` (system 1 / 2, component 1): position,
//!   ground velocity and the vehicle's `time_boot_ms`. Older or repeated samples (reordered or
//!   duplicated packets) are ignored; non-finite or absurd values and frames from any other
//!   sender are counted in [`ComputerStats::rejected`].
//! - Once per decision period ([`Config::decision_us`], at `start_us + k * decision_us`) it
//!   dead-reckons both tracks to the decision time, updates its own [`MissionState`] with
//!   [`MissionState::after_move`] (so dwell, track and time features match training), encodes
//!   the observation with the runtime's one encoder, asks its [`Brain`], decodes the action
//!   and turns it into [`Setpoint::for_command`]: where each vehicle should be at the next
//!   decision.
//! - Every [`Config::setpoint_us`] (default 50 ms, 20 Hz) it sends the current
//!   `SET_POSITION_TARGET_LOCAL_NED` to each vehicle; a HEARTBEAT every second.
//! - Telemetry timeout: a vehicle silent for more than [`Config::telemetry_timeout_us`]
//!   (default 2 s, shorter than the vehicles' 3 s failsafe) makes it command a safe loiter to
//!   both vehicles (orbit the last known position at minimum speed) and say so in STATUSTEXT;
//!   fresh telemetry from both resumes the policy at the next decision, also announced.
//! - Envelope guard: a setpoint that is not finite or leaves the envelope
//!   ([`setpoint_in_envelope`]) is never sent; the loiter is sent instead and counted.

use crate::brain::Brain;
use crate::wire::{
    self, Frame, SetpointFields, AUTOPILOT_COMPID, COMPANION_COMPID, COMPANION_SYSID, JAMMER_SYSID,
    RECON_SYSID,
};
use mavlink::dialects::common::{MavMessage, MavSeverity};
use runtime::action::{SPEED_MAX_MPS, SPEED_MIN_MPS};
use runtime::mission::{MissionState, ALTITUDE_KM, MAP_KM};
use runtime::{Setpoint, ThreatMap, Uav, Vec2};

/// Timing of the mission computer, µs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    /// Mission clock start: decision k happens at `start_us + k * decision_us`.
    pub start_us: u64,
    /// Decision period (SPEC: 1 s).
    pub decision_us: u64,
    /// Setpoint period (20 Hz).
    pub setpoint_us: u64,
    /// Heartbeat period (1 Hz).
    pub heartbeat_us: u64,
    /// A vehicle silent for longer than this triggers the safe loiter.
    pub telemetry_timeout_us: u64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            start_us: 0,
            decision_us: 1_000_000,
            setpoint_us: 50_000,
            heartbeat_us: 1_000_000,
            telemetry_timeout_us: 2_000_000,
        }
    }
}

/// What the mission computer is told before take-off.
#[derive(Clone, Debug, PartialEq)]
pub struct Briefing {
    /// The target (SAM site), km.
    pub target: Vec2,
    /// The SAM and the radars.
    pub threats: ThreatMap,
}

/// Counters for the report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ComputerStats {
    /// SET_POSITION_TARGET_LOCAL_NED frames sent (both vehicles).
    pub setpoints_sent: u64,
    /// Frames refused: unknown sender, non-finite or absurd telemetry.
    pub rejected: u64,
    /// Telemetry samples ignored as older than or equal to the newest (reordered, duplicated).
    pub stale: u64,
    /// Decisions taken by the brain.
    pub decisions: u64,
    /// Times the safe loiter was entered.
    pub loiter_entries: u64,
    /// Policy setpoints replaced by the loiter because they left the envelope.
    pub envelope_blocked: u64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Track {
    pos: Vec2,
    vel: Vec2,
    time_boot_ms: u32,
    rx_us: u64,
}

impl Track {
    fn at(&self, now_us: u64) -> Uav {
        let dt = now_us.saturating_sub(self.rx_us) as f32 * 1e-6;
        Uav {
            pos: self.pos + self.vel * (dt / 1000.0),
            psi: self.vel.heading(),
            speed_mps: self.vel.norm(),
        }
    }
}

/// How far outside the map a setpoint position may lie before the envelope guard refuses
/// it, m (20 km).
///
/// The mission computer's own margin, not a mission rule and not read from any autopilot:
/// a legitimate setpoint is where a UAV should be one decision from now (at most about
/// 200 m ahead of it) or its last reported position (the loiter), and a mission ends as
/// soon as a UAV leaves the map (out of bounds), so real setpoints lie on the map or a
/// few km past its edge (wind, lag). 20 km off the map only comes from a broken brain or
/// corrupted numbers; the generous margin keeps the guard from tripping on real decisions.
/// It must stay no wider than what the autopilots accept, or a guarded setpoint could
/// still be refused there; firmware-sim's simulated vehicles accept exactly this margin
/// (`tests/link_faults.rs` checks at compile time that the guard is no wider).
pub const ENVELOPE_MARGIN_M: f32 = 20_000.0;

/// Whether a setpoint may be sent: every field finite, position within the map plus
/// [`ENVELOPE_MARGIN_M`], altitude held, horizontal speed 0 (loiter) or within the policy's
/// speed range, no vertical speed.
pub fn setpoint_in_envelope(f: &SetpointFields) -> bool {
    let [n, e, d] = f.pos_ned_m;
    let [vn, ve, vd] = f.vel_ned_mps;
    let m = ENVELOPE_MARGIN_M;
    let side = MAP_KM * 1000.0;
    let finite = [n, e, d, vn, ve, vd].iter().all(|v| v.is_finite());
    let speed = (vn * vn + ve * ve).sqrt();
    finite
        && n > -m
        && n < side + m
        && e > -m
        && e < side + m
        && d == -ALTITUDE_KM * 1000.0
        && vd == 0.0
        && (speed == 0.0 || (SPEED_MIN_MPS - 0.01..=SPEED_MAX_MPS + 0.01).contains(&speed))
}

/// The mission computer (see the module docs).
pub struct MissionComputer<B: Brain> {
    cfg: Config,
    brief: Briefing,
    brain: B,
    tracks: [Option<Track>; 2],
    state: Option<MissionState>,
    setpoints: [Option<SetpointFields>; 2],
    loiter: bool,
    next_decision_us: u64,
    next_setpoint_us: u64,
    next_heartbeat_us: u64,
    seq: u8,
    outbox: Vec<MavMessage>,
    stats: ComputerStats,
    events: Vec<String>,
}

impl<B: Brain> MissionComputer<B> {
    /// A mission computer briefed with the map, flying `brain`.
    pub fn new(cfg: Config, brief: Briefing, brain: B) -> Self {
        MissionComputer {
            next_decision_us: cfg.start_us,
            next_setpoint_us: cfg.start_us,
            next_heartbeat_us: cfg.start_us,
            cfg,
            brief,
            brain,
            tracks: [None, None],
            state: None,
            setpoints: [None, None],
            loiter: false,
            seq: 0,
            outbox: Vec::new(),
            stats: ComputerStats::default(),
            events: Vec::new(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> ComputerStats {
        self.stats
    }

    /// The mission computer's own view of the mission (from telemetry), once it has one.
    pub fn state(&self) -> Option<&MissionState> {
        self.state.as_ref()
    }

    /// Whether it is commanding the safe loiter.
    pub fn loitering(&self) -> bool {
        self.loiter
    }

    /// STATUSTEXT lines received from the vehicles, in order, as `"<sysid>: <text>"`.
    pub fn vehicle_events(&self) -> &[String] {
        &self.events
    }

    /// Handles one decoded frame received at `now_us`.
    pub fn handle(&mut self, f: &Frame, now_us: u64) {
        let slot = match wire::source(&f.header) {
            Some((RECON_SYSID, AUTOPILOT_COMPID)) => 0,
            Some((JAMMER_SYSID, AUTOPILOT_COMPID)) => 1,
            Some((COMPANION_SYSID, COMPANION_COMPID)) => return, // our own echo
            _ => {
                self.stats.rejected += 1;
                return;
            }
        };
        match &f.msg {
            MavMessage::LOCAL_POSITION_NED(d) => {
                let vals = [d.x, d.y, d.z, d.vx, d.vy, d.vz];
                let sane = vals.iter().all(|v| v.is_finite() && v.abs() < 1.0e7)
                    && (d.vx * d.vx + d.vy * d.vy).sqrt() < 1000.0;
                if !sane {
                    self.stats.rejected += 1;
                    return;
                }
                if let Some(t) = &self.tracks[slot] {
                    if d.time_boot_ms <= t.time_boot_ms {
                        self.stats.stale += 1;
                        return;
                    }
                }
                self.tracks[slot] = Some(Track {
                    pos: Vec2::new(d.y / 1000.0, d.x / 1000.0),
                    vel: Vec2::new(d.vy, d.vx),
                    time_boot_ms: d.time_boot_ms,
                    rx_us: now_us,
                });
            }
            MavMessage::STATUSTEXT(d) => {
                let sys = if slot == 0 { RECON_SYSID } else { JAMMER_SYSID };
                self.events
                    .push(format!("{sys}: {}", wire::statustext_str(d)));
            }
            _ => {}
        }
    }

    fn fresh(&self, slot: usize, now_us: u64) -> bool {
        self.tracks[slot]
            .is_some_and(|t| now_us.saturating_sub(t.rx_us) <= self.cfg.telemetry_timeout_us)
    }

    fn loiter_setpoint(&self, slot: usize, now_us: u64) -> Option<SetpointFields> {
        let t = self.tracks[slot]?;
        Some(SetpointFields {
            time_boot_ms: (now_us / 1000) as u32,
            target_system: slot as u8 + 1,
            pos_ned_m: [t.pos.y * 1000.0, t.pos.x * 1000.0, -ALTITUDE_KM * 1000.0],
            vel_ned_mps: [0.0, 0.0, 0.0],
        })
    }

    fn enter_loiter(&mut self, now_us: u64, why: &str) {
        if !self.loiter {
            self.loiter = true;
            self.stats.loiter_entries += 1;
            self.outbox.push(wire::statustext(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("MC {why}: safe loiter"),
            ));
        }
        self.setpoints = [
            self.loiter_setpoint(0, now_us),
            self.loiter_setpoint(1, now_us),
        ];
    }

    fn decide(&mut self, now_us: u64) {
        let both = self.fresh(0, now_us) && self.fresh(1, now_us);
        let (Some(r), Some(j)) = (self.tracks[0], self.tracks[1]) else {
            return; // nothing heard yet from one of them: nothing to command
        };
        let (recon, jammer) = (r.at(now_us), j.at(now_us));
        match &mut self.state {
            None => {
                let s =
                    MissionState::new(recon, jammer, self.brief.target, self.brief.threats.clone());
                self.state = Some(s);
                self.outbox.push(wire::statustext(
                    MavSeverity::MAV_SEVERITY_INFO,
                    "MC mission start",
                ));
            }
            Some(s) => {
                s.recon = recon;
                s.jammer = jammer;
                s.after_move();
            }
        }
        if !both {
            self.enter_loiter(now_us, "telemetry lost");
            return;
        }
        if self.loiter {
            self.loiter = false;
            self.outbox.push(wire::statustext(
                MavSeverity::MAV_SEVERITY_NOTICE,
                "MC telemetry restored: resuming",
            ));
        }
        let Some(s) = &self.state else { return };
        let obs = runtime::encode(s);
        let (cr, cj) = self.brain.act(&obs).decode();
        self.stats.decisions += 1;
        let mut sps = [None, None];
        for (slot, (uav, cmd)) in [(s.recon, cr), (s.jammer, cj)].into_iter().enumerate() {
            let sp = Setpoint::for_command(&uav, cmd);
            let f = SetpointFields {
                time_boot_ms: (now_us / 1000) as u32,
                target_system: slot as u8 + 1,
                pos_ned_m: [sp.north_m, sp.east_m, sp.down_m],
                vel_ned_mps: [sp.vn_mps, sp.ve_mps, sp.vd_mps],
            };
            sps[slot] = Some(f);
        }
        if sps.iter().flatten().all(setpoint_in_envelope) {
            self.setpoints = sps;
        } else {
            self.stats.envelope_blocked += 1;
            self.enter_loiter(now_us, "setpoint outside envelope");
            // Resume the policy at the next decision if it comes back inside.
            self.loiter = false;
        }
    }

    fn frame(&mut self, msg: &MavMessage) -> Vec<u8> {
        let h = wire::header(COMPANION_SYSID, COMPANION_COMPID, self.seq);
        self.seq = self.seq.wrapping_add(1);
        wire::encode(h, msg)
    }

    /// Runs everything due at `now_us` and returns the frames to send, in order.
    pub fn poll(&mut self, now_us: u64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        if now_us >= self.next_heartbeat_us {
            out.push(self.frame(&wire::companion_heartbeat()));
            while self.next_heartbeat_us <= now_us {
                self.next_heartbeat_us += self.cfg.heartbeat_us;
            }
        }
        if now_us >= self.next_decision_us {
            self.decide(now_us);
            while self.next_decision_us <= now_us {
                self.next_decision_us += self.cfg.decision_us;
            }
        } else if !self.loiter
            && self.state.is_some()
            && !(self.fresh(0, now_us) && self.fresh(1, now_us))
        {
            self.enter_loiter(now_us, "telemetry lost");
        }
        for msg in std::mem::take(&mut self.outbox) {
            out.push(self.frame(&msg));
        }
        if now_us >= self.next_setpoint_us {
            for slot in 0..2 {
                if let Some(mut f) = self.setpoints[slot] {
                    if !setpoint_in_envelope(&f) {
                        continue; // unreachable by construction; never send one anyway
                    }
                    f.time_boot_ms = (now_us / 1000) as u32;
                    out.push(self.frame(&wire::setpoint(f)));
                    self.stats.setpoints_sent += 1;
                }
            }
            while self.next_setpoint_us <= now_us {
                self.next_setpoint_us += self.cfg.setpoint_us;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{decode_datagram, encode, header, local_position};
    use proptest::prelude::*;
    use runtime::Action;

    fn brief() -> Briefing {
        let target = Vec2::new(80.0, 80.0);
        Briefing {
            target,
            threats: ThreatMap::new(target, 20.0).unwrap(),
        }
    }

    fn telemetry(sys: u8, comp: u8, t_ms: u32, east_km: f32, north_km: f32) -> Frame {
        let msg = local_position(
            t_ms,
            [north_km * 1000.0, east_km * 1000.0, -5000.0],
            [88.0, 88.0, 0.0],
        );
        decode_datagram(&encode(header(sys, comp, 0), &msg))
            .frames
            .remove(0)
    }

    fn setpoints(frames: &[Vec<u8>]) -> Vec<crate::wire::Frame> {
        frames
            .iter()
            .flat_map(|b| decode_datagram(b).frames)
            .filter(|f| matches!(f.msg, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
            .collect()
    }

    #[test]
    fn heartbeat_then_setpoints_to_both_vehicles_at_twenty_hertz() {
        let mut mc = MissionComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
        let first = mc.poll(0);
        assert_eq!(first.len(), 1, "only a heartbeat before any telemetry");
        let d = decode_datagram(&first[0]);
        let MavMessage::HEARTBEAT(hb) = &d.frames[0].msg else {
            panic!("not a heartbeat")
        };
        assert_eq!(hb.mavtype as u32, 18, "MAV_TYPE_ONBOARD_CONTROLLER");
        assert_eq!(hb.autopilot as u32, 8, "MAV_AUTOPILOT_INVALID");
        assert_eq!(wire::source(&d.frames[0].header), Some((1, 191)));
        mc.handle(&telemetry(1, 1, 100, 23.0, 23.0), 50_000);
        mc.handle(&telemetry(2, 1, 100, 20.0, 20.0), 50_000);
        let mut sent = 0;
        for k in 1..=20u64 {
            let now = 50_000 * k;
            sent += setpoints(&mc.poll(now)).len();
        }
        // The first decision is at 1 s: the last poll sends one setpoint per vehicle.
        assert_eq!(sent, 2);
        for k in 21..=40u64 {
            let now = 50_000 * k;
            mc.handle(&telemetry(1, 1, (now / 1000) as u32, 23.0, 23.0), now);
            mc.handle(&telemetry(2, 1, (now / 1000) as u32, 20.0, 20.0), now);
            sent += setpoints(&mc.poll(now)).len();
        }
        assert_eq!(sent, 42);
        assert_eq!(mc.stats().setpoints_sent, 42);
    }

    #[test]
    fn setpoint_is_where_the_vehicle_should_be_at_the_next_decision() {
        // Straight ahead at 125 m/s heading north-east from (23, 23).
        let mut mc = MissionComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
        mc.handle(&telemetry(1, 1, 1, 23.0, 23.0), 0);
        mc.handle(&telemetry(2, 1, 1, 20.0, 20.0), 0);
        let sps = setpoints(&mc.poll(0));
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = &sps[0].msg else {
            unreachable!()
        };
        let step = 125.0 / 2f32.sqrt();
        assert!((d.x - (23_000.0 + step)).abs() < 0.5 && (d.y - (23_000.0 + step)).abs() < 0.5);
        assert_eq!(d.z, -5000.0);
        assert!(((d.vx * d.vx + d.vy * d.vy).sqrt() - 125.0).abs() < 1e-3);
        assert_eq!((d.target_system, d.target_component), (1, 1));
        assert_eq!(d.type_mask.bits(), 3520);
    }

    #[test]
    fn strangers_and_stale_samples_are_ignored() {
        let mut mc = MissionComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
        mc.handle(&telemetry(7, 1, 10, 50.0, 50.0), 0);
        mc.handle(&telemetry(1, 190, 10, 50.0, 50.0), 0);
        assert_eq!(mc.stats().rejected, 2);
        mc.handle(&telemetry(1, 1, 10, 23.0, 23.0), 0);
        mc.handle(&telemetry(1, 1, 5, 90.0, 90.0), 0); // reordered: older
        mc.handle(&telemetry(1, 1, 10, 90.0, 90.0), 0); // duplicate time
        assert_eq!(mc.stats().stale, 2);
        mc.handle(&telemetry(2, 1, 10, 20.0, 20.0), 0);
        mc.poll(0);
        assert!((mc.state().unwrap().recon.pos.x - 23.0).abs() < 1e-4);
    }

    #[test]
    fn telemetry_timeout_commands_a_safe_loiter_and_says_so() {
        let mut mc = MissionComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
        mc.handle(&telemetry(1, 1, 1, 23.0, 23.0), 0);
        mc.handle(&telemetry(2, 1, 1, 20.0, 20.0), 0);
        mc.poll(0);
        let mut texts = Vec::new();
        let mut last = Vec::new();
        for k in 1..=50u64 {
            let out = mc.poll(k * 50_000);
            for b in &out {
                for f in decode_datagram(b).frames {
                    if let MavMessage::STATUSTEXT(d) = &f.msg {
                        texts.push(wire::statustext_str(d));
                    }
                }
            }
            last = setpoints(&out);
        }
        assert!(mc.loitering());
        assert_eq!(mc.stats().loiter_entries, 1);
        assert!(texts.iter().any(|t| t.contains("safe loiter")), "{texts:?}");
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = &last[0].msg else {
            unreachable!()
        };
        assert_eq!((d.x, d.y, d.vx, d.vy), (23_000.0, 23_000.0, 0.0, 0.0));
    }

    proptest! {
        #[test]
        fn no_action_ever_yields_an_out_of_envelope_setpoint(
            actions in proptest::collection::vec(proptest::array::uniform4(proptest::num::f32::ANY), 1..12),
            x in -5.0f32..105.0, y in -5.0f32..105.0,
        ) {
            let mut i = 0;
            let mut mc = MissionComputer::new(Config::default(), brief(), move |_: &_| {
                i += 1;
                Action(actions[i % actions.len()])
            });
            for k in 0..60u64 {
                let now = k * 50_000;
                mc.handle(&telemetry(1, 1, k as u32 + 1, x, y), now);
                mc.handle(&telemetry(2, 1, k as u32 + 1, y, x), now);
                for f in setpoints(&mc.poll(now)) {
                    let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = &f.msg else { unreachable!() };
                    let fields = SetpointFields {
                        time_boot_ms: d.time_boot_ms,
                        target_system: d.target_system,
                        pos_ned_m: [d.x, d.y, d.z],
                        vel_ned_mps: [d.vx, d.vy, d.vz],
                    };
                    prop_assert!(setpoint_in_envelope(&fields), "{d:?}");
                }
            }
        }
    }
}

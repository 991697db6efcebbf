//! The mission computer: a sans-IO state machine. Bytes and the current time go in
//! ([`MissionComputer::receive`]); frames to send come out ([`MissionComputer::poll`], one
//! call of a sink per frame). It owns no clock, no socket and no heap, so the same core runs
//! in lock-step, in real time, over UDP, in memory or on the MCU behind a UART.
//!
//! # What it does
//!
//! - Keeps a track per vehicle from `LOCAL_POSITION_NED` (system 1 / 2, component 1): position,
//!   ground velocity and the vehicle's `time_boot_ms`. Older or repeated samples (reordered or
//!   duplicated packets) are ignored; non-finite or absurd values and frames from any other
//!   sender are counted in [`ComputerStats::rejected`].
//! - Keeps each vehicle's bank from its latest `ATTITUDE` (the negated roll: the runtime's
//!   bank is positive turning left), for the observation (encoder version 4); a vehicle that
//!   sends no `ATTITUDE` is seen wings level, and a non-finite or absurd roll (beyond 90
//!   degrees) is counted in [`ComputerStats::rejected`] and ignored.
//! - Telemetry plausibility (no one-packet takeover without signing): the first sample of a
//!   track anchors the vehicle's clock against the local one (`time_boot_ms - now_ms`). A
//!   later sample whose clock runs more than [`MAX_CLOCK_LEAD_MS`] ahead of that anchor (a
//!   spoofed `time_boot_ms = 0xFFFFFFFF`, say) is refused and counted in
//!   [`ComputerStats::clock_jumps`], never adopted as the new "newest" floor; a sample whose
//!   position moved farther than the airframe can fly ([`MAX_GROUND_SPEED_MPS`] over the
//!   elapsed vehicle time, plus [`POSITION_SLACK_M`] for sensor noise) is refused and counted
//!   in [`ComputerStats::position_jumps`]. Both are included in `rejected`.
//! - Recovery (a vehicle reboot resets its clock, a long outage, a spoofed first sample): once
//!   a track has had no accepted sample for [`Config::telemetry_timeout_us`] (so the safe
//!   loiter is already flying), [`REANCHOR_SAMPLES`] consecutive refused samples that agree
//!   with each other (clock advancing with local time within the bound, position within the
//!   airframe's reach) re-anchor the track ([`ComputerStats::reanchors`]); the policy resumes
//!   at the next decision. A fresh track is never re-anchored, so spoofed samples cannot
//!   displace a vehicle that is still talking.
//! - Once per decision period ([`Config::decision_us`], at `start_us + k * decision_us`) it
//!   dead-reckons both tracks to the decision time, updates its own [`MissionState`] with
//!   [`MissionState::after_move`] (so dwell, track and time features match training), encodes
//!   the observation with the runtime's one encoder, asks its [`Brain`], decodes the action
//!   and turns it into [`Setpoint::for_command`]: where each vehicle should be at the next
//!   decision.
//! - Every [`Config::setpoint_us`] (default 50 ms, 20 Hz) it sends the current
//!   `SET_POSITION_TARGET_LOCAL_NED` to each vehicle whose profile streams setpoints (PX4);
//!   a HEARTBEAT every second.
//! - Autopilot profiles ([`Config::profile`], [`crate::autopilot`]): each vehicle's
//!   [`AutopilotProfile`] says what a new setpoint is sent as beyond the stream (ArduPlane:
//!   `MAV_CMD_DO_REPOSITION` and `MAV_CMD_DO_CHANGE_SPEED`), which mode the vehicle is asked
//!   into and when (PX4: OFFBOARD once its stream has run; ArduPlane: GUIDED at once), and
//!   which `HEARTBEAT.autopilot` it should report. Vehicles are asked into their mode again
//!   whenever their HEARTBEAT shows another one; commands are resent until answered
//!   ([`crate::command`]). Nothing here names an autopilot.
//! - Telemetry timeout: a vehicle silent for more than [`Config::telemetry_timeout_us`]
//!   (default 2 s, shorter than the vehicles' 3 s failsafe) makes it command a safe loiter to
//!   both vehicles (orbit the last known position at minimum speed) and say so in STATUSTEXT;
//!   fresh telemetry from both resumes the policy at the next decision, also announced.
//! - Envelope guard: a setpoint that is not finite or leaves the envelope
//!   ([`setpoint_in_envelope`]), or whose profile's commands would
//!   ([`AutopilotProfile::commands_in_envelope`]), is never sent; the loiter is sent instead
//!   and counted. Under an airframe envelope ([`Config::airframe`], [`crate::envelope`])
//!   the decision is flown through the envelope, a turn it cannot fly is shaped, and each
//!   vehicle's roll and airspeed limits are read at start-up; a vehicle that cannot fly the
//!   envelope is said in STATUSTEXT and flown in what it can (or the mission refused).
//! - STATUSTEXT from the vehicles is queued as [`VehicleEvent`]s (16 deep; a full queue
//!   counts [`ComputerStats::events_dropped`]) for the shell to log.
//! - Signing ([`Config::signing`]): every frame sent is signed ([`crate::signing`]); every
//!   frame received through [`MissionComputer::receive`] is verified before it is decoded,
//!   and a refused one is counted in [`ComputerStats::signing`] and never reaches
//!   [`MissionComputer::handle`] (which trusts what it is given).

use crate::autopilot::{AutopilotProfile, Profile};
use crate::brain::Brain;
pub use crate::briefing::{briefing_len, Briefing, BriefingError};
use crate::command::{self, Ack, Cmd, VehicleLink, Wire};
use crate::envelope::{EnvelopeGuard, Fit};
use crate::frame::{self, Msg, Parser, ParserStats, Received};
use crate::protocol::{
    setpoint_in_envelope, SetpointFields, AUTOPILOT_COMPID, COMPANION_COMPID, COMPANION_SYSID,
    JAMMER_SYSID, MAVLINK_VERSION_FIELD, RECON_SYSID, SETPOINT_TYPE_MASK,
};
use crate::signing::{Signing, SigningConfig, SigningStats};
use mavlink::dialects::common::{
    MavAutopilot, MavFrame, MavModeFlag, MavSeverity, MavState, MavType, PositionTargetTypemask,
    HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA,
};
use mavlink::MessageData;
use runtime::mission::{MissionState, ALTITUDE_KM};
use runtime::{Airframe, Observation, Setpoint, Uav, Vec2};

/// How far a telemetry sample's `time_boot_ms` may run ahead of the track's clock anchor
/// (vehicle clock minus local clock at the first sample), ms. Genuine samples run at most a
/// tick or two ahead (the split-mode clocks are kept within that); 1 s is generous for them
/// and shorter than the 2 s telemetry timeout.
pub const MAX_CLOCK_LEAD_MS: i64 = 1_000;
/// Consecutive mutually consistent refused samples that re-anchor a silent track.
pub const REANCHOR_SAMPLES: u8 = 5;
/// Fastest a vehicle can move over the ground, m/s: the airframe's 200 m/s (docs/spec.md
/// section 4, the action's speed range; the simulated autopilot's cap) plus the strongest
/// wind firmware-sim simulates (60 m/s).
pub const MAX_GROUND_SPEED_MPS: f32 = 260.0;
/// Position slack on top of the airframe's reach, m: covers reported-position noise (up to
/// 500 m standard deviation per axis in firmware-sim: a 4 km jump between two samples is an
/// 8-sigma event).
pub const POSITION_SLACK_M: f32 = 4_000.0;

/// Timing of the mission computer, µs, its link's signing, its vehicles and their airframe.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// MAVLink 2 signing of everything sent and received; `None`: unsigned, as before.
    pub signing: Option<SigningConfig>,
    /// Which autopilot flies each vehicle, and the map origin's latitude/longitude.
    pub profile: Profile,
    /// How the vehicles fly (`paper`: eq. 1 setpoints, nothing read; an envelope: the
    /// setpoints fly it, [`crate::envelope`]).
    pub airframe: Airframe,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            start_us: 0,
            decision_us: 1_000_000,
            setpoint_us: 50_000,
            heartbeat_us: 1_000_000,
            telemetry_timeout_us: 2_000_000,
            signing: None,
            profile: Profile::default(),
            airframe: Airframe::default(),
        }
    }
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
    /// Telemetry samples refused because their clock ran more than [`MAX_CLOCK_LEAD_MS`]
    /// ahead of the track's anchor (also counted in `rejected`).
    pub clock_jumps: u64,
    /// Telemetry samples refused because the position moved farther than the airframe can
    /// (also counted in `rejected`).
    pub position_jumps: u64,
    /// Tracks re-anchored after a silence by [`REANCHOR_SAMPLES`] consistent samples.
    pub reanchors: u64,
    /// Decisions taken by the brain.
    pub decisions: u64,
    /// Times the safe loiter was entered.
    pub loiter_entries: u64,
    /// Policy setpoints replaced by the loiter because they left the envelope.
    pub envelope_blocked: u64,
    /// Vehicle STATUSTEXT lines lost because the event queue was full.
    pub events_dropped: u64,
    /// What the frame parser saw (valid, skipped, bad, malformed).
    pub parser: ParserStats,
    /// Frames refused by signature verification, by kind (all zero without a key).
    pub signing: SigningStats,
    /// COMMAND_LONG / COMMAND_INT frames sent (resends included).
    pub commands_sent: u64,
    /// Commands answered `MAV_RESULT_ACCEPTED`.
    pub commands_accepted: u64,
    /// Commands answered with any other result.
    pub commands_refused: u64,
    /// Commands given up after [`command::TRIES`] sends without an answer.
    pub command_timeouts: u64,
    /// Vehicle HEARTBEATs whose `autopilot` is not the one of the vehicle's profile.
    pub autopilot_mismatches: u64,
    /// Setpoints turned back inside the airframe envelope ([`EnvelopeGuard::shape`]).
    pub envelope_shaped: u64,
    /// Vehicles (recon, jammer) whose roll or airspeed limits cannot fly the envelope.
    pub envelope_unfit: [bool; 2],
}

/// A STATUSTEXT line from a vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VehicleEvent {
    /// The vehicle's system id.
    pub system_id: u8,
    text: [u8; 50],
    len: u8,
}

impl VehicleEvent {
    /// The text's bytes, up to its first NUL (UTF-8 by convention, not checked).
    pub fn text(&self) -> &[u8] {
        &self.text[..usize::from(self.len)]
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Track {
    pos: Vec2,
    vel: Vec2,
    time_boot_ms: u32,
    rx_us: u64,
    /// The vehicle's clock minus the local clock (ms) when the track was anchored.
    offset_ms: i64,
}

/// Refused samples that might be a rebooted vehicle's new clock (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Candidate {
    sample: Track,
    count: u8,
}

/// Whether `b` can follow `a`: its clock advanced with local time (within
/// [`MAX_CLOCK_LEAD_MS`] either way) and it moved no farther than the airframe can.
fn consistent(a: &Track, b: &Track) -> bool {
    let dt_ms = i64::from(b.time_boot_ms) - i64::from(a.time_boot_ms);
    let local_ms = (b.rx_us.saturating_sub(a.rx_us) / 1000) as i64;
    dt_ms > 0 && (dt_ms - local_ms).abs() <= MAX_CLOCK_LEAD_MS && reachable(a, b, dt_ms)
}

/// Whether the airframe can fly from `a` to `b` in `dt_ms` of vehicle time.
fn reachable(a: &Track, b: &Track, dt_ms: i64) -> bool {
    let dt_s = dt_ms.max(0) as f32 * 1e-3;
    (b.pos - a.pos).norm() * 1000.0 <= MAX_GROUND_SPEED_MPS * dt_s + POSITION_SLACK_M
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

/// STATUSTEXT lines the computer itself says.
mod say {
    pub const START: &str = "MC mission start";
    pub const LOST: &str = "MC telemetry lost: safe loiter";
    pub const RESTORED: &str = "MC telemetry restored: resuming";
    pub const ENVELOPE: &str = "MC setpoint outside envelope: safe loiter";
    pub const MISMATCH: &str = "MC vehicle autopilot is not its profile's";
    pub const UNFIT: [&str; 2] = [
        "MC recon limits below envelope: adapted",
        "MC jammer limits below envelope: adapted",
    ];
    pub const REFUSED: &str = "MC vehicle limits exclude envelope: loiter";
}

/// The mission computer (see the module docs).
pub struct MissionComputer<B: Brain> {
    cfg: Config,
    brief: Briefing,
    brain: B,
    /// The last decision's observation: a field, not a local, so that its 632 bytes sit in
    /// static RAM with the computer instead of on the MCU's 4 KiB stack.
    obs: Observation,
    parser: Parser,
    tracks: [Option<Track>; 2],
    candidates: [Option<Candidate>; 2],
    /// Each vehicle's bank from its latest accepted `ATTITUDE`, rad, positive turning left.
    bank_rad: [f32; 2],
    state: Option<MissionState>,
    setpoints: [Option<SetpointFields>; 2],
    /// The setpoint of a slot changed since its profile's commands for it were queued.
    changed: [bool; 2],
    links: [VehicleLink; 2],
    mismatch_said: [bool; 2],
    loiter: bool,
    next_decision_us: u64,
    next_setpoint_us: u64,
    next_heartbeat_us: u64,
    seq: u8,
    /// At most seven texts can be due in one poll (start, lost or envelope, restored, an
    /// autopilot mismatch and a limits verdict per vehicle).
    outbox: heapless::Vec<(MavSeverity, &'static str), 8>,
    stats: ComputerStats,
    events: heapless::Deque<VehicleEvent, 16>,
    signing: Option<Signing>,
    /// Real µs since start for the signing clock, when the shell's `now_us` is not real time.
    signing_us: Option<u64>,
    guard: EnvelopeGuard,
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
            obs: Observation::default(),
            parser: Parser::new(),
            tracks: [None, None],
            candidates: [None, None],
            bank_rad: [0.0; 2],
            state: None,
            setpoints: [None, None],
            changed: [false; 2],
            links: [VehicleLink::new(); 2],
            mismatch_said: [false; 2],
            loiter: false,
            seq: 0,
            outbox: heapless::Vec::new(),
            stats: ComputerStats::default(),
            events: heapless::Deque::new(),
            signing: cfg.signing.map(Signing::new),
            signing_us: None,
            guard: EnvelopeGuard::new(cfg.airframe),
        }
    }

    /// Sets the signing clock to `real_us` µs of real time since start: a shell whose
    /// `now_us` runs faster than real time (lock-step) calls it before each receive and
    /// poll, so that signing timestamps mean time (docs/spec.md section 9); without a call
    /// they follow `now_us`.
    pub fn set_signing_clock(&mut self, real_us: u64) {
        self.signing_us = Some(real_us);
    }

    /// Counters so far.
    pub fn stats(&self) -> ComputerStats {
        ComputerStats {
            parser: self.parser.stats(),
            signing: self
                .signing
                .as_ref()
                .map(Signing::stats)
                .unwrap_or_default(),
            envelope_shaped: self.guard.shaped(),
            envelope_unfit: self.guard.unfit(),
            ..self.stats
        }
    }

    /// The mission computer's own view of the mission (from telemetry), once it has one.
    pub fn state(&self) -> Option<&MissionState> {
        self.state.as_ref()
    }

    /// Whether it is commanding the safe loiter.
    pub fn loitering(&self) -> bool {
        self.loiter
    }

    /// The command state of vehicle `slot` (0 recon, 1 jammer): its mode as last heard.
    pub fn link(&self, slot: usize) -> Option<&VehicleLink> {
        self.links.get(slot)
    }

    /// The oldest STATUSTEXT line received from a vehicle and not yet taken.
    pub fn pop_event(&mut self) -> Option<VehicleEvent> {
        self.events.pop_front()
    }

    /// Feeds bytes received at `now_us` (any chunking: a datagram, a UART burst, one byte)
    /// and handles every valid frame they complete (and, with a key, verify).
    pub fn receive(&mut self, bytes: &[u8], now_us: u64) {
        let clock_us = self.signing_us.unwrap_or(now_us);
        for &b in bytes {
            self.parser.push(b);
            loop {
                let r = match &mut self.signing {
                    Some(s) => self
                        .parser
                        .next_frame_checked(|raw| s.verify(raw, clock_us).is_ok()),
                    None => self.parser.next_frame(),
                };
                let Some(r) = r else { break };
                self.handle(&r, now_us);
            }
        }
    }

    /// Handles one verified frame received at `now_us`.
    pub fn handle(&mut self, f: &Received, now_us: u64) {
        let slot = match (f.system_id, f.component_id) {
            (RECON_SYSID, AUTOPILOT_COMPID) => 0,
            (JAMMER_SYSID, AUTOPILOT_COMPID) => 1,
            (COMPANION_SYSID, COMPANION_COMPID) => return, // our own echo
            _ => {
                self.stats.rejected += 1;
                return;
            }
        };
        match &f.msg {
            Msg::LocalPosition(d) => {
                let vals = [d.x, d.y, d.z, d.vx, d.vy, d.vz];
                let sane = vals.iter().all(|v| v.is_finite() && v.abs() < 1.0e7)
                    && libm::sqrtf(d.vx * d.vx + d.vy * d.vy) < 1000.0;
                if !sane {
                    self.stats.rejected += 1;
                    return;
                }
                let now_ms = (now_us / 1000) as i64;
                let mut sample = Track {
                    pos: Vec2::new(d.y / 1000.0, d.x / 1000.0),
                    vel: Vec2::new(d.vy, d.vx),
                    time_boot_ms: d.time_boot_ms,
                    rx_us: now_us,
                    offset_ms: i64::from(d.time_boot_ms) - now_ms,
                };
                let Some(t) = self.tracks[slot] else {
                    self.tracks[slot] = Some(sample);
                    return;
                };
                let refused = if d.time_boot_ms <= t.time_boot_ms {
                    self.stats.stale += 1;
                    true
                } else if sample.offset_ms - t.offset_ms > MAX_CLOCK_LEAD_MS {
                    self.stats.clock_jumps += 1;
                    self.stats.rejected += 1;
                    true
                } else if !reachable(
                    &t,
                    &sample,
                    i64::from(d.time_boot_ms) - i64::from(t.time_boot_ms),
                ) {
                    self.stats.position_jumps += 1;
                    self.stats.rejected += 1;
                    true
                } else {
                    false
                };
                if !refused {
                    sample.offset_ms = t.offset_ms;
                    self.tracks[slot] = Some(sample);
                    self.candidates[slot] = None;
                    return;
                }
                // A silent track may have a new clock (reboot) or a spoofed anchor: adopt a
                // run of refused samples that agree with each other.
                if self.fresh(slot, now_us) {
                    return;
                }
                let count = match self.candidates[slot] {
                    Some(c) if consistent(&c.sample, &sample) => c.count + 1,
                    _ => 1,
                };
                if count >= REANCHOR_SAMPLES {
                    self.tracks[slot] = Some(sample);
                    self.candidates[slot] = None;
                    self.stats.reanchors += 1;
                } else {
                    self.candidates[slot] = Some(Candidate { sample, count });
                }
            }
            Msg::Statustext(d) => {
                let bytes: &[u8] = &d.text[..];
                let len = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
                let mut text = [0u8; 50];
                text[..len].copy_from_slice(&bytes[..len]);
                let ev = VehicleEvent {
                    system_id: f.system_id,
                    text,
                    len: len as u8,
                };
                if self.events.push_back(ev).is_err() {
                    self.stats.events_dropped += 1;
                }
            }
            Msg::Heartbeat(d) => {
                let armed = d
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                self.links[slot].heard(d.custom_mode, armed);
                // A vehicle flown by another autopilot than its profile says reads every
                // command differently: counted, and said once per vehicle.
                if d.autopilot as u8 != self.profile(slot).mav_autopilot {
                    self.stats.autopilot_mismatches += 1;
                    if !self.mismatch_said[slot] {
                        self.mismatch_said[slot] = true;
                        self.say(MavSeverity::MAV_SEVERITY_CRITICAL, say::MISMATCH);
                    }
                }
            }
            Msg::CommandAck { command, result } => {
                match self.links[slot].acked(*command, *result) {
                    Ack::Accepted => self.stats.commands_accepted += 1,
                    Ack::Refused => self.stats.commands_refused += 1,
                    Ack::Unexpected => {}
                }
            }
            Msg::ParamValue { id, value } => {
                let names = self.profile(slot).limit_params.names();
                let len = id.iter().position(|&b| b == 0).unwrap_or(id.len());
                let Some(k) = names.iter().position(|n| n.as_bytes() == &id[..len]) else {
                    return;
                };
                match self.guard.answered(slot, k, *value) {
                    Some(Fit::Adapted(_)) => {
                        self.say(MavSeverity::MAV_SEVERITY_WARNING, say::UNFIT[slot])
                    }
                    Some(Fit::Refused) => {
                        self.say(MavSeverity::MAV_SEVERITY_CRITICAL, say::REFUSED)
                    }
                    _ => {}
                }
            }
            Msg::Attitude { roll } => {
                if roll.is_finite() && roll.abs() <= core::f32::consts::FRAC_PI_2 {
                    self.bank_rad[slot] = -roll;
                } else {
                    self.stats.rejected += 1;
                }
            }
            Msg::Other => {}
        }
    }

    /// The profile of the vehicle in `slot` (0 recon, 1 jammer).
    fn profile(&self, slot: usize) -> &'static AutopilotProfile {
        self.cfg.profile.autopilots[slot].profile()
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

    fn say(&mut self, severity: MavSeverity, text: &'static str) {
        // Capacity 8 > the seven texts one poll can queue; a ninth would be a logic error,
        // and dropping a text is the harmless way to meet it.
        let _ = self.outbox.push((severity, text));
    }

    fn enter_loiter(&mut self, now_us: u64, text: &'static str) {
        if !self.loiter {
            self.loiter = true;
            self.stats.loiter_entries += 1;
            self.say(MavSeverity::MAV_SEVERITY_CRITICAL, text);
        }
        self.setpoints = [
            self.loiter_setpoint(0, now_us),
            self.loiter_setpoint(1, now_us),
        ];
        self.changed = [true; 2];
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
                self.say(MavSeverity::MAV_SEVERITY_INFO, say::START);
            }
            Some(s) => {
                s.recon = recon;
                s.jammer = jammer;
                s.after_move();
            }
        }
        // The rules do not read the bank; the observation of this decision does.
        if let Some(s) = &mut self.state {
            s.bank_rad = self.bank_rad;
        }
        if !both {
            self.enter_loiter(now_us, say::LOST);
            return;
        }
        if self.guard.refused() {
            self.enter_loiter(now_us, say::REFUSED);
            return;
        }
        if self.loiter {
            self.loiter = false;
            self.say(MavSeverity::MAV_SEVERITY_NOTICE, say::RESTORED);
        }
        let Some(s) = &self.state else { return };
        runtime::observation::encode_into(s, &mut self.obs);
        let action = self.brain.act(&self.obs);
        let (cr, cj) = action.decode();
        let a = action.sanitized().0;
        self.stats.decisions += 1;
        let mut sps = [None, None];
        let units = [[a[0], a[1]], [a[2], a[3]]];
        for (slot, (uav, cmd)) in [(s.recon, cr), (s.jammer, cj)].into_iter().enumerate() {
            let [turn, speed] = units[slot];
            let sp = match self.guard.setpoint(slot, &uav, turn, speed) {
                Some(sp) => sp,
                None => Setpoint::for_command(&uav, cmd),
            };
            let mut f = SetpointFields {
                time_boot_ms: (now_us / 1000) as u32,
                target_system: slot as u8 + 1,
                pos_ned_m: [sp.north_m, sp.east_m, sp.down_m],
                vel_ned_mps: [sp.vn_mps, sp.ve_mps, sp.vd_mps],
            };
            self.guard.shape(slot, &uav, &mut f);
            sps[slot] = Some(f);
        }
        let commands_in_envelope = sps.iter().flatten().all(|f| {
            let slot = usize::from(f.target_system - 1);
            (self.profile(slot).commands_in_envelope)(f, self.guard.envelope(slot).as_ref())
        });
        if sps.iter().flatten().all(setpoint_in_envelope) && commands_in_envelope {
            self.setpoints = sps;
            self.changed = [true; 2];
        } else {
            self.stats.envelope_blocked += 1;
            self.enter_loiter(now_us, say::ENVELOPE);
            // Resume the policy at the next decision if it comes back inside.
            self.loiter = false;
        }
    }

    fn send<D: MessageData>(&mut self, data: &D, now_us: u64, out: &mut impl FnMut(&[u8])) {
        let (sys, comp, seq) = (COMPANION_SYSID, COMPANION_COMPID, self.seq);
        let raw = match &mut self.signing {
            Some(s) => {
                let clock_us = self.signing_us.unwrap_or(now_us);
                frame::encode_signed(sys, comp, seq, data, s, clock_us)
            }
            None => frame::encode(sys, comp, seq, data),
        };
        self.seq = self.seq.wrapping_add(1);
        out(raw.raw_bytes());
    }

    /// Runs everything due at `now_us` and hands each frame to send to `out`, in order.
    pub fn poll(&mut self, now_us: u64, mut out: impl FnMut(&[u8])) {
        if now_us >= self.next_heartbeat_us {
            self.send(&heartbeat(), now_us, &mut out);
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
            self.enter_loiter(now_us, say::LOST);
        }
        for (severity, text) in core::mem::take(&mut self.outbox) {
            self.send(
                &STATUSTEXT_DATA {
                    severity,
                    text: text.into(),
                },
                now_us,
                &mut out,
            );
        }
        if now_us >= self.next_setpoint_us {
            for slot in 0..2 {
                if !self.profile(slot).streams_setpoints {
                    continue;
                }
                if let Some(mut f) = self.setpoints[slot] {
                    if !setpoint_in_envelope(&f) {
                        continue; // unreachable by construction; never send one anyway
                    }
                    f.time_boot_ms = (now_us / 1000) as u32;
                    self.send(&setpoint(&f), now_us, &mut out);
                    self.stats.setpoints_sent += 1;
                    self.links[slot].streamed = self.links[slot].streamed.saturating_add(1);
                }
            }
            while self.next_setpoint_us <= now_us {
                self.next_setpoint_us += self.cfg.setpoint_us;
            }
        }
        self.read_limits(now_us, &mut out);
        self.command(now_us, &mut out);
    }

    /// The start-up limit reads due (under an airframe envelope only): PARAM_REQUEST_READ
    /// by name (`param_index` -1) to each vehicle's autopilot.
    fn read_limits(&mut self, now_us: u64, out: &mut impl FnMut(&[u8])) {
        let mut due: heapless::Vec<(usize, usize), 6> = heapless::Vec::new();
        self.guard.reads_due(now_us, |slot, k| {
            let _ = due.push((slot, k)); // three per vehicle: never full
        });
        for (slot, k) in due {
            let name = self.profile(slot).limit_params.names()[k];
            let mut param_id = [0u8; 16];
            param_id[..name.len()].copy_from_slice(name.as_bytes());
            let d = PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: slot as u8 + 1,
                target_component: AUTOPILOT_COMPID,
                param_id: param_id.into(),
            };
            self.send(&d, now_us, out);
        }
    }

    /// The profiles' commands: those that say a new setpoint, the mode entry once the
    /// computer commands a vehicle, and every command due (new or resent).
    fn command(&mut self, now_us: u64, out: &mut impl FnMut(&[u8])) {
        for slot in 0..2 {
            let Some(f) = self.setpoints[slot] else {
                continue; // nothing commanded yet: the vehicle flies as it was
            };
            let profile = self.profile(slot);
            let link = &mut self.links[slot];
            if self.changed[slot] {
                let home = &self.cfg.profile.home;
                let e = self.guard.envelope(slot);
                (profile.decision_commands)(&f, home, e.as_ref(), &mut |c| link.queue(c, now_us));
            }
            self.changed[slot] = false;
            link.engage(now_us, profile.mode_request(link.streamed));
        }
        for slot in 0..2 {
            let mut due: heapless::Vec<(Cmd, u8), 4> = heapless::Vec::new();
            self.stats.command_timeouts += self.links[slot].due(now_us, |c, n| {
                let _ = due.push((*c, n)); // at most one per slot: never full
            });
            for (c, n) in due {
                match command::encode(&c, slot as u8 + 1, n) {
                    Wire::Long(d) => self.send(&d, now_us, out),
                    Wire::Int(d) => self.send(&d, now_us, out),
                }
                self.stats.commands_sent += 1;
            }
        }
    }
}

/// The mission computer's HEARTBEAT: an onboard controller, no autopilot, active.
pub fn heartbeat() -> HEARTBEAT_DATA {
    HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: MAVLINK_VERSION_FIELD,
    }
}

/// SET_POSITION_TARGET_LOCAL_NED with frame MAV_FRAME_LOCAL_NED and type_mask 0x0DC0, every
/// field set.
pub fn setpoint(f: &SetpointFields) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
    SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: f.time_boot_ms,
        x: f.pos_ned_m[0],
        y: f.pos_ned_m[1],
        z: f.pos_ned_m[2],
        vx: f.vel_ned_mps[0],
        vy: f.vel_ned_mps[1],
        vz: f.vel_ned_mps[2],
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.0,
        yaw_rate: 0.0,
        type_mask: PositionTargetTypemask::from_bits_retain(SETPOINT_TYPE_MASK),
        target_system: f.target_system,
        target_component: AUTOPILOT_COMPID,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    }
}

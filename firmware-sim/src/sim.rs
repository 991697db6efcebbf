//! The std shell in one process: the vehicles ([`World`]) and the mission computer
//! ([`MissionComputer`]) exchange MAVLink over a [`Link`] in lock-step control ticks of
//! [`TICK_US`] (50 ms), as fast as the CPU allows (deterministic) or paced to the wall clock.
//!
//! One tick at simulated time `t`:
//! 1. the vehicles integrate physics to `t`, the judge scores a decision if `t` is a whole
//!    second, and the vehicles send their frames (events, telemetry, heartbeats);
//! 2. the link carries them (faults applied) to the mission computer, which decodes, handles
//!    and polls: that work is the *control tick* whose wall time is `max_tick_us`, and a tick
//!    slower than [`TICK_US`] is a deadline miss;
//! 3. the link carries the computer's frames to the vehicles, which take effect from `t`.
//!
//! The `.tlog` is the mission computer's view, as MAVProxy would log it: every frame it
//! received (CRC-valid only) and every frame it sent, stamped with simulated time.
//!
//! A ground station on the mirror (`gcs`, `--gcs udpout:HOST:PORT`) gets every logged frame
//! and may ask the vehicles what a ground station asks (parameters, AUTOPILOT_VERSION,
//! commands, the mission): its datagrams are read at the end of each tick and answered to it
//! at once by [`World::handle_gcs`], which obeys nothing (setpoints from it are counted in
//! `gcs_ignored` and dropped). The answers are not in the tlog (the mission computer never
//! sees them) and take their own sequence numbers, so a ground station that only reads
//! leaves the mission and its tlog byte-identical; a `PARAM_SET` takes effect from that tick.
//! With a signing key ([`run_signed`], [`run_with_signing`]) both ends sign what they send
//! and verify what they receive: the mission computer with its `no_std` implementation
//! (clock: the Unix time at the start of the run plus simulated time), the vehicles with the
//! `mavlink` crate's ([`crate::signing`]). The tlog keeps the frames as they were on the
//! wire, signatures included; the report counts refused frames by kind on each side.
//!
//! The run ends with the judge's outcome (or after [`runtime::mission::MAX_STEPS`] decisions,
//! which the judge scores as a timeout).

use crate::brain::Brain;
use crate::computer::{Briefing, ComputerStats, Config, MissionComputer};
use crate::link::{Direction, FaultStats, GcsLink, Link, LinkError};
use crate::signing::{Refusals, SecretKey};
use crate::tlog::Tlog;
use crate::wire::{decode_datagram, Frame};
use crate::world::{Environment, World};
use ::world::scenario::{Scenario, ScenarioError};
use mission_computer::Profile;
use runtime::mission::MAX_STEPS;
use serde::Serialize;
use std::time::{Duration, Instant};

/// Control tick (setpoint and telemetry period), µs.
pub const TICK_US: u64 = 50_000;

/// How a run is set up.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// The scenario.
    pub scenario: Scenario,
    /// Episode seed (start jitter; also seeds wind, noise and faults).
    pub seed: u64,
    /// Wind and noise of the vehicles' world.
    pub env: Environment,
    /// Pace ticks to the wall clock instead of running as fast as possible.
    pub realtime: bool,
}

/// What a run did.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// Transport (`memory` or `udp`).
    pub transport: String,
    /// How the judge ended the mission (SPEC outcome name).
    pub outcome: String,
    /// Decisions scored by the judge.
    pub steps: u32,
    /// Decisions with the recon exposed.
    pub exposed_steps: u32,
    /// Decisions with the recon in the ring and unexposed.
    pub ring_steps: u32,
    /// Recon path length to first entering the ring, km (null if it never did).
    pub fl_km: Option<f32>,
    /// SET_POSITION_TARGET_LOCAL_NED frames the mission computer sent.
    pub setpoints_sent: u64,
    /// Frames refused: by the vehicles (wrong source or content) and by the computer
    /// (unknown sender, bad telemetry), plus CRC-valid frames that did not parse.
    pub packets_rejected: u64,
    /// Bytes skipped by the decoders (garbage, corrupted frames).
    pub garbage_bytes: u64,
    /// Datagrams dropped by the injected loss (both directions).
    pub packets_dropped: u64,
    /// Worst wall time of one control tick of the mission computer, µs.
    pub max_tick_us: u64,
    /// 99th percentile of the control tick wall time, µs (`max_tick_us` is dominated by the
    /// operating system preempting the process on a busy machine).
    pub p99_tick_us: u64,
    /// Control ticks slower than the 50 ms tick period.
    pub deadline_misses: u64,
    /// Times the computer entered the safe loiter.
    pub loiter_entries: u64,
    /// Times a vehicle entered its no-setpoint failsafe.
    pub failsafe_events: u64,
    /// Simulated time flown, s.
    pub sim_time_s: f64,
    /// Wall time of the run, ms.
    pub wall_ms: f64,
    /// Records in the tlog.
    pub tlog_records: u64,
    /// Whether the links were signed (`--signing-key`).
    pub signed: bool,
    /// Frames the mission computer refused by signature, by kind.
    pub refused_by_computer: Refusals,
    /// Frames the vehicles refused by signature, by kind.
    pub refused_by_vehicles: Refusals,
    /// Ground-station requests the vehicles answered (the `--gcs` mirror).
    pub gcs_answered: u64,
    /// Frames from the ground station addressed to a vehicle that were not requests
    /// (setpoints and other commands): ignored.
    pub gcs_ignored: u64,
    /// The vehicles' autopilots (`px4`, `ardupilot`), recon then jammer.
    pub autopilot: [&'static str; 2],
    /// COMMAND_LONG / COMMAND_INT the mission computer sent (mode entry, reposition,
    /// speed; resends included).
    pub commands_sent: u64,
    /// Of them answered other than ACCEPTED.
    pub commands_refused: u64,
    /// Of them given up unanswered after three sends.
    pub command_timeouts: u64,
    /// Vehicle HEARTBEATs naming another autopilot than the vehicle's profile (the
    /// computer says so once per vehicle in STATUSTEXT).
    pub autopilot_mismatches: u64,
    /// Setpoints from the mission computer a vehicle's autopilot does not act on
    /// (ArduPlane: horizontal SET_POSITION_TARGET_*).
    pub setpoints_ignored: u64,
}

/// Run errors.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario could not produce the episode.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The transport failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The mission computer outside this process (`pil`) failed.
    #[error("mission computer: {0}")]
    Companion(String),
}

/// The mission computer as the shell sees it: in this process ([`MissionComputer`]) or on an
/// emulated MCU ([`crate::pil::Pil`]).
pub trait Companion {
    /// A datagram that arrived at `now_us`, and the frames the shell decoded from it.
    fn receive(&mut self, datagram: &[u8], frames: &[Frame], now_us: u64);
    /// Everything due at `now_us`: the frames to send, in order.
    fn poll(&mut self, now_us: u64) -> Result<Vec<Vec<u8>>, SimError>;
    /// Counters so far.
    fn stats(&self) -> ComputerStats;
    /// STATUSTEXT lines received from the vehicles, as `"<sysid>: <text>"`.
    fn events(&self) -> Vec<String>;
    /// Called once after the last tick (the PIL image reports and exits).
    fn finish(&mut self) -> Result<(), SimError> {
        Ok(())
    }
}

impl<B: Brain> Companion for MissionComputer<B> {
    fn receive(&mut self, datagram: &[u8], _frames: &[Frame], now_us: u64) {
        // The raw bytes, garbage and all, through the computer's own streaming parser: what
        // a companion computer reads from its link (and exactly what the PIL image reads
        // from its UART), not the shell's per-datagram decoding.
        MissionComputer::receive(self, datagram, now_us);
    }
    fn poll(&mut self, now_us: u64) -> Result<Vec<Vec<u8>>, SimError> {
        Ok(MissionComputer::poll(self, now_us))
    }
    fn stats(&self) -> ComputerStats {
        MissionComputer::stats(self)
    }
    fn events(&self) -> Vec<String> {
        self.vehicle_events().to_vec()
    }
}

/// What the mission computer is told before take-off for this run.
pub fn briefing(cfg: &RunConfig) -> Result<Briefing, SimError> {
    let ep = cfg.scenario.episode(cfg.seed)?;
    Ok(Briefing {
        target: ep.state.target,
        threats: ep.state.threats.clone(),
    })
}

/// Everything a run leaves behind.
pub struct RunResult {
    /// The report.
    pub report: Report,
    /// The mission computer's tlog.
    pub tlog: Tlog,
    /// The computer's counters.
    pub computer: ComputerStats,
    /// Injected faults, (down, up).
    pub faults: (FaultStats, FaultStats),
    /// STATUSTEXT lines the computer received.
    pub events: Vec<String>,
}

/// Flies one mission: scenario episode `seed`, `brain` on the mission computer, over `link`,
/// mirroring every logged frame to `gcs` if given.
pub fn run<B: Brain>(
    cfg: &RunConfig,
    brain: B,
    link: &mut dyn Link,
    gcs: Option<&GcsLink>,
) -> Result<RunResult, SimError> {
    run_signed(cfg, brain, link, gcs, None)
}

/// The Unix time now, µs (0 if the system clock is before 1970).
pub fn unix_now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// The mission computer's configuration for a link signed with `key` (or unsigned), its
/// signing clock starting at the Unix time `unix_start_us`, commanding the vehicles as
/// `profile` says.
pub fn computer_config(key: Option<SecretKey>, unix_start_us: u64, profile: Profile) -> Config {
    Config {
        profile,
        signing: key.map(|key| mission_computer::SigningConfig {
            key,
            link_id: mission_computer::protocol::COMPANION_LINK_ID,
            unix_start_us: Some(unix_start_us),
        }),
        ..Config::default()
    }
}

/// [`run`] with every link signed with `key` (`None`: exactly [`run`]).
pub fn run_signed<B: Brain>(
    cfg: &RunConfig,
    brain: B,
    link: &mut dyn Link,
    gcs: Option<&GcsLink>,
    key: Option<SecretKey>,
) -> Result<RunResult, SimError> {
    let mc_cfg = computer_config(key, unix_now_us(), cfg.env.profile);
    let mut mc = MissionComputer::new(mc_cfg, briefing(cfg)?, brain);
    run_with_signing(cfg, &mut mc, link, gcs, key)
}

/// Flies one mission with any [`Companion`] (see [`run`]).
pub fn run_with(
    cfg: &RunConfig,
    mc: &mut dyn Companion,
    link: &mut dyn Link,
    gcs: Option<&GcsLink>,
) -> Result<RunResult, SimError> {
    run_with_signing(cfg, mc, link, gcs, None)
}

/// [`run_with`], the vehicles signing with `key` (the companion must be configured with
/// the same key).
pub fn run_with_signing(
    cfg: &RunConfig,
    mc: &mut dyn Companion,
    link: &mut dyn Link,
    gcs: Option<&GcsLink>,
    key: Option<SecretKey>,
) -> Result<RunResult, SimError> {
    let wall = Instant::now();
    let ep = cfg.scenario.episode(cfg.seed)?;
    let mut world = World::new(&ep.state, cfg.seed, cfg.env).with_signing(key);
    let mut tlog = Tlog::new();
    let (mut rejected_frames, mut garbage) = (0u64, 0u64);
    let (mut max_tick, mut misses) = (Duration::ZERO, 0u64);
    let mut ticks_us: Vec<u32> = Vec::with_capacity(10_100);
    let limit_ticks = (u64::from(MAX_STEPS) + 5) * 1_000_000 / TICK_US;
    let mut now = 0;
    for k in 0..=limit_ticks {
        now = k * TICK_US;
        if cfg.realtime {
            let due = Duration::from_micros(now);
            if let Some(wait) = due.checked_sub(wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let down = world.poll(now);
        let arrived = link.carry(Direction::Down, down)?;
        let tick = Instant::now();
        let mut logged: Vec<Vec<u8>> = Vec::new();
        for d in &arrived {
            let dec = decode_datagram(d);
            garbage += dec.skipped_bytes as u64;
            rejected_frames += dec.rejected_frames as u64;
            mc.receive(d, &dec.frames, now);
            logged.extend(dec.frames.into_iter().map(|f| f.bytes));
        }
        let up = mc.poll(now)?;
        let spent = tick.elapsed();
        max_tick = max_tick.max(spent);
        ticks_us.push(spent.as_micros().min(u128::from(u32::MAX)) as u32);
        misses += u64::from(spent > Duration::from_micros(TICK_US));
        logged.extend(up.iter().cloned());
        for p in &logged {
            tlog.record(now, p);
        }
        if let Some(g) = gcs {
            // A ground station that is not listening must not stop the mission.
            g.send(&logged);
        }
        let arrived = link.carry(Direction::Up, up)?;
        for d in &arrived {
            let dec = decode_datagram(d);
            garbage += dec.skipped_bytes as u64;
            rejected_frames += dec.rejected_frames as u64;
            for f in &dec.frames {
                world.handle(f, now);
            }
        }
        if let Some(g) = gcs {
            for d in g.receive() {
                for f in &decode_datagram(&d).frames {
                    g.send(&world.handle_gcs(f));
                }
            }
        }
        if world.outcome().is_some() {
            break;
        }
    }
    mc.finish()?;
    ticks_us.sort_unstable();
    let p99 = ticks_us
        .get(ticks_us.len().saturating_sub(1) * 99 / 100)
        .copied()
        .unwrap_or(0);
    let stats = world.stats().clone();
    let cs = mc.stats();
    let faults = link.fault_stats();
    let report = Report {
        scenario: cfg.scenario.name.clone(),
        seed: cfg.seed,
        transport: link.name().to_string(),
        outcome: stats
            .outcome
            .map(|o| o.name().to_string())
            .unwrap_or_else(|| "unfinished".into()),
        steps: stats.steps,
        exposed_steps: stats.exposed_steps,
        ring_steps: stats.ring_steps,
        fl_km: stats.fl_km,
        setpoints_sent: cs.setpoints_sent,
        packets_rejected: world.rejected() + cs.rejected + rejected_frames,
        garbage_bytes: garbage,
        packets_dropped: faults.0.dropped + faults.1.dropped,
        max_tick_us: max_tick.as_micros() as u64,
        p99_tick_us: u64::from(p99),
        deadline_misses: misses,
        loiter_entries: cs.loiter_entries,
        failsafe_events: world.failsafe_events(),
        sim_time_s: now as f64 * 1e-6,
        wall_ms: wall.elapsed().as_secs_f64() * 1e3,
        tlog_records: tlog.records(),
        signed: key.is_some(),
        refused_by_computer: cs.signing.into(),
        refused_by_vehicles: world.signing_stats().into(),
        gcs_answered: world.answered(),
        gcs_ignored: world.gcs_ignored(),
        autopilot: cfg.env.profile.autopilots.map(|a| a.name()),
        commands_sent: cs.commands_sent,
        commands_refused: cs.commands_refused,
        command_timeouts: cs.command_timeouts,
        autopilot_mismatches: cs.autopilot_mismatches,
        setpoints_ignored: world.ignored(),
    };
    Ok(RunResult {
        report,
        tlog,
        computer: cs,
        faults,
        events: mc.events(),
    })
}

//! A run of the mission in one process: its configuration ([`Flight`]: what flies, where,
//! in which conditions, over which transport, logged where) and the std shell that flies it
//! ([`fly`]). The vehicles ([`Fleet`]) and the mission computer (a [`Companion`]: the
//! [`HostComputer`] in this process, or the [`Pil`] image on QEMU) exchange MAVLink over a
//! [`Link`] in lock-step control ticks of [`TICK_US`] (50 ms), as fast as the CPU allows
//! (deterministic) or paced to the wall clock. The split mode of the binary (two processes,
//! real time) takes its configuration from the same [`Flight`] but runs its own loop.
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
//! at once by [`Fleet::handle_gcs`], which obeys nothing (setpoints from it are counted in
//! `gcs_ignored` and dropped). The answers are not in the tlog (the mission computer never
//! sees them) and take their own sequence numbers, so a ground station that only reads
//! leaves the mission and its tlog byte-identical; a `PARAM_SET` takes effect from that tick.
//! With a signing key ([`Flight::signing`]) both ends sign what they send and verify what
//! they receive: the mission computer with its `no_std` implementation (clock: the Unix
//! time at its start plus the wall time since, never simulated time, so a lock-step run's
//! stamps never run ahead of the wall clock), the vehicles with the `mavlink`
//! crate's ([`crate::signing`]). The tlog keeps the frames as they were on the wire,
//! signatures included; the report counts refused frames by kind on each side.
//!
//! The run ends with the judge's outcome (or after [`runtime::mission::MAX_STEPS`] decisions,
//! which the judge scores as a timeout).

use crate::answer_budget::AnswerBudget;
use crate::brain::{Brain, Homing, PolicyBrain};
use crate::computer::{Briefing, Companion, CompanionError, ComputerStats, Config, HostComputer};
use crate::fleet::{Environment, Fleet};
use crate::judge::LoadFactor;
use crate::link::{Direction, FaultStats, Faults, GcsLink, Link, LinkError, Transport};
use crate::pil::{Pil, PilConfig, PilReport};
use crate::signing::{Refusals, SecretKey};
use crate::tlog::Tlog;
use crate::vehicle::fdm::{self, Fdm, FdmError};
use crate::vehicle::Tracking;
use crate::wire::decode_datagram;
use mission_computer::Profile;
use runtime::mission::MAX_STEPS;
use runtime::Observation;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use world::scenario::{Scenario, ScenarioError};

/// Control tick (setpoint and telemetry period), µs.
pub const TICK_US: u64 = 50_000;

/// What flies the decisions of the mission computer in this process.
#[derive(Clone, Debug)]
pub enum Model {
    /// A model blob (`trainer export`, f32 or int8; the embedded default is one), checked by
    /// the runtime's loader when the flight starts.
    Blob(Arc<[u8]>),
    /// The hand-written homing test brain ([`Homing`]: it ignores threats).
    Homing,
}

impl Model {
    /// The brain this model flies (a blob is checked by the runtime's loader here).
    pub fn brain(&self) -> Result<impl Brain + '_, SimError> {
        let mut brain: Box<dyn Brain + '_> = match self {
            Model::Blob(blob) => Box::new(PolicyBrain::from_bytes(blob).map_err(SimError::Model)?),
            Model::Homing => Box::new(Homing),
        };
        Ok(move |obs: &Observation| brain.act(obs))
    }
}

/// Where the mission computer runs.
#[derive(Clone, Debug)]
pub enum Computer {
    /// In this process ([`HostComputer`]), flying this model.
    Host(Model),
    /// On QEMU `mps2-an386` ([`Pil`]), flying the policy its image embeds.
    Pil(PilConfig),
    /// In another process at the far end of the transport (split mode's `companion`, for
    /// the `vehicles`): nothing to start here, and nothing [`fly`] can fly alone.
    Peer,
}

/// A run's configuration: everything that decides how the mission is flown. The
/// command line builds it from one set of flags for `run`, `eval`, `vehicles`, `companion`
/// and `pil`; [`fly`] flies it in one process, the binary's split mode in two.
#[derive(Clone, Debug)]
pub struct Flight {
    /// The mission computer and what it flies.
    pub computer: Computer,
    /// The scenario.
    pub scenario: Scenario,
    /// Episode seed (start jitter; also seeds wind, noise and faults).
    pub seed: u64,
    /// Which autopilot flies each vehicle (the mission computer commands them so), and where
    /// the map lies on the earth.
    pub profile: Profile,
    /// Link faults, both directions (seeded by `seed`).
    pub faults: Faults,
    /// Constant wind speed, m/s (direction drawn from `seed`).
    pub wind_mps: f32,
    /// Standard deviation of the reported position noise, m (seeded by `seed`).
    pub noise_m: f32,
    /// Sign every link with this key, and refuse what is not signed with it.
    pub signing: Option<SecretKey>,
    /// What carries the datagrams between the vehicles and the mission computer.
    pub transport: Transport,
    /// Pace ticks to the wall clock instead of running as fast as possible.
    pub realtime: bool,
    /// Write the tlog here (atomically, at the end of a [`fly`]; split mode streams it).
    pub tlog: Option<PathBuf>,
    /// Vehicle parameters set before take-off, as a ground station's PARAM_SET sets them:
    /// (system id, name, value in the parameter's unit). Lock-step runs only.
    pub params: Vec<(u8, String, f32)>,
    /// The flight-dynamics model under the vehicles (`--fdm`).
    pub fdm: Fdm,
    /// Put how the vehicles followed their demands in the report ([`Report::flight`]);
    /// always under `Fdm::Jsbsim`.
    pub flight_stats: bool,
}

impl Flight {
    /// Episode 0 of `scenario` flown by `computer`, with the defaults: PX4 on both vehicles,
    /// no faults, calm air, unsigned, in memory, lock-step, no tlog file.
    pub fn new(scenario: Scenario, computer: Computer) -> Flight {
        Flight {
            computer,
            scenario,
            seed: 0,
            profile: Profile::default(),
            faults: Faults::default(),
            wind_mps: 0.0,
            noise_m: 0.0,
            signing: None,
            transport: Transport::Memory,
            realtime: false,
            tlog: None,
            params: Vec::new(),
            fdm: Fdm::Kinematic,
            flight_stats: false,
        }
    }

    /// The vehicles' environment for this flight.
    pub fn environment(&self) -> Environment {
        Environment {
            wind_mps: self.wind_mps,
            noise_m: self.noise_m,
            seed: self.seed,
            profile: self.profile,
            airframe: self.scenario.airframe,
            ..Environment::default()
        }
    }

    /// What the mission computer is told before take-off.
    pub fn briefing(&self) -> Result<Briefing, SimError> {
        let ep = self.scenario.episode(self.seed)?;
        Ok(Briefing {
            target: ep.state.target,
            threats: ep.state.threats.clone(),
        })
    }

    /// The mission computer's configuration: this flight's signing key (its signing clock
    /// starting at the Unix time `unix_start_us`) and profile.
    pub fn computer_config(&self, unix_start_us: u64) -> Config {
        Config {
            profile: self.profile,
            airframe: self.scenario.airframe,
            signing: self.signing.map(|key| mission_computer::SigningConfig {
                key,
                link_id: mission_computer::protocol::COMPANION_LINK_ID,
                unix_start_us: Some(unix_start_us),
            }),
            ..Config::default()
        }
    }

    /// The mission computer of this flight in this process, briefed, flying `brain`, its
    /// signing clock starting now.
    pub fn host_computer<B: Brain>(&self, brain: B) -> Result<HostComputer<B>, SimError> {
        let cfg = self.computer_config(unix_now_us());
        Ok(HostComputer::new(cfg, self.briefing()?, brain))
    }
}

/// The parts of a run a caller brings itself instead of those [`fly`] builds from the
/// [`Flight`]. `Attached::default()` brings none.
#[derive(Default)]
pub struct Attached<'a> {
    /// A mission computer (a brain or configuration of a test's own) instead of
    /// [`Flight::computer`].
    pub companion: Option<&'a mut dyn Companion>,
    /// A link (a test's hostile one) instead of the one [`Flight::transport`] opens; it
    /// brings its own faults.
    pub link: Option<&'a mut dyn Link>,
    /// The ground-station mirror (`run --gcs`).
    pub gcs: Option<&'a GcsLink>,
    /// The mission view (`run --view`, `--geojson`): every logged frame, as the tlog gets it.
    pub view: Option<&'a crate::view::Live>,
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
    /// How the vehicles flew (`paper`, `fixed-wing`, `custom`).
    pub airframe: &'static str,
    /// The load factor each vehicle (recon, jammer) truly pulled, every physics step.
    pub load_factor: [LoadFactor; 2],
    /// Setpoints the mission computer turned back inside the airframe envelope.
    pub envelope_shaped: u64,
    /// Vehicles (recon, jammer) whose roll or airspeed limits, read at start-up, cannot fly
    /// the envelope (the mission computer says so in STATUSTEXT and flies them in what they
    /// can).
    pub envelope_unfit: [bool; 2],
    /// How the vehicles' true flight followed their autopilots' demands (`--flight-stats`,
    /// or `--fdm jsbsim`); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight: Option<FlightReport>,
}

/// The flight-dynamics model and how each vehicle's flight followed its demands.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FlightReport {
    /// `kinematic` or `jsbsim`.
    pub fdm: &'static str,
    /// The JSBSim aircraft (`A4`), or `kinematic`.
    pub aircraft: &'static str,
    /// Recon, then jammer.
    pub vehicles: [Tracking; 2],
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
    #[error(transparent)]
    Companion(#[from] CompanionError),
    /// The runtime's loader refused the model blob.
    #[error("model rejected by the runtime: {0}")]
    Model(runtime::LoadError),
    /// A vehicle refused a parameter of [`Flight::params`].
    #[error("vehicle {sysid} parameter {name}: {source}")]
    Param {
        /// The vehicle.
        sysid: u8,
        /// The parameter.
        name: String,
        /// Why.
        source: crate::vehicle::params::ParamError,
    },
    /// The flight-dynamics model could not start or stopped.
    #[error(transparent)]
    Fdm(#[from] FdmError),
    /// The tlog could not be written.
    #[error("writing {}", path.display())]
    Tlog {
        /// Where.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Everything a run leaves behind.
pub struct Debrief {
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
    /// What the PIL image and its bridge measured ([`Computer::Pil`] flights).
    pub pil: Option<PilReport>,
}

/// The Unix time now, µs (defined beside the signing clocks that read it).
pub use crate::signing::unix_now_us;

/// Flies one mission as `flight` says, with the parts `attached` brings, and writes its
/// tlog to [`Flight::tlog`] if set.
pub fn fly(flight: &Flight, attached: Attached<'_>) -> Result<Debrief, SimError> {
    let Attached {
        companion,
        link,
        gcs,
        view,
    } = attached;
    let mut opened = None;
    let link = match link {
        Some(l) => l,
        None => opened
            .insert(flight.transport.open(flight.faults, flight.seed)?)
            .as_mut(),
    };
    let debrief = match (companion, &flight.computer) {
        (Some(mc), _) => shell(flight, mc, link, gcs, view)?,
        (None, Computer::Host(model)) => shell(
            flight,
            &mut flight.host_computer(model.brain()?)?,
            link,
            gcs,
            view,
        )?,
        (None, Computer::Pil(pc)) => {
            let mut mcu = Pil::start(pc, &flight.briefing()?, flight.signing)?;
            let mut d = shell(flight, &mut mcu, link, gcs, view)?;
            d.report.transport = "pil-qemu".into();
            d.pil = Some(mcu.report().clone());
            d
        }
        (None, Computer::Peer) => {
            return Err(SimError::Companion(CompanionError(
                "it runs in another process (split mode): attach one to fly in this one".into(),
            )))
        }
    };
    if let Some(path) = &flight.tlog {
        world::files::write_atomic(path, debrief.tlog.bytes()).map_err(|source| {
            SimError::Tlog {
                path: path.clone(),
                source,
            }
        })?;
    }
    Ok(debrief)
}

/// The lock-step loop: `mc` and the vehicles of `flight` over `link` (see the module docs).
fn shell(
    flight: &Flight,
    mc: &mut dyn Companion,
    link: &mut dyn Link,
    gcs: Option<&GcsLink>,
    view: Option<&crate::view::Live>,
) -> Result<Debrief, SimError> {
    let wall = Instant::now();
    let ep = flight.scenario.episode(flight.seed)?;
    let mut fleet = Fleet::new(&ep.state, flight.seed, flight.environment())
        .with_signing(flight.signing)
        .with_fdm(flight.fdm)?;
    for (sysid, name, value) in &flight.params {
        fleet
            .set_param(*sysid, name, *value)
            .map_err(|source| SimError::Param {
                sysid: *sysid,
                name: name.clone(),
                source,
            })?;
    }
    let mut tlog = Tlog::new();
    // Answers to the ground-station mirror: an unsigned one's paced by what it sends.
    let mut answers = match flight.signing {
        Some(_) => AnswerBudget::unlimited(),
        None => AnswerBudget::limited(),
    };
    let (mut rejected_frames, mut garbage) = (0u64, 0u64);
    let (mut max_tick, mut misses) = (Duration::ZERO, 0u64);
    let mut ticks_us: Vec<u32> = Vec::with_capacity(10_100);
    let limit_ticks = (u64::from(MAX_STEPS) + 5) * 1_000_000 / TICK_US;
    let mut now = 0;
    for k in 0..=limit_ticks {
        now = k * TICK_US;
        if flight.realtime {
            let due = Duration::from_micros(now);
            if let Some(wait) = due.checked_sub(wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let down = fleet.poll(now);
        if let Some(e) = fleet.fdm_failure() {
            return Err(e.into());
        }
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
        if let Some(v) = view {
            v.push(now, &logged);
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
                fleet.handle(f, now);
            }
        }
        if let Some(g) = gcs {
            let t = u64::try_from(wall.elapsed().as_micros()).unwrap_or(u64::MAX);
            for d in g.receive() {
                answers.heard(t, d.len());
                for f in &decode_datagram(&d).frames {
                    answers.offer(fleet.handle_gcs(f));
                }
            }
            g.send(&answers.due(t));
        }
        if fleet.outcome().is_some() {
            break;
        }
    }
    mc.finish()?;
    ticks_us.sort_unstable();
    let p99 = ticks_us
        .get(ticks_us.len().saturating_sub(1) * 99 / 100)
        .copied()
        .unwrap_or(0);
    let stats = fleet.stats().clone();
    let cs = mc.stats();
    let faults = link.fault_stats();
    let report = Report {
        scenario: flight.scenario.name.clone(),
        seed: flight.seed,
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
        packets_rejected: fleet.rejected() + cs.rejected + rejected_frames,
        garbage_bytes: garbage,
        packets_dropped: faults.0.dropped + faults.1.dropped,
        max_tick_us: max_tick.as_micros() as u64,
        p99_tick_us: u64::from(p99),
        deadline_misses: misses,
        loiter_entries: cs.loiter_entries,
        failsafe_events: fleet.failsafe_events(),
        sim_time_s: now as f64 * 1e-6,
        wall_ms: wall.elapsed().as_secs_f64() * 1e3,
        tlog_records: tlog.records(),
        signed: flight.signing.is_some(),
        refused_by_computer: cs.signing.into(),
        refused_by_vehicles: fleet.signing_stats().into(),
        gcs_answered: fleet.answered(),
        gcs_ignored: fleet.gcs_ignored(),
        autopilot: flight.profile.autopilots.map(|a| a.name()),
        commands_sent: cs.commands_sent,
        commands_refused: cs.commands_refused,
        command_timeouts: cs.command_timeouts,
        autopilot_mismatches: cs.autopilot_mismatches,
        setpoints_ignored: fleet.ignored(),
        airframe: flight.scenario.airframe.name(),
        load_factor: fleet.load_factors(),
        envelope_shaped: cs.envelope_shaped,
        envelope_unfit: cs.envelope_unfit,
        flight: (flight.flight_stats || flight.fdm != Fdm::Kinematic).then(|| FlightReport {
            fdm: flight.fdm.name(),
            aircraft: match flight.fdm {
                Fdm::Kinematic => "kinematic",
                Fdm::Jsbsim => fdm::AIRCRAFT,
            },
            vehicles: fleet.vehicles.each_ref().map(|v| v.tracking),
        }),
    };
    Ok(Debrief {
        report,
        tlog,
        computer: cs,
        faults,
        events: mc.events(),
        pil: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_sky() -> Scenario {
        Scenario::resolve(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/open-sky.toml"
        ))
        .unwrap()
    }

    fn homing() -> Flight {
        Flight::new(open_sky(), Computer::Host(Model::Homing))
    }

    #[test]
    fn the_environment_takes_the_flights_seed_weather_and_profile() {
        let profile = Profile::both(mission_computer::Autopilot::ArduPlane);
        let f = Flight {
            seed: 7,
            wind_mps: 5.0,
            noise_m: 3.0,
            profile,
            ..homing()
        };
        let e = f.environment();
        assert_eq!((e.seed, e.wind_mps, e.noise_m), (7, 5.0, 3.0));
        assert_eq!(e.profile, profile);
        assert_eq!(e.telemetry_us, Environment::default().telemetry_us);
    }

    #[test]
    fn fly_writes_the_tlog_it_returns() {
        let dir = std::env::temp_dir().join(format!("firmware-sim-sim-{}", std::process::id()));
        let path = dir.join("flight.tlog");
        let flight = Flight {
            tlog: Some(path.clone()),
            ..homing()
        };
        let d = fly(&flight, Attached::default()).unwrap();
        assert_eq!(d.report.outcome, "success");
        assert_eq!(std::fs::read(&path).unwrap(), d.tlog.bytes());
        assert!(d.pil.is_none());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_blob_the_runtime_refuses_is_a_model_error() {
        let flight = Flight {
            computer: Computer::Host(Model::Blob(Arc::from(&b"not a model"[..]))),
            ..homing()
        };
        let e = fly(&flight, Attached::default()).err().unwrap();
        assert!(matches!(e, SimError::Model(_)), "{e}");
        assert!(e.to_string().starts_with("model rejected by the runtime: "));
    }

    #[test]
    fn a_peer_computer_flies_only_with_one_attached() {
        let flight = Flight {
            computer: Computer::Peer,
            ..homing()
        };
        let e = fly(&flight, Attached::default()).err().unwrap();
        assert!(matches!(e, SimError::Companion(_)), "{e}");
        let mut mc = homing().host_computer(Homing).unwrap();
        let attached = Attached {
            companion: Some(&mut mc),
            ..Attached::default()
        };
        let d = fly(&flight, attached).unwrap();
        let alone = fly(&homing(), Attached::default()).unwrap();
        assert_eq!(d.tlog.bytes(), alone.tlog.bytes());
    }
}

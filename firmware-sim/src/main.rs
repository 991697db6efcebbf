//! `firmware-sim`: fly a mission policy as MAVLink over a real transport. See `--help`.
//!
//! Every command that flies builds one [`Flight`] from the same flag groups
//! ([`FlightArgs`], [`HostArgs`], [`Output`]), defined once here; `run`, `eval` and `pil`
//! fly it with [`sim::fly`], `vehicles` and `companion` with the split mode's real-time
//! loop ([`split`]).

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use firmware_sim::brain::default_model;
use firmware_sim::link::{Faults, GcsLink, LinkError, Transport};
use firmware_sim::pil::PilConfig;
use firmware_sim::sim::{self, Attached, Computer, Flight, Model, Report};
use firmware_sim::vehicle::fdm::Fdm;
use mission_computer::{Autopilot, Home, Profile};
use std::path::PathBuf;
use world::out;
use world::scenario::Scenario;
use world::stdout::StdoutError;
use world::terminal::terminal_safe;

mod operator;
mod split;

#[derive(Parser)]
#[command(
    name = "firmware-sim",
    version,
    about = "SITL-style MAVLink mission loop: a mission computer flying a policy, two simulated fixed-wing vehicles, UDP or in-memory links, tlog"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly one mission in one process (vehicles and mission computer over a link).
    Run(RunArgs),
    /// Fly many seeds and report the mission-complete rate (compare with `trainer eval`).
    Eval(EvalArgs),
    /// Split mode, vehicle side: simulate the two vehicles, listen for a companion over UDP.
    Vehicles(split::VehiclesArgs),
    /// Split mode, companion side: the mission computer, connecting to `vehicles` over UDP.
    Companion(split::CompanionArgs),
    /// Processor in the loop: the mission computer on QEMU mps2-an386 (the firmware's
    /// `mission` image, its policy embedded at build time) over its UARTs, lock-step
    Pil(PilArgs),
    /// Show a recorded mission (`.tlog`) in the browser: map, threats, tracks, events,
    /// decisions, replay; or write it as GeoJSON.
    View(operator::ViewArgs),
}

/// What is flown, where and in which conditions: the flags of every command that flies.
#[derive(Args, Clone)]
struct FlightArgs {
    /// Scenario name (`paper-1`..`paper-4`, `random-N`) or a `.toml` scenario file.
    #[arg(long, default_value = "paper-3")]
    scenario: String,
    /// Episode seed (start jitter, wind direction, noise, faults); `eval`: the first of its
    /// seeds; split mode: both processes must use the same.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    conditions: Conditions,
    #[command(flatten)]
    autopilot: AutopilotArgs,
    /// How the vehicles fly and the mission computer makes its setpoints: `paper` (the
    /// paper-era vehicles and eq. 1 setpoints, bit for bit) or `fixed-wing` (bank-limited
    /// coordinated turns: the autopilots' guidance within FW_R_LIM / ROLL_LIMIT_DEG,
    /// docs/firmware-sim.md); default: the scenario file's `[airframe]`, else `paper`.
    /// `pil`: the vehicles only (the image's computer makes paper setpoints).
    #[arg(long, value_name = "NAME")]
    airframe: Option<String>,
    /// Set a vehicle's parameter before take-off, as a ground station's PARAM_SET would
    /// (repeatable): SYS the system id (1 recon, 2 jammer), NAME its autopilot's name
    /// (`FW_R_LIM=20`, `ROLL_LIMIT_DEG=30`). `run`, `eval` and `pil` only.
    #[arg(long = "param", value_name = "SYS:NAME=VALUE")]
    params: Vec<String>,
    /// Sign every MAVLink frame and refuse unsigned, forged and replayed ones (MAVLink 2
    /// signing): FILE holds the 32-byte shared secret as 64 hex characters.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    /// Flight-dynamics model of the vehicles: `kinematic` (turn-rate and speed lags), or
    /// `jsbsim` (JSBSim's A-4 in a Python child, `pip install jsbsim`; demands below
    /// 100 m/s are flown at 100 m/s; docs/firmware-sim.md).
    #[arg(long, value_enum, default_value_t = Fdm::Kinematic)]
    fdm: Fdm,
    /// Add how the vehicles followed their autopilots' demands (load factor, altitude,
    /// turn-rate and speed errors, saturation) to the JSON report (always with `--fdm
    /// jsbsim`).
    #[arg(long)]
    flight_stats: bool,
}

impl FlightArgs {
    /// The flight these flags describe, over `transport`, its mission computer from
    /// `computer` (called last); each flag checked, the error naming it.
    fn flight(
        &self,
        transport: Transport,
        computer: impl FnOnce() -> Result<Computer>,
    ) -> Result<Flight> {
        let mut scenario = Scenario::resolve(&self.scenario)?;
        if let Some(name) = &self.airframe {
            scenario.airframe = ::world::airframe::by_name(name).context("--airframe")?;
        }
        let faults = self.conditions.faults()?;
        let c = &self.conditions;
        if !(c.wind.is_finite() && (0.0..=60.0).contains(&c.wind)) {
            bail!("--wind must be between 0 and 60 m/s, got {}", c.wind);
        }
        if !(c.noise.is_finite() && (0.0..=500.0).contains(&c.noise)) {
            bail!("--noise must be between 0 and 500 m, got {}", c.noise);
        }
        let profile = profile(&self.autopilot)?;
        let signing = self
            .signing_key
            .as_deref()
            .map(firmware_sim::signing::load_key)
            .transpose()?;
        let params = self
            .params
            .iter()
            .map(|p| {
                let bad = || anyhow::anyhow!("--param {p}: expected SYS:NAME=VALUE");
                let (sys, rest) = p.split_once(':').ok_or_else(bad)?;
                let (name, value) = rest.split_once('=').ok_or_else(bad)?;
                Ok((
                    sys.parse().map_err(|_| bad())?,
                    name.to_string(),
                    value.parse().map_err(|_| bad())?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Flight {
            seed: self.seed,
            params,
            profile,
            faults,
            wind_mps: c.wind,
            noise_m: c.noise,
            signing,
            transport,
            fdm: self.fdm,
            flight_stats: self.flight_stats,
            ..Flight::new(scenario, computer()?)
        })
    }
}

/// The mission computer in this process: what it flies, and the link to the vehicles
/// (`run`, `eval`, `vehicles`, `companion`).
#[derive(Args, Clone)]
struct HostArgs {
    /// Model blob (`trainer export`); default: the shipped policy embedded in the binary.
    /// `homing` flies the hand-written test brain (ignores threats).
    #[arg(long)]
    model: Option<String>,
    /// Transport between the vehicles and the mission computer.
    #[arg(long, value_enum, default_value_t = Transport::Udp)]
    transport: Transport,
}

impl HostArgs {
    /// The flight of `flight`'s flags with this mission computer and transport.
    fn flight(&self, flight: &FlightArgs) -> Result<Flight> {
        flight.flight(self.transport, || Ok(Computer::Host(self.model()?)))
    }

    /// The model of `--model`.
    fn model(&self) -> Result<Model> {
        Ok(match self.model.as_deref() {
            Some("homing") => Model::Homing,
            Some(path) => Model::Blob(
                ::world::files::read_capped(path.as_ref(), ::world::files::MAX_BLOB_BYTES)
                    .with_context(|| format!("reading model {path}"))?
                    .into(),
            ),
            None => Model::Blob(default_model().map_err(anyhow::Error::msg)?.into()),
        })
    }
}

/// Where a command's results go (`run`, `pil`, `vehicles`, `companion`).
#[derive(Args, Clone)]
struct Output {
    /// Write the MAVLink log here (.tlog): `run` and `pil` the mission computer's, written
    /// atomically at the end; `vehicles` and `companion` their own side's, appended every tick.
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(
    after_help = "The bridge is the in-memory link: the link faults and weather are those of \
    `run --transport memory`. With --signing-key the image must embed the same key \
    (`MC_SIGNING_KEY=FILE` when building firmware/). With --json the `run` report is the one \
    JSON object on stdout, and the image's measurements go to stderr as one JSON line."
)]
struct PilArgs {
    #[command(flatten)]
    flight: FlightArgs,
    /// The mission image (ELF).
    #[arg(
        long,
        default_value = "firmware/target/thumbv7em-none-eabihf/release/mission"
    )]
    elf: PathBuf,
    /// The emulator.
    #[arg(long, default_value = "qemu-system-arm")]
    qemu: String,
    /// `-icount shift=S` for instruction counts (0 = off).
    #[arg(long, default_value_t = 8)]
    icount: u32,
    #[command(flatten)]
    output: Output,
}

/// What the mission meets on the way: link faults (seeded, `seed` of the run) and weather.
#[derive(Args, Clone, Default)]
struct Conditions {
    /// Fraction of packets dropped, both directions (seeded), in [0, 1].
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Fraction of datagrams with random bytes put in front (seeded; `--transport memory`).
    #[arg(long, default_value_t = 0.0)]
    garbage: f64,
    /// Fraction of datagrams with one bit flipped (seeded; `--transport memory`).
    #[arg(long, default_value_t = 0.0)]
    corrupt: f64,
    /// Fraction of datagrams delivered twice (seeded; `--transport memory`).
    #[arg(long, default_value_t = 0.0)]
    duplicate: f64,
    /// Fraction of datagrams delivered after the next one (seeded; `--transport memory`).
    #[arg(long, default_value_t = 0.0)]
    reorder: f64,
    /// Constant wind speed, m/s (direction drawn from the seed).
    #[arg(long, default_value_t = 0.0)]
    wind: f32,
    /// Reported position noise, standard deviation in metres (seeded).
    #[arg(long, default_value_t = 0.0)]
    noise: f32,
}

impl Conditions {
    /// Every fault flag, each checked (the error names the flag).
    fn faults(&self) -> Result<Faults> {
        let f = Faults {
            loss: self.loss,
            duplicate: self.duplicate,
            reorder: self.reorder,
            corrupt: self.corrupt,
            garbage: self.garbage,
        };
        match f.validate() {
            Err(LinkError::BadProbability(name, p)) => {
                bail!("--{name} must be in [0, 1], got {p}")
            }
            r => r?,
        }
        Ok(f)
    }
}

/// Who flies the vehicles, and where the map lies on the earth (docs/autopilots.md).
#[derive(Args, Clone)]
pub(crate) struct AutopilotArgs {
    /// The vehicles' autopilot: `px4` (OFFBOARD: local position + velocity setpoints at
    /// 20 Hz, the default) or `ardupilot` (ArduPlane GUIDED: DO_REPOSITION and
    /// DO_CHANGE_SPEED per decision); one for both vehicles, or `RECON,JAMMER`.
    #[arg(long, default_value = "px4", value_name = "AP[,AP]")]
    autopilot: String,
    /// Latitude,longitude (degrees) of the map origin, the south-west corner, for the
    /// commands that carry latitude/longitude. Default: ArduPilot SITL's CMAC.
    #[arg(
        long,
        default_value = "-35.363261,149.165230",
        value_name = "LAT,LON",
        allow_hyphen_values = true
    )]
    home: String,
}

/// The profile of `--autopilot` and `--home`.
pub(crate) fn profile(a: &AutopilotArgs) -> Result<Profile> {
    let ap = |s: &str| {
        Autopilot::from_name(s.trim()).with_context(|| {
            format!("--autopilot: {s:?} is not px4 or ardupilot (one, or RECON,JAMMER)")
        })
    };
    let autopilots = match a.autopilot.split(',').collect::<Vec<_>>()[..] {
        [one] => [ap(one)?; 2],
        [r, j] => [ap(r)?, ap(j)?],
        _ => bail!(
            "--autopilot takes one autopilot or RECON,JAMMER, got {:?}",
            a.autopilot
        ),
    };
    let deg = |s: &str| s.trim().parse::<f64>().ok();
    let home = match a.home.split(',').map(deg).collect::<Vec<_>>()[..] {
        [Some(lat), Some(lon)] => {
            Home::from_deg(lat, lon).map_err(|e| anyhow::anyhow!("--home {}: {e}", a.home))?
        }
        _ => bail!(
            "--home takes LAT,LON in degrees (e.g. -35.363261,149.165230), got {:?}",
            a.home
        ),
    };
    Ok(Profile { autopilots, home })
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    host: HostArgs,
    #[command(flatten)]
    flight: FlightArgs,
    #[command(flatten)]
    output: Output,
    /// Pace the simulation to the wall clock (default: lock-step, as fast as possible).
    #[arg(long)]
    realtime: bool,
    /// Mirror every logged frame to a ground station, e.g. `udpout:127.0.0.1:14550`, and
    /// answer its requests (parameters, AUTOPILOT_VERSION, commands, mission); nothing from
    /// it steers the vehicles.
    #[arg(long)]
    gcs: Option<String>,
    #[command(flatten)]
    view: operator::ViewFlags,
}

#[derive(Args)]
struct EvalArgs {
    #[command(flatten)]
    host: HostArgs,
    #[command(flatten)]
    flight: FlightArgs,
    /// Number of episodes; episode i uses seed `seed + i`.
    #[arg(long, default_value_t = 20)]
    episodes: u64,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

fn print_summary(r: &Report, tlog: Option<&PathBuf>) -> Result<()> {
    out!(
        "firmware-sim: {} seed {} over {} -> {} after {} decisions ({:.1} s simulated in {:.0} ms wall)",
        terminal_safe(&r.scenario), r.seed, r.transport, r.outcome, r.steps, r.sim_time_s, r.wall_ms
    );
    out!(
        "  recon exposed {} steps, in ring unexposed {} steps, FL {}",
        r.exposed_steps,
        r.ring_steps,
        r.fl_km
            .map(|f| format!("{f:.1} km"))
            .unwrap_or_else(|| "-".into())
    );
    out!(
        "  setpoints sent {}, packets rejected {}, dropped {}, garbage bytes {}",
        r.setpoints_sent,
        r.packets_rejected,
        r.packets_dropped,
        r.garbage_bytes
    );
    out!(
        "  control tick: worst {} us, p99 {} us ({} deadline misses of 50 ms); loiter entries {}, vehicle failsafes {}",
        r.max_tick_us, r.p99_tick_us, r.deadline_misses, r.loiter_entries, r.failsafe_events
    );
    if r.signed {
        let (c, v) = (&r.refused_by_computer, &r.refused_by_vehicles);
        out!(
            "  signed links: refused by the computer {} (unsigned {}, bad signature {}, replay {}, stale {}, table full {}), by the vehicles {}",
            c.total(), c.unsigned, c.bad_signature, c.replay, c.stale, c.table_full, v.total()
        );
    }
    if let Some(p) = tlog {
        out!("  tlog: {} ({} records)", p.display(), r.tlog_records);
    }
    Ok(())
}

fn run(a: RunArgs) -> Result<()> {
    let flight = Flight {
        realtime: a.realtime,
        tlog: a.output.tlog.clone(),
        ..a.host.flight(&a.flight)?
    };
    // The address is checked before the flight (a bad --gcs costs no mission).
    let gcs = a
        .gcs
        .as_deref()
        .map(|g| {
            GcsLink::open(g).map_err(|e| match e {
                LinkError::GcsAddress { .. } => anyhow::Error::new(e),
                e => anyhow::Error::new(e).context(format!("--gcs {}", terminal_safe(g))),
            })
        })
        .transpose()?;
    let live = operator::live(&a.view, &flight)?;
    let attached = Attached {
        gcs: gcs.as_ref(),
        view: live.as_deref(),
        ..Attached::default()
    };
    let r = sim::fly(&flight, attached)?;
    operator::finish(&a.view, live.as_deref())?;
    if a.output.json {
        out!("{}", serde_json::to_string(&r.report)?);
    } else {
        print_summary(&r.report, a.output.tlog.as_ref())?;
    }
    Ok(())
}

fn pil(a: PilArgs) -> Result<()> {
    let mcu = PilConfig {
        qemu: a.qemu.clone(),
        elf: a.elf.clone(),
        icount_shift: (a.icount > 0).then_some(a.icount),
    };
    // The bridge between the vehicles and the emulator is the in-memory link.
    let flight = Flight {
        tlog: a.output.tlog.clone(),
        ..a.flight
            .flight(Transport::Memory, || Ok(Computer::Pil(mcu)))?
    };
    let r = sim::fly(&flight, Attached::default())?;
    let m = r.pil.as_ref().context("the PIL run left no measurements")?;
    let secs = r.report.sim_time_s.max(1e-9);
    let baud = 115_200.0 / 10.0; // 8N1: 10 bit times per byte
    let pil = serde_json::json!({
        "mcu": m.mcu,
        "icount_shift": a.icount,
        "max_poll_ticks": m.max_poll_ticks,
        "uart_bytes_per_s_to_mcu": m.bytes_to_mcu as f64 / secs,
        "uart_bytes_per_s_from_mcu": m.bytes_from_mcu as f64 / secs,
        "uart_load_pct_of_115200_to_mcu": 100.0 * m.bytes_to_mcu as f64 / secs / baud,
        "uart_load_pct_of_115200_from_mcu": 100.0 * m.bytes_from_mcu as f64 / secs / baud,
    });
    if a.output.json {
        out!("{}", serde_json::to_string(&r.report)?);
        eprintln!("pil: {pil}");
    } else {
        print_summary(&r.report, a.output.tlog.as_ref())?;
        out!("  pil: {pil}");
    }
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let base = a.host.flight(&a.flight)?;
    let mut outcomes = std::collections::BTreeMap::<String, u64>::new();
    let (mut steps, mut exposed, mut ring) = (0u64, 0u64, 0u64);
    let mut max_tick = 0u64;
    let mut success = 0u64;
    let mut refused_mc = firmware_sim::signing::Refusals::default();
    let mut refused_veh = firmware_sim::signing::Refusals::default();
    let mut load_max = [0.0f32; 2];
    let mut flights = Vec::new();
    for i in 0..a.episodes {
        let flight = Flight {
            seed: a.flight.seed + i,
            ..base.clone()
        };
        let r = sim::fly(&flight, Attached::default())?.report;
        success += u64::from(r.outcome == "success");
        *outcomes.entry(r.outcome.clone()).or_default() += 1;
        steps += u64::from(r.steps);
        exposed += u64::from(r.exposed_steps);
        ring += u64::from(r.ring_steps);
        max_tick = max_tick.max(r.max_tick_us);
        for (m, l) in load_max.iter_mut().zip(&r.load_factor) {
            *m = m.max(l.max);
        }
        flights.extend(r.flight.map(|f| f.vehicles));
        for (sum, one) in [
            (&mut refused_mc, &r.refused_by_computer),
            (&mut refused_veh, &r.refused_by_vehicles),
        ] {
            sum.unsigned += one.unsigned;
            sum.bad_signature += one.bad_signature;
            sum.replay += one.replay;
            sum.stale += one.stale;
            sum.table_full += one.table_full;
        }
    }
    let n = a.episodes as f64;
    let pct = |x: u64, of: u64| {
        if of == 0 {
            0.0
        } else {
            100.0 * x as f64 / of as f64
        }
    };
    let out = serde_json::json!({
        "scenario": base.scenario.name,
        "episodes": a.episodes,
        "autopilot": a.flight.autopilot.autopilot,
        "loss": a.flight.conditions.loss,
        "wind_mps": a.flight.conditions.wind,
        "mcr_pct": 100.0 * success as f64 / n,
        "rt_pct": pct(exposed, steps),
        "prc_pct": pct(ring, steps),
        "mean_steps": steps as f64 / n,
        "outcomes": outcomes,
        "max_tick_us": max_tick,
        "signed": base.signing.is_some(),
        "refused_by_computer": refused_mc,
        "refused_by_vehicles": refused_veh,
        "airframe": base.scenario.airframe.name(),
        "load_factor_max": load_max,
    });
    let mut out = out;
    if !flights.is_empty() {
        out["flight"] = flight_summary(base.fdm, &flights);
    }
    if a.json {
        out!("{out}");
    } else {
        out!(
            "firmware-sim eval {} ({} episodes, seeds {}..{}, loss {}, wind {} m/s): MCR {:.1} %, RT {:.2} %, PRC {:.2} %, mean steps {:.1}, worst tick {} us",
            terminal_safe(&base.scenario.name),
            a.episodes,
            a.flight.seed,
            a.flight.seed + a.episodes - 1,
            a.flight.conditions.loss,
            a.flight.conditions.wind,
            100.0 * success as f64 / n,
            pct(exposed, steps),
            pct(ring, steps),
            steps as f64 / n,
            max_tick
        );
        for (k, v) in &outcomes {
            out!("    {k:<18} {v:>6}");
        }
    }
    Ok(())
}

/// Parses the command line: `--help` and `--version` print as clap prints them; a bad flag
/// is one line (clap's first, without its usage block and "For more information" hint) and
/// status 2, as clap exits.
fn parse() -> Result<Cli, std::process::ExitCode> {
    use clap::error::ErrorKind;
    match Cli::try_parse() {
        Ok(cli) => Ok(cli),
        Err(e)
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) =>
        {
            e.exit()
        }
        Err(e) => {
            let text = e.to_string();
            let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
            let line = first.strip_prefix("error: ").unwrap_or(first);
            let e = anyhow::Error::msg(line.to_string());
            eprintln!("Error: {}", ::world::terminal::error_line(e.as_ref()));
            Err(std::process::ExitCode::from(2))
        }
    }
}

/// The episodes' flight statistics in one object, per vehicle (recon, jammer): the worst
/// load factor and altitude error, the mean RMS errors, the airspeed range, the share of
/// time at a limit.
fn flight_summary(fdm: Fdm, flights: &[[firmware_sim::vehicle::Tracking; 2]]) -> serde_json::Value {
    let n = flights.len() as f64;
    let per = |k: usize| {
        let t = flights.iter().map(|f| f[k]);
        let steps: u64 = t.clone().map(|x| x.steps).sum();
        let fold = |f: fn(f32, f32) -> f32,
                    g: fn(&firmware_sim::vehicle::Tracking) -> f32,
                    init| { t.clone().map(|x| g(&x)).fold(init, f) };
        let secs = steps as f64 * f64::from(firmware_sim::vehicle::PHYSICS_DT_S);
        serde_json::json!({
            "max_load_factor": fold(f32::max, |x| x.max_load_factor, 0.0),
            "max_altitude_error_m": fold(f32::max, |x| x.max_altitude_error_m, 0.0),
            "mean_rms_turn_rate_error_deg_s": t.clone().map(|x| f64::from(x.rms_turn_rate_error_deg_s)).sum::<f64>() / n,
            "mean_rms_speed_error_mps": t.clone().map(|x| f64::from(x.rms_speed_error_mps)).sum::<f64>() / n,
            "min_airspeed_mps": fold(f32::min, |x| x.min_airspeed_mps, f32::INFINITY),
            "max_airspeed_mps": fold(f32::max, |x| x.max_airspeed_mps, 0.0),
            "saturated_pct": if secs > 0.0 { 100.0 * t.clone().map(|x| f64::from(x.saturated_s)).sum::<f64>() / secs } else { 0.0 },
        })
    };
    serde_json::json!({ "fdm": fdm.name(), "recon": per(0), "jammer": per(1) })
}

fn main() -> std::process::ExitCode {
    let cli = match parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::Run(a) => run(a),
        Command::Eval(a) => eval(a),
        Command::Vehicles(a) => split::vehicles(a),
        Command::Companion(a) => split::companion(a),
        Command::Pil(a) => pil(a),
        Command::View(a) => operator::view(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.chain().any(StdoutError::is_closed) => std::process::ExitCode::from(141),
        Err(e) => {
            // One line, never a backtrace (whatever RUST_BACKTRACE says), long inputs cut.
            eprintln!("Error: {}", ::world::terminal::error_line(e.as_ref()));
            std::process::ExitCode::FAILURE
        }
    }
}

//! Split mode: `firmware-sim vehicles --listen ADDR` and `firmware-sim companion --connect
//! ADDR` in two processes, MAVLink 2 over UDP (framing and decoding by the `mavlink` crate,
//! plain non-blocking `std` sockets so that the source address of every datagram is known),
//! like a companion computer next to a SITL autopilot.
//!
//! # Pairing (docs/spec.md section 9)
//!
//! Both processes bind loopback addresses by default; any other address needs
//! `--allow-remote`. The vehicles pair with one mission computer: the address given by
//! `--companion ADDR`, or else the first address that sends a CRC-valid frame with the
//! mission computer's ids (1/191). They answer only that address; datagrams from any other
//! address are counted (`foreign_datagrams`) and ignored. The companion accepts datagrams
//! only from the address it connects to (the vehicles), counts the rest, and ends the
//! mission only on the recon's (1/1) `MISSION END` STATUSTEXT as the mission computer queued
//! it (the computer keeps STATUSTEXT from the vehicles' ids only).
//!
//! # Clocks
//!
//! The vehicles are the master clock: it starts when they pair, and each process paces the
//! same 50 ms tick to the wall clock, sped up by `--speedup`, with absolute deadlines and
//! non-blocking sockets (a socket read timeout has the kernel's jiffy granularity, 4-10 ms
//! per empty read, which capped `--speedup 10` at about 3x). The companion sets its clock
//! from the vehicles' `time_boot_ms` and keeps it slaved to them: when it runs more than two
//! ticks ahead of their newest telemetry it waits, when it falls a tick behind it skips
//! ahead, so the drift stays within about two ticks while telemetry flows. Both report the
//! drift they saw in their JSON (`drift_max_ms`, `drift_p99_ms`). Real time, so not byte-reproducible.
//!
//! # Logs
//!
//! `--tlog` on either side is streamed: every frame received from the peer and every frame
//! sent, appended once per tick, so a killed process leaves a readable log up to its last
//! tick. The judge (vehicle side) prints the mission report.
//!
//! # Signing
//!
//! `--signing-key FILE` on both sides signs both directions (the vehicles with the
//! `mavlink` crate's signing, the companion with the mission computer's); the companion's
//! hello heartbeats are signed too, and with a key the vehicles pair only on a correctly
//! signed frame from the mission computer's ids.

use crate::{env, load_blob, Common, Transport};
use ::world::out;
use ::world::scenario::Scenario;
use anyhow::{bail, Context, Result};
use clap::Args;
use firmware_sim::brain::{Brain, Homing, PolicyBrain};
use firmware_sim::computer::{Briefing, MissionComputer};
use firmware_sim::link::FaultyPipe;
use firmware_sim::signing::{CrateSigning, Refusals};
use firmware_sim::sim::{computer_config, unix_now_us, TICK_US};
use firmware_sim::tlog::TlogFile;
use firmware_sim::wire::{self, decode_datagram, Decoded};
use firmware_sim::world::World;
use mavlink::dialects::common::MavMessage;
use mission_computer::protocol::COMPANION_LINK_ID;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `firmware-sim vehicles`.
#[derive(Args)]
pub struct VehiclesArgs {
    #[command(flatten)]
    common: Common,
    /// Address to listen on, e.g. 127.0.0.1:14550 (loopback unless --allow-remote).
    #[arg(long, default_value = "127.0.0.1:14550")]
    listen: String,
    /// Pair only with the mission computer at this address (default: the first address that
    /// sends a valid frame with the mission computer's ids 1/191).
    #[arg(long)]
    companion: Option<String>,
    /// Allow non-loopback addresses for --listen and --companion.
    #[arg(long)]
    allow_remote: bool,
    /// Episode seed (start jitter, wind, noise, faults); the companion must use the same.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Simulated seconds per wall second (both processes must agree).
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Stop after this many simulated seconds even if the mission goes on.
    #[arg(long)]
    duration: Option<f64>,
    /// Seconds to wait for the companion's first frame.
    #[arg(long, default_value_t = 30.0)]
    wait: f64,
    /// Stream the vehicles' MAVLink log here (.tlog, appended every tick).
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Arguments of `firmware-sim companion`.
#[derive(Args)]
pub struct CompanionArgs {
    #[command(flatten)]
    common: Common,
    /// The vehicles' address, e.g. 127.0.0.1:14550 (loopback unless --allow-remote).
    #[arg(long, default_value = "127.0.0.1:14550")]
    connect: String,
    /// Local address to bind (loopback unless --allow-remote); port 0 picks one.
    #[arg(long, default_value = "127.0.0.1:0")]
    bind: String,
    /// Allow non-loopback addresses for --connect and --bind.
    #[arg(long)]
    allow_remote: bool,
    /// Episode seed: selects the briefing (the random layouts depend on it).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Simulated seconds per wall second (both processes must agree).
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Stop after this many simulated seconds even without a mission end.
    #[arg(long)]
    duration: Option<f64>,
    /// Stream the companion's MAVLink log here (.tlog, appended every tick).
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Seconds to wait for the vehicles' first frame, and of silence before giving up.
    #[arg(long, default_value_t = 30.0)]
    wait: f64,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

fn check_speedup(s: f64) -> Result<()> {
    if !(s.is_finite() && (0.01..=1000.0).contains(&s)) {
        bail!("--speedup must be between 0.01 and 1000, got {s}");
    }
    Ok(())
}

fn check_wait(w: f64) -> Result<Duration> {
    if !(w.is_finite() && w > 0.0 && w <= 3600.0) {
        bail!("--wait must be in (0, 3600] s, got {w}");
    }
    Ok(Duration::from_secs_f64(w))
}

fn check_transport(c: &Common) -> Result<()> {
    if c.transport != Transport::Udp {
        bail!("--transport memory is for `run` and `eval`; split mode is UDP only");
    }
    Ok(())
}

fn limit_us(duration: Option<f64>) -> Result<u64> {
    match duration {
        None => Ok(u64::from(runtime::mission::MAX_STEPS + 5) * 1_000_000),
        Some(d) if d.is_finite() && d > 0.0 && d <= 10_000.0 => Ok((d * 1e6) as u64),
        Some(d) => bail!("--duration must be in (0, 10000] s, got {d}"),
    }
}

/// Resolves `addr` for `flag`, refusing a non-loopback address without `--allow-remote`.
fn address(flag: &str, addr: &str, allow_remote: bool) -> Result<SocketAddr> {
    let a = addr
        .to_socket_addrs()
        .ok()
        .and_then(|mut it| it.next())
        .with_context(|| format!("{flag} {addr}: not an address HOST:PORT"))?;
    if !a.ip().is_loopback() && !allow_remote {
        bail!("{flag} {addr}: not a loopback address (pass --allow-remote to use it)");
    }
    Ok(a)
}

fn bind(flag: &str, addr: SocketAddr) -> Result<UdpSocket> {
    let s = UdpSocket::bind(addr).with_context(|| format!("{flag} {addr}: cannot bind"))?;
    s.set_nonblocking(true)
        .with_context(|| format!("{flag} {addr}"))?;
    Ok(s)
}

/// At most this many datagrams are read per tick; the rest wait in the socket for the next.
const MAX_DATAGRAMS_PER_TICK: usize = 4096;

/// Everything queued on the socket now, with its sender (non-blocking).
fn drain(sock: &UdpSocket) -> Vec<(SocketAddr, Vec<u8>)> {
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    while out.len() < MAX_DATAGRAMS_PER_TICK {
        match sock.recv_from(&mut buf) {
            Ok((n, from)) => out.push((from, buf[..n].to_vec())),
            // An ICMP "port unreachable" from an earlier send (the peer not up yet): the
            // error is consumed, more datagrams may be queued behind it.
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
            Err(_) => break, // WouldBlock: nothing more queued
        }
    }
    out
}

fn send(sock: &UdpSocket, to: SocketAddr, frames: &[Vec<u8>]) {
    for f in frames {
        // A full socket buffer or an absent peer loses the datagram, as a radio link would.
        let _ = sock.send_to(f, to);
    }
}

/// The 99th percentile of the drift samples, ms.
fn p99(mut v: Vec<i64>) -> i64 {
    v.sort_unstable();
    v.get(v.len().saturating_sub(1) * 99 / 100)
        .copied()
        .unwrap_or(0)
}

fn pace(start: Instant, sim_us: u64, speedup: f64) {
    let due = Duration::from_secs_f64(sim_us as f64 * 1e-6 / speedup);
    if let Some(wait) = due.checked_sub(start.elapsed()) {
        std::thread::sleep(wait);
    }
}

/// Counters of what arrived on a split-mode socket.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
struct Inbound {
    /// Datagrams from an address other than the paired peer (ignored).
    foreign_datagrams: u64,
    /// Datagrams (from anyone) without a single valid frame.
    garbage_datagrams: u64,
    /// Bytes of the peer's datagrams that belonged to no valid frame.
    garbage_bytes: u64,
    /// CRC-valid frames from the peer that did not parse.
    rejected_frames: u64,
}

impl Inbound {
    /// Decodes `d` from `from`; `None` (counted) unless it comes from `peer`.
    fn take(&mut self, from: SocketAddr, peer: Option<SocketAddr>, d: &[u8]) -> Option<Decoded> {
        let dec = decode_datagram(d);
        self.garbage_datagrams += u64::from(dec.frames.is_empty());
        if peer.is_some_and(|p| p != from) {
            self.foreign_datagrams += 1;
            return None;
        }
        self.garbage_bytes += dec.skipped_bytes as u64;
        self.rejected_frames += dec.rejected_frames as u64;
        Some(dec)
    }
}

fn open_tlog(path: Option<&PathBuf>) -> Result<Option<TlogFile>> {
    path.map(|p| TlogFile::create(p).with_context(|| format!("--tlog {}", p.display())))
        .transpose()
}

fn flush(tlog: &mut Option<TlogFile>, path: Option<&PathBuf>) -> Result<()> {
    if let (Some(t), Some(p)) = (tlog.as_mut(), path) {
        t.flush()
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// Runs the vehicle side.
pub fn vehicles(a: VehiclesArgs) -> Result<()> {
    let key = crate::signing_key(&a.common)?;
    check_speedup(a.speedup)?;
    let wait = check_wait(a.wait)?;
    check_transport(&a.common)?;
    let limit = limit_us(a.duration)?;
    let scenario = Scenario::resolve(&a.common.scenario)?;
    let ep = scenario.episode(a.seed)?;
    let mut world = World::new(
        &ep.state,
        a.seed,
        env(&a.common.conditions, &a.common.autopilot, a.seed)?,
    )
    .with_signing(key);
    let listen = address("--listen", &a.listen, a.allow_remote)?;
    let fixed = a
        .companion
        .as_deref()
        .map(|c| address("--companion", c, a.allow_remote))
        .transpose()?;
    let sock = bind("--listen", listen)?;
    let mut pipe = FaultyPipe::new(
        crate::link_faults(&a.common.conditions)?,
        a.seed.wrapping_mul(2).wrapping_add(0x11),
    );
    let mut tlog = open_tlog(a.tlog.as_ref())?;
    let mut inbound = Inbound::default();
    // Wait for the mission computer: the first address that sends its ids (or --companion);
    // with a key, in a frame whose signature the vehicles' link accepts.
    let waited = Instant::now();
    let peer = 'pair: loop {
        for (from, d) in drain(&sock) {
            let Some(dec) = inbound.take(from, fixed, &d) else {
                continue;
            };
            let mc_ids = (wire::COMPANION_SYSID, wire::COMPANION_COMPID);
            let mut paired = false;
            for f in dec.frames {
                if wire::source(&f.header) == Some(mc_ids) {
                    paired |= world.handle(&f, 0);
                }
            }
            if paired {
                break 'pair from;
            }
            // Valid frames from someone else, before pairing: not a mission computer.
            inbound.foreign_datagrams += u64::from(fixed.is_none());
        }
        if waited.elapsed() > wait {
            bail!("no companion heard on {} within {} s", a.listen, a.wait);
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let start = Instant::now();
    let mut now = 0;
    let mut drift_max_ms = 0i64;
    let mut drifts = Vec::with_capacity(10_100);
    while now <= limit && world.outcome().is_none() {
        // The newest setpoint stamp (the companion's clock) that arrived this tick.
        let mut mc_ms = None::<i64>;
        pace(start, now, a.speedup);
        let out = pipe.pass(world.poll(now));
        if let Some(t) = tlog.as_mut() {
            for p in &out {
                t.record(now, p);
            }
        }
        send(&sock, peer, &out);
        for (from, d) in drain(&sock) {
            let Some(dec) = inbound.take(from, Some(peer), &d) else {
                continue;
            };
            for f in dec.frames {
                if let (MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp), Some((1, 191))) =
                    (&f.msg, wire::source(&f.header))
                {
                    mc_ms = mc_ms.max(Some(i64::from(sp.time_boot_ms)));
                }
                if let Some(t) = tlog.as_mut() {
                    t.record(now, &f.bytes);
                }
                world.handle(&f, now);
            }
        }
        if let Some(mc) = mc_ms {
            let d = (now as i64 / 1000 - mc).abs();
            drift_max_ms = drift_max_ms.max(d);
            drifts.push(d);
        }
        flush(&mut tlog, a.tlog.as_ref())?;
        now += TICK_US;
    }
    let wall_s = start.elapsed().as_secs_f64();
    let sim_s = now.min(limit) as f64 * 1e-6;
    let s = world.stats();
    let report = serde_json::json!({
        "scenario": scenario.name,
        "seed": a.seed,
        "transport": "udp-split",
        "companion": peer.to_string(),
        "outcome": s.outcome.map(|o| o.name()).unwrap_or("unfinished"),
        "steps": s.steps,
        "exposed_steps": s.exposed_steps,
        "ring_steps": s.ring_steps,
        "fl_km": s.fl_km,
        "setpoints_accepted": world.vehicles.iter().map(|v| v.accepted).sum::<u64>(),
        "packets_rejected": world.rejected() + inbound.rejected_frames,
        "foreign_datagrams": inbound.foreign_datagrams,
        "garbage_datagrams": inbound.garbage_datagrams,
        "garbage_bytes": inbound.garbage_bytes,
        "packets_dropped": pipe.stats.dropped,
        "failsafe_events": world.failsafe_events(),
        "sim_time_s": sim_s,
        "wall_s": wall_s,
        "speedup_achieved": sim_s / wall_s.max(1e-9),
        "drift_max_ms": drift_max_ms,
        "drift_p99_ms": p99(drifts),
        "tlog_records": tlog.as_ref().map(|t| t.records()),
        "signed": key.is_some(),
        "refused_by_vehicles": Refusals::from(world.signing_stats()),
    });
    if a.json {
        out!("{report}");
    } else {
        out!("firmware-sim vehicles: {report}");
    }
    Ok(())
}

fn fly_companion<B: Brain>(a: &CompanionArgs, brain: B) -> Result<()> {
    let key = crate::signing_key(&a.common)?;
    check_speedup(a.speedup)?;
    let wait = check_wait(a.wait)?;
    check_transport(&a.common)?;
    let limit = limit_us(a.duration)?;
    let scenario = Scenario::resolve(&a.common.scenario)?;
    let ep = scenario.episode(a.seed)?;
    let brief = Briefing {
        target: ep.state.target,
        threats: ep.state.threats.clone(),
    };
    let peer = address("--connect", &a.connect, a.allow_remote)?;
    let sock = bind("--bind", address("--bind", &a.bind, a.allow_remote)?)?;
    let mut pipe = FaultyPipe::new(
        crate::link_faults(&a.common.conditions)?,
        a.seed.wrapping_mul(2).wrapping_add(0x12),
    );
    let mut tlog = open_tlog(a.tlog.as_ref())?;
    let mut inbound = Inbound::default();
    // Say hello until the vehicles answer (they start their clock when they pair with us).
    let waited = Instant::now();
    let hello = wire::encode(
        wire::header(wire::COMPANION_SYSID, wire::COMPANION_COMPID, 0),
        &wire::companion_heartbeat(),
    );
    let newest_telemetry = |frames: &[wire::Frame]| {
        frames
            .iter()
            .filter_map(|f| match (&f.msg, wire::source(&f.header)) {
                (MavMessage::LOCAL_POSITION_NED(p), Some((1 | 2, 1))) => Some(p.time_boot_ms),
                _ => None,
            })
            .max()
    };
    // Signs the hellos and, with a key, lets only verified frames start our clock (the
    // computer, created after the hellos, verifies everything again with its own floor).
    let mut hello_signing = key.map(|k| CrateSigning::new(k, COMPANION_LINK_ID));
    let mut first: Vec<wire::Frame> = Vec::new();
    // Hello every 20 ms, listen every millisecond (at --speedup 10 a 20 ms nap would start
    // our clock 200 simulated ms behind theirs).
    for k in 0u64.. {
        if k % 20 == 0 {
            // Signed afresh each time: a signed stream's timestamps must increase.
            let hello = match &hello_signing {
                Some(s) => s.sign(&hello),
                None => hello.clone(),
            };
            send(&sock, peer, std::slice::from_ref(&hello));
        }
        for (from, d) in drain(&sock) {
            if let Some(dec) = inbound.take(from, Some(peer), &d) {
                first.extend(dec.frames.into_iter().filter(|f| {
                    hello_signing
                        .as_mut()
                        .is_none_or(|s| s.verify(&f.bytes).is_ok())
                }));
            }
        }
        if !first.is_empty() {
            break;
        }
        if waited.elapsed() > wait {
            bail!("no vehicles heard at {} within {} s", a.connect, a.wait);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // Our clock starts at the vehicles' (their time_boot_ms), so decisions fall on their
    // whole seconds even if we heard them late.
    let t0_ms = newest_telemetry(&first).unwrap_or(0);
    // Created after the hellos: its signing clock (+10 µs) is then past their timestamps.
    let mut mc = MissionComputer::new(
        computer_config(
            key,
            unix_now_us() + 10,
            crate::profile(&a.common.autopilot)?,
        ),
        brief,
        brain,
    );
    let mut now = u64::from(t0_ms) * 1000 / TICK_US * TICK_US;
    let shifted =
        |now: u64| Instant::now() - Duration::from_secs_f64(now as f64 * 1e-6 / a.speedup);
    let mut start = shifted(now);
    let wall = Instant::now();
    let (mut ended, mut heard, mut silent) = (None, Instant::now(), false);
    let (mut vehicles_us, mut drift_max_ms) = (None::<u64>, 0i64);
    let mut drifts = Vec::with_capacity(10_100);
    let (mut waits, mut skips) = (0u64, 0u64);
    while now <= limit && ended.is_none() {
        pace(start, now, a.speedup);
        let mut frames = std::mem::take(&mut first);
        for (from, d) in drain(&sock) {
            if let Some(dec) = inbound.take(from, Some(peer), &d) {
                heard = Instant::now();
                frames.extend(dec.frames);
            }
        }
        if heard.elapsed() > wait {
            silent = true; // the vehicles stopped (or died) without a MISSION END we heard
            break;
        }
        if let Some(t) = newest_telemetry(&frames) {
            // The vehicles' clock, from their address and ids only (a stamp beyond the
            // mission's length is no clock to follow).
            let t_us = u64::from(t) * 1000;
            if t_us <= limit + CLOCK_SLACK_US {
                vehicles_us = Some(vehicles_us.map_or(t_us, |v| v.max(t_us)));
            }
        }
        if let Some(v) = vehicles_us {
            let lead = now as i64 - v as i64;
            drift_max_ms = drift_max_ms.max(lead.abs() / 1000);
            drifts.push(lead.abs() / 1000);
            if lead < -(TICK_US as i64) {
                // Behind the vehicles: skip to their time (the ticks in between are not flown).
                now = v / TICK_US * TICK_US;
                start = shifted(now);
                skips += 1;
            } else if lead > 2 * TICK_US as i64 {
                // Ahead: pace this tick as if we were at their time, i.e. wait for them.
                start = shifted(v);
                waits += 1;
            }
        }
        for f in frames {
            if let Some(t) = tlog.as_mut() {
                t.record(now, &f.bytes);
            }
            mc.handle(&f, now);
        }
        // Only the computer's queue of vehicle STATUSTEXT decides the end: it holds texts
        // from the vehicles' ids only, and we took datagrams from the vehicles only.
        if let Some(e) = mc.vehicle_events().iter().find_map(|e| {
            e.strip_prefix("1: ")
                .filter(|t| t.starts_with("MISSION END"))
        }) {
            ended = Some(e.to_string());
        }
        let out = mc.poll(now);
        if let Some(t) = tlog.as_mut() {
            for p in &out {
                t.record(now, p);
            }
        }
        send(&sock, peer, &pipe.pass(out));
        flush(&mut tlog, a.tlog.as_ref())?;
        now += TICK_US;
    }
    let s = mc.stats();
    let sim_s = now.min(limit) as f64 * 1e-6 - f64::from(t0_ms) * 1e-3;
    let wall_s = wall.elapsed().as_secs_f64();
    let report = serde_json::json!({
        "mission_end": ended,
        "vehicles_silent": silent,
        "sim_time_s": now.min(limit) as f64 * 1e-6,
        "wall_s": wall_s,
        "speedup_achieved": sim_s / wall_s.max(1e-9),
        "drift_max_ms": drift_max_ms,
        "drift_p99_ms": p99(drifts),
        "clock_waits": waits,
        "clock_skips": skips,
        "setpoints_sent": s.setpoints_sent,
        "rejected": s.rejected,
        "stale": s.stale,
        "clock_jumps": s.clock_jumps,
        "position_jumps": s.position_jumps,
        "reanchors": s.reanchors,
        "loiter_entries": s.loiter_entries,
        "decisions": s.decisions,
        "inbound": inbound,
        "tlog_records": tlog.as_ref().map(|t| t.records()),
        "signed": key.is_some(),
        "refused_by_computer": Refusals::from(s.signing),
    });
    if a.json {
        out!("{report}");
    } else {
        out!(
            "firmware-sim companion: {} after {:.1} s simulated ({:.1}x, drift <= {} ms); setpoints sent {}, rejected {}, foreign datagrams {}, loiter entries {}, tlog records {}",
            ended.as_deref().unwrap_or(if silent {
                "no MISSION END heard, the vehicles fell silent"
            } else {
                "no MISSION END heard"
            }),
            now.min(limit) as f64 * 1e-6,
            sim_s / wall_s.max(1e-9),
            drift_max_ms,
            s.setpoints_sent,
            s.rejected,
            inbound.foreign_datagrams,
            s.loiter_entries,
            tlog.as_ref().map_or(0, |t| t.records())
        );
        if key.is_some() {
            let r = Refusals::from(s.signing);
            out!(
                "  signed: refused {} (unsigned {}, bad signature {}, replay {}, stale {}, table full {})",
                r.total(), r.unsigned, r.bad_signature, r.replay, r.stale, r.table_full
            );
        }
    }
    Ok(())
}

/// The companion's clock follows the vehicles' stamps up to this far past the mission's
/// length.
const CLOCK_SLACK_US: u64 = 10_000_000;

/// Runs the companion side.
pub fn companion(a: CompanionArgs) -> Result<()> {
    let blob = load_blob(a.common.model.as_deref())?;
    match &blob {
        Some(b) => {
            let brain = PolicyBrain::from_bytes(b)
                .map_err(|e| anyhow::anyhow!("model rejected by the runtime: {e}"))?;
            fly_companion(&a, brain)
        }
        None => fly_companion(&a, Homing),
    }
}

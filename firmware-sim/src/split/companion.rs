//! `firmware-sim companion`: the companion side of the split mode, the mission computer in
//! this process ([`CompanionSide`]); it says hello until the vehicles answer, starts its
//! clock at theirs and keeps it slaved to their telemetry, flies the real-time loop and ends
//! on the recon's MISSION END.

use crate::split::pairing;
use crate::split::peer::{wait_for_peer, PeerLink};
use crate::split::realtime::{fly_real_time, Clock, Drift, Side};
use crate::split::session::{address, peer_address, SplitArgs};
use crate::{FlightArgs, HostArgs};
use anyhow::{bail, Result};
use clap::Args;
use firmware_sim::brain::Brain;
use firmware_sim::computer::HostComputer;
use firmware_sim::link::Direction;
use firmware_sim::signing::{CrateSigning, Refusals};
use firmware_sim::sim::{unix_now_us, Computer, TICK_US};
use firmware_sim::wire::{self, Frame};
use mavlink::dialects::common::MavMessage;
use mission_computer::protocol::COMPANION_LINK_ID;
use std::time::{Duration, Instant};
use world::out;

/// Arguments of `firmware-sim companion`.
#[derive(Args)]
pub struct CompanionArgs {
    #[command(flatten)]
    host: HostArgs,
    #[command(flatten)]
    flight: FlightArgs,
    /// The vehicles' address, e.g. 127.0.0.1:14550 (loopback unless --allow-remote).
    #[arg(long, default_value = "127.0.0.1:14550")]
    connect: String,
    /// Local address to bind (loopback unless --allow-remote); port 0 picks one.
    #[arg(long, default_value = "127.0.0.1:0")]
    bind: String,
    #[command(flatten)]
    split: SplitArgs,
}

/// The companion's clock follows the vehicles' stamps up to this far past the mission's
/// length.
const CLOCK_SLACK_US: u64 = 10_000_000;

/// The newest `time_boot_ms` of the vehicles' telemetry in `frames`.
fn newest_telemetry(frames: &[Frame]) -> Option<u32> {
    frames
        .iter()
        .filter_map(|f| match (&f.msg, wire::source(&f.header)) {
            (MavMessage::LOCAL_POSITION_NED(p), Some((1 | 2, 1))) => Some(p.time_boot_ms),
            _ => None,
        })
        .max()
}

/// The companion side: the mission computer, its clock slaved to the vehicles'.
struct CompanionSide<B: Brain> {
    mc: HostComputer<B>,
    limit_us: u64,
    wait: Duration,
    /// The vehicles' clock: their newest telemetry stamp, µs.
    vehicles_us: Option<u64>,
    drift: Drift,
    waits: u64,
    skips: u64,
    /// The recon's MISSION END, once heard.
    ended: Option<String>,
    /// The vehicles fell silent for longer than `wait`.
    silent: bool,
}

impl<B: Brain> Side for CompanionSide<B> {
    const SENDS_FIRST: bool = false;
    const LOGS_WIRE: bool = false;

    fn outgoing(&mut self, now: u64) -> Vec<Vec<u8>> {
        self.mc.poll(now)
    }

    fn retime(
        &mut self,
        frames: &[Frame],
        heard: Instant,
        now: &mut u64,
        clock: &mut Clock,
    ) -> bool {
        if heard.elapsed() > self.wait {
            self.silent = true; // the vehicles stopped (or died) without a MISSION END we heard
            return false;
        }
        if let Some(t) = newest_telemetry(frames) {
            // The vehicles' clock, from their address and ids only (a stamp beyond the
            // mission's length is no clock to follow).
            let t_us = u64::from(t) * 1000;
            if t_us <= self.limit_us + CLOCK_SLACK_US {
                self.vehicles_us = Some(self.vehicles_us.map_or(t_us, |v| v.max(t_us)));
            }
        }
        if let Some(v) = self.vehicles_us {
            let lead = *now as i64 - v as i64;
            self.drift.record(lead.abs() / 1000);
            if lead < -(TICK_US as i64) {
                // Behind the vehicles: skip to their time (the ticks in between are not flown).
                *now = v / TICK_US * TICK_US;
                clock.set(*now);
                self.skips += 1;
            } else if lead > 2 * TICK_US as i64 {
                // Ahead: pace this tick as if we were at their time, i.e. wait for them.
                clock.set(v);
                self.waits += 1;
            }
        }
        true
    }

    fn handle(&mut self, frames: &[Frame], now: u64) {
        for f in frames {
            self.mc.handle(f, now);
        }
        // Only the computer's queue of vehicle STATUSTEXT decides the end: it holds texts
        // from the vehicles' ids only, and we took datagrams from the vehicles only.
        if let Some(e) = self.mc.vehicle_events().iter().find_map(|e| {
            e.strip_prefix("1: ")
                .filter(|t| t.starts_with("MISSION END"))
        }) {
            self.ended = Some(e.to_string());
        }
    }

    fn ended(&self) -> bool {
        self.ended.is_some()
    }
}

/// Runs the companion side.
pub fn companion(a: CompanionArgs) -> Result<()> {
    let s = a.split.session(&a.flight, a.host.transport, || {
        Ok(Computer::Host(a.host.model()?))
    })?;
    let f = &s.flight;
    let Computer::Host(model) = &f.computer else {
        bail!("the companion flies a model in this process");
    };
    let brain = model.brain()?;
    let brief = f.briefing()?;
    let allow = a.split.allow_remote;
    let peer = peer_address("--connect", &a.connect, allow)?;
    let mut end = PeerLink::open(
        "--bind",
        address("--bind", &a.bind, allow)?,
        Direction::Up,
        f,
    )?;
    // Say hello until the vehicles answer (they start their clock when they pair with us).
    let hello = wire::encode(
        wire::header(wire::COMPANION_SYSID, wire::COMPANION_COMPID, 0),
        &wire::companion_heartbeat(),
    );
    // Signs the hellos and, with a key, lets only verified frames start our clock (the
    // computer, created after the hellos, verifies everything again with its own floor).
    let mut hello_signing = f.signing.map(|k| CrateSigning::new(k, COMPANION_LINK_ID));
    // Hello every 20 ms, listen every millisecond (at --speedup 10 a 20 ms nap would start
    // our clock 200 simulated ms behind theirs).
    let first = wait_for_peer(
        s.wait,
        |k| {
            if k % 20 == 0 {
                // Signed afresh each time: a signed stream's timestamps must increase.
                let hello = match &hello_signing {
                    Some(s) => s.sign(&hello),
                    None => hello.clone(),
                };
                end.send(peer, std::slice::from_ref(&hello));
            }
            let mut first: Vec<Frame> = end
                .receive(peer)
                .into_iter()
                .filter(|f| {
                    hello_signing
                        .as_mut()
                        .is_none_or(|s| s.verify(&f.bytes).is_ok())
                })
                .collect();
            // The vehicles' challenge (keyed pairing): answered, signed, and not telemetry.
            if let Some(s) = &hello_signing {
                first.retain(|f| {
                    let Some(a) = pairing::answer(f, unix_now_us() as i64 * 1000) else {
                        return true;
                    };
                    let h = wire::header(wire::COMPANION_SYSID, wire::COMPANION_COMPID, 0);
                    end.send(peer, &[s.sign(&wire::encode(h, &a))]);
                    false
                });
            }
            (!first.is_empty()).then_some(first)
        },
        || {
            format!(
                "no vehicles heard at {} within {} s",
                a.connect, a.split.wait
            )
        },
    )?;
    // Our clock starts at the vehicles' (their time_boot_ms), so decisions fall on their
    // whole seconds even if we heard them late.
    let t0_ms = newest_telemetry(&first).unwrap_or(0);
    // Created after the hellos: its signing clock (+10 µs) is then past their timestamps.
    let mut side = CompanionSide {
        mc: HostComputer::new(f.computer_config(unix_now_us() + 10), brief, brain),
        limit_us: s.limit_us,
        wait: s.wait,
        vehicles_us: None,
        drift: Drift::default(),
        waits: 0,
        skips: 0,
        ended: None,
        silent: false,
    };
    let start = u64::from(t0_ms) * 1000 / TICK_US * TICK_US;
    let (now, wall_s) = fly_real_time(
        &mut side,
        &mut end,
        peer,
        (start, first),
        s.limit_us,
        s.speedup,
    )?;
    let limit = s.limit_us;
    let st = side.mc.stats();
    let sim_s = now.min(limit) as f64 * 1e-6 - f64::from(t0_ms) * 1e-3;
    let (ended, silent) = (&side.ended, side.silent);
    let report = serde_json::json!({
        "mission_end": ended,
        "vehicles_silent": silent,
        "sim_time_s": now.min(limit) as f64 * 1e-6,
        "wall_s": wall_s,
        "speedup_achieved": sim_s / wall_s.max(1e-9),
        "drift_max_ms": side.drift.max_ms,
        "drift_p99_ms": side.drift.p99(),
        "clock_waits": side.waits,
        "clock_skips": side.skips,
        "setpoints_sent": st.setpoints_sent,
        "rejected": st.rejected,
        "stale": st.stale,
        "clock_jumps": st.clock_jumps,
        "position_jumps": st.position_jumps,
        "reanchors": st.reanchors,
        "loiter_entries": st.loiter_entries,
        "decisions": st.decisions,
        "inbound": end.inbound,
        "tlog_records": end.tlog_records(),
        "signed": f.signing.is_some(),
        "refused_by_computer": Refusals::from(st.signing),
    });
    if a.split.output.json {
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
            side.drift.max_ms,
            st.setpoints_sent,
            st.rejected,
            end.inbound.foreign_datagrams,
            st.loiter_entries,
            end.tlog_records().unwrap_or(0)
        );
        if f.signing.is_some() {
            let r = Refusals::from(st.signing);
            out!(
                "  signed: refused {} (unsigned {}, bad signature {}, replay {}, stale {}, table full {})",
                r.total(), r.unsigned, r.bad_signature, r.replay, r.stale, r.table_full
            );
        }
    }
    Ok(())
}

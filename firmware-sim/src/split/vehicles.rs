//! `firmware-sim vehicles`: the vehicle side of the split mode, the two vehicles and the
//! judge ([`VehicleSide`]); it pairs with the first mission computer it hears (or the one
//! `--companion` names; with a key, the first that answers a fresh challenge:
//! [`crate::split::pairing`]), flies the real-time loop and prints the judge's report.

use crate::split::pairing::Challenges;
use crate::split::peer::{wait_for_peer, PeerLink};
use crate::split::realtime::{fly_real_time, Drift, Side};
use crate::split::session::{address, peer_address, SplitArgs};
use crate::{FlightArgs, HostArgs};
use anyhow::Result;
use clap::Args;
use firmware_sim::fleet::Fleet;
use firmware_sim::link::Direction;
use firmware_sim::signing::{CrateSigning, Refusals};
use firmware_sim::sim::Computer;
use firmware_sim::wire::{self, Frame};
use mavlink::dialects::common::MavMessage;
use world::out;

/// Arguments of `firmware-sim vehicles`.
#[derive(Args)]
pub struct VehiclesArgs {
    #[command(flatten)]
    host: HostArgs,
    #[command(flatten)]
    flight: FlightArgs,
    /// Address to listen on, e.g. 127.0.0.1:14550 (loopback unless --allow-remote).
    #[arg(long, default_value = "127.0.0.1:14550")]
    listen: String,
    /// Pair only with the mission computer at this address (default: the first address that
    /// sends a valid frame with the mission computer's ids 1/191).
    #[arg(long)]
    companion: Option<String>,
    #[command(flatten)]
    split: SplitArgs,
}

/// The vehicle side: the two vehicles and the judge.
struct VehicleSide {
    fleet: Fleet,
    drift: Drift,
}

impl Side for VehicleSide {
    const SENDS_FIRST: bool = true;
    const LOGS_WIRE: bool = true;

    fn outgoing(&mut self, now: u64) -> Vec<Vec<u8>> {
        self.fleet.poll(now)
    }

    fn handle(&mut self, frames: &[Frame], now: u64) {
        // The newest setpoint stamp (the companion's clock) that arrived this tick.
        let mut mc_ms = None::<i64>;
        for f in frames {
            if let (MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp), Some((1, 191))) =
                (&f.msg, wire::source(&f.header))
            {
                mc_ms = mc_ms.max(Some(i64::from(sp.time_boot_ms)));
            }
            self.fleet.handle(f, now);
        }
        if let Some(mc) = mc_ms {
            self.drift.record((now as i64 / 1000 - mc).abs());
        }
    }

    fn ended(&self) -> bool {
        self.fleet.outcome().is_some()
    }
}

/// Runs the vehicle side.
pub fn vehicles(a: VehiclesArgs) -> Result<()> {
    // The mission computer is the companion process; `--model` is not read here.
    let s = a
        .split
        .session(&a.flight, a.host.transport, || Ok(Computer::Peer))?;
    let f = &s.flight;
    let ep = f.scenario.episode(f.seed)?;
    let mut side = VehicleSide {
        fleet: Fleet::new(&ep.state, f.seed, f.environment())
            .with_signing(f.signing)
            .with_fdm(f.fdm)?,
        drift: Drift::default(),
    };
    let allow = a.split.allow_remote;
    let listen = address("--listen", &a.listen, allow)?;
    let fixed = a
        .companion
        .as_deref()
        .map(|c| peer_address("--companion", c, allow))
        .transpose()?;
    let mut end = PeerLink::open("--listen", listen, Direction::Down, f)?;
    // With a key, what signs the challenges (the recon's ids, the vehicles' link id).
    let challenger = f
        .signing
        .map(|k| CrateSigning::new(k, mission_computer::protocol::VEHICLES_LINK_ID));
    let mut challenges = Challenges::default();
    // Wait for the mission computer: the first address that sends its ids (or --companion);
    // with a key, the first that answers a fresh challenge (`pairing`).
    let peer = wait_for_peer(
        s.wait,
        |_| {
            for (from, d) in end.drain() {
                let Some(dec) = end.inbound.take(from, fixed, &d) else {
                    continue;
                };
                let mc_ids = (wire::COMPANION_SYSID, wire::COMPANION_COMPID);
                let mut paired = false;
                for f in dec.frames {
                    if wire::source(&f.header) != Some(mc_ids) {
                        continue;
                    }
                    let Some(signer) = &challenger else {
                        paired |= side.fleet.handle(&f, 0);
                        continue;
                    };
                    // Checked, not recorded: an unpaired stream sets no replay floor.
                    if !side.fleet.acceptable(&f) {
                        continue;
                    }
                    if challenges.answered(from, &f) {
                        paired = true;
                    } else if let Some(c) = challenges.due(from) {
                        let c = wire::encode(wire::header(wire::RECON_SYSID, 1, 0), &c);
                        end.send(from, &[signer.sign(&c)]);
                    }
                }
                if paired {
                    return Some(from);
                }
                // Valid frames from someone else, before pairing: not a mission computer.
                end.inbound.foreign_datagrams += u64::from(fixed.is_none());
            }
            None
        },
        || {
            format!(
                "no companion heard on {} within {} s",
                a.listen, a.split.wait
            )
        },
    )?;
    let (now, wall_s) = fly_real_time(
        &mut side,
        &mut end,
        peer,
        (0, Vec::new()),
        s.limit_us,
        s.speedup,
    )?;
    let sim_s = now.min(s.limit_us) as f64 * 1e-6;
    let fleet = &side.fleet;
    let st = fleet.stats();
    let report = serde_json::json!({
        "scenario": f.scenario.name,
        "seed": f.seed,
        "transport": "udp-split",
        "companion": peer.to_string(),
        "outcome": st.outcome.map(|o| o.name()).unwrap_or("unfinished"),
        "steps": st.steps,
        "exposed_steps": st.exposed_steps,
        "ring_steps": st.ring_steps,
        "fl_km": st.fl_km,
        "setpoints_accepted": fleet.vehicles.iter().map(|v| v.accepted).sum::<u64>(),
        "packets_rejected": fleet.rejected() + end.inbound.rejected_frames,
        "foreign_datagrams": end.inbound.foreign_datagrams,
        "garbage_datagrams": end.inbound.garbage_datagrams,
        "garbage_bytes": end.inbound.garbage_bytes,
        "packets_dropped": end.pipe.stats.dropped,
        "failsafe_events": fleet.failsafe_events(),
        "sim_time_s": sim_s,
        "wall_s": wall_s,
        "speedup_achieved": sim_s / wall_s.max(1e-9),
        "drift_max_ms": side.drift.max_ms,
        "drift_p99_ms": side.drift.p99(),
        "tlog_records": end.tlog_records(),
        "signed": f.signing.is_some(),
        "refused_by_vehicles": Refusals::from(fleet.signing_stats()),
    });
    if a.split.output.json {
        out!("{report}");
    } else {
        out!("firmware-sim vehicles: {report}");
    }
    Ok(())
}

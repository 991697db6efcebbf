//! What both split-mode processes set up the same way: the flags they share
//! ([`SplitArgs`]), checked into a [`Session`] with the flight the shared flight flags
//! describe, and the rule for addresses (loopback unless `--allow-remote`).

use crate::{FlightArgs, Output};
use anyhow::{bail, Context, Result};
use clap::Args;
use firmware_sim::link::Transport;
use firmware_sim::sim::{Computer, Flight};
use std::net::{SocketAddr, ToSocketAddrs};
use std::time::Duration;

/// The flags both split-mode processes take.
#[derive(Args)]
pub struct SplitArgs {
    /// Allow non-loopback addresses (`vehicles`: --listen and --companion; `companion`:
    /// --connect and --bind).
    #[arg(long)]
    pub allow_remote: bool,
    /// Simulated seconds per wall second (both processes must agree).
    #[arg(long, default_value_t = 1.0)]
    pub speedup: f64,
    /// Stop after this many simulated seconds even if the mission goes on.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Seconds to wait for the peer's first frame (`companion`: and of silence from the
    /// vehicles before giving up).
    #[arg(long, default_value_t = 30.0)]
    pub wait: f64,
    #[command(flatten)]
    pub output: Output,
}

/// A split-mode process's flight and pace, every flag checked.
pub struct Session {
    /// The flight, its tlog from `--tlog`.
    pub flight: Flight,
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// How long to wait for the peer.
    pub wait: Duration,
    /// Simulated time after which the process stops, µs.
    pub limit_us: u64,
}

impl SplitArgs {
    /// The checked session of a process flying `flight`'s flags over `transport` (which
    /// must be UDP), its mission computer from `computer`.
    pub fn session(
        &self,
        flight: &FlightArgs,
        transport: Transport,
        computer: impl FnOnce() -> Result<Computer>,
    ) -> Result<Session> {
        let flight = Flight {
            tlog: self.output.tlog.clone(),
            ..flight.flight(transport, computer)?
        };
        let s = self.speedup;
        if !(s.is_finite() && (0.01..=1000.0).contains(&s)) {
            bail!("--speedup must be between 0.01 and 1000, got {s}");
        }
        let w = self.wait;
        if !(w.is_finite() && w > 0.0 && w <= 3600.0) {
            bail!("--wait must be in (0, 3600] s, got {w}");
        }
        if flight.transport != Transport::Udp {
            bail!("--transport memory is for `run` and `eval`; split mode is UDP only");
        }
        let limit_us = match self.duration {
            None => u64::from(runtime::mission::MAX_STEPS + 5) * 1_000_000,
            Some(d) if d.is_finite() && d > 0.0 && d <= 10_000.0 => (d * 1e6) as u64,
            Some(d) => bail!("--duration must be in (0, 10000] s, got {d}"),
        };
        Ok(Session {
            flight,
            speedup: s,
            wait: Duration::from_secs_f64(w),
            limit_us,
        })
    }
}

/// Resolves `addr` for `flag`, refusing a non-loopback address without `--allow-remote`.
pub fn address(flag: &str, addr: &str, allow_remote: bool) -> Result<SocketAddr> {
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

/// [`address`] for the peer's address (`--connect`, `--companion`): also refused when it
/// names no one peer (port 0, multicast, broadcast: [`firmware_sim::link::not_one_peer`]).
pub fn peer_address(flag: &str, addr: &str, allow_remote: bool) -> Result<SocketAddr> {
    let a = address(flag, addr, allow_remote)?;
    if let Some(why) = firmware_sim::link::not_one_peer(a) {
        bail!("{flag} {addr}: {why}");
    }
    Ok(a)
}

//! The mission computer as firmware-sim's shells use it. [`Companion`] is what a shell
//! needs from a mission computer wherever it runs: bytes in, frames out, counters and the
//! vehicles' STATUSTEXT. [`HostComputer`] is the one in this process: a thin std adapter
//! around the one mission computer, [`mission_computer::MissionComputer`] (no_std, no alloc,
//! the same code the MCU image runs), which only changes the shape of the interface: frames
//! decoded by the shell's own decoder (for the tlog) go in as their bytes, frames come out
//! as one `Vec<u8>` each, and the vehicles' STATUSTEXT lines are kept as strings. The other
//! companion is the emulated MCU of [`crate::pil`]. No mission logic lives here; see the
//! `mission-computer` crate for what the computer does.
//!
//! The one thing it adds is the signing clock: a [`HostComputer`] reads the wall clock
//! (elapsed since it was made) before every receive and poll and hands it to the computer
//! ([`mission_computer::MissionComputer::set_signing_clock`]), so that in lock-step and
//! sped-up runs, whose `now_us` is simulated, its signing timestamps never run ahead of the
//! wall clock (docs/spec.md section 9).

use crate::brain::Brain;
use crate::wire::Frame;
use runtime::mission::MissionState;

pub use mission_computer::{
    setpoint_in_envelope, Briefing, ComputerStats, Config, SetpointFields, ENVELOPE_MARGIN_M,
};

/// A mission computer outside this process failed (the PIL image or its bridge).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("mission computer: {0}")]
pub struct CompanionError(pub String);

/// The mission computer as a shell sees it: in this process ([`HostComputer`]) or on an
/// emulated MCU ([`crate::pil::Pil`]).
pub trait Companion {
    /// A datagram that arrived at `now_us`, and the frames the shell decoded from it.
    fn receive(&mut self, datagram: &[u8], frames: &[Frame], now_us: u64);
    /// Everything due at `now_us`: the frames to send, in order.
    fn poll(&mut self, now_us: u64) -> Result<Vec<Vec<u8>>, CompanionError>;
    /// Counters so far.
    fn stats(&self) -> ComputerStats;
    /// STATUSTEXT lines received from the vehicles, as `"<sysid>: <text>"`.
    fn events(&self) -> Vec<String>;
    /// Called once after the last tick (the PIL image reports and exits).
    fn finish(&mut self) -> Result<(), CompanionError> {
        Ok(())
    }
}

/// The mission computer in this process, with a std face (see the module docs).
pub struct HostComputer<B: Brain> {
    core: mission_computer::MissionComputer<B>,
    events: Vec<String>,
    /// When it was made: the zero of its signing clock (`Config::signing`'s Unix start).
    made: std::time::Instant,
}

impl<B: Brain> HostComputer<B> {
    /// A mission computer briefed with the map, flying `brain`.
    pub fn new(cfg: Config, brief: Briefing, brain: B) -> Self {
        HostComputer {
            core: mission_computer::MissionComputer::new(cfg, brief, brain),
            events: Vec::new(),
            made: std::time::Instant::now(),
        }
    }

    /// The signing clock is the wall clock since this computer was made.
    fn tick_signing_clock(&mut self) {
        let us = self.made.elapsed().as_micros();
        self.core
            .set_signing_clock(u64::try_from(us).unwrap_or(u64::MAX));
    }

    /// Counters so far.
    pub fn stats(&self) -> ComputerStats {
        self.core.stats()
    }

    /// The mission computer's own view of the mission (from telemetry), once it has one.
    pub fn state(&self) -> Option<&MissionState> {
        self.core.state()
    }

    /// Whether it is commanding the safe loiter.
    pub fn loitering(&self) -> bool {
        self.core.loitering()
    }

    /// STATUSTEXT lines received from the vehicles, in order, as `"<sysid>: <text>"`.
    pub fn vehicle_events(&self) -> &[String] {
        &self.events
    }

    /// Handles one frame decoded by the shell at `now_us` (its bytes go to the computer's
    /// own parser, which checks them again).
    pub fn handle(&mut self, f: &Frame, now_us: u64) {
        self.receive(&f.bytes, now_us);
    }

    /// Feeds raw bytes received at `now_us` (any chunking).
    pub fn receive(&mut self, bytes: &[u8], now_us: u64) {
        self.tick_signing_clock();
        self.core.receive(bytes, now_us);
        while let Some(e) = self.core.pop_event() {
            let text = String::from_utf8_lossy(e.text());
            self.events.push(format!("{}: {text}", e.system_id));
        }
    }

    /// Runs everything due at `now_us` and returns the frames to send, in order.
    pub fn poll(&mut self, now_us: u64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        self.tick_signing_clock();
        self.core.poll(now_us, |f| out.push(f.to_vec()));
        out
    }
}

impl<B: Brain> Companion for HostComputer<B> {
    fn receive(&mut self, datagram: &[u8], _frames: &[Frame], now_us: u64) {
        // The raw bytes, garbage and all, through the computer's own streaming parser: what
        // a companion computer reads from its link (and exactly what the PIL image reads
        // from its UART), not the shell's per-datagram decoding.
        HostComputer::receive(self, datagram, now_us);
    }
    fn poll(&mut self, now_us: u64) -> Result<Vec<Vec<u8>>, CompanionError> {
        Ok(HostComputer::poll(self, now_us))
    }
    fn stats(&self) -> ComputerStats {
        HostComputer::stats(self)
    }
    fn events(&self) -> Vec<String> {
        self.vehicle_events().to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{self, decode_datagram, encode, header, local_position, Frame};
    use mavlink::dialects::common::MavMessage;
    use proptest::prelude::*;
    use runtime::Action;
    use runtime::{ThreatMap, Vec2};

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
        // Under `paper`: an envelope adds its start-up limit reads (tested in
        // mission-computer's envelope tests) to the first poll.
        let cfg = Config {
            airframe: runtime::Airframe::Paper,
            ..Config::default()
        };
        let mut mc = HostComputer::new(cfg, brief(), |_: &_| Action([0.0; 4]));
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
        let mut mc = HostComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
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
        let mut mc = HostComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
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
        let mut mc = HostComputer::new(Config::default(), brief(), |_: &_| Action([0.0; 4]));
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
            let mut mc = HostComputer::new(Config::default(), brief(), move |_: &_| {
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

//! Simulated fixed-wing vehicles: an airframe with its own, imperfect dynamics, the
//! autopilot that flies it (a PX4 or an ArduPlane, docs/autopilots.md), and its MAVLink
//! face (telemetry, setpoints, commands, ground-station answers). Sans-IO like the mission
//! computer: frames and time in, frames out.
//!
//! - `airframe`: the physical state and its dynamics (the paper-era vehicle's carrot
//!   tracking, turn-rate and speed lags; the fixed-wing vehicle's bank-limited coordinated
//!   turns, `Steer::Bank`; wind; the L1 laws), integrated every [`PHYSICS_DT_S`];
//! - `response`: how the kinematic fixed-wing answers a bank and airspeed demand (roll mode,
//!   turn, lift and airspeed lags), identified on JSBSim's A-4 under the same loops;
//! - [`fdm`]: which flight-dynamics model flies that state (`--fdm`): the kinematic
//!   airframe, or JSBSim in a co-simulation child with the autopilot's inner loops of
//!   `control` over it; `tracking`: how the flight followed the demands;
//! - `autopilot`: the interface every simulated autopilot implements (`FlightStack`);
//! - `px4`, `arduplane`: one file per autopilot, how that autopilot's vehicle takes or
//!   drops setpoints, answers flight commands, falls back, reports its modes, and names
//!   its parameters; `stack_of` is the one place that picks one, for every autopilot of
//!   mission-computer's registry (`mission_computer::Autopilot::ALL`);
//! - [`params`]: the parameter values and the protocol's lookup and range checks;
//! - `ground_station`: answers to what a ground station asks ([`Vehicle::request`]);
//! - `streams`: what it streams to a ground station and how often (its autopilot's table,
//!   changed by SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM);
//! - `telemetry`: frames on each channel with its own sequence numbers, HEARTBEAT,
//!   LOCAL_POSITION_NED, STATUSTEXT and the streamed reports.
//!
//! This file is the [`Vehicle`]: its state, and the order of what happens to it (a frame
//! handled, a physics interval advanced). It holds no autopilot's logic.

mod airframe;
mod arduplane;
mod autopilot;
mod control;
pub mod fdm;
#[cfg(test)]
mod fixtures;
mod ground_station;
pub mod params;
mod px4;
mod response;
mod streams;
mod telemetry;
mod tracking;

pub use airframe::{
    Airframe, Attitude, Guided, Steer, Target, CARROT_M, HEADING_GAIN, MAX_AIRSPEED_MPS,
    MAX_TURN_RATE, MIN_AIRSPEED_MPS, PHYSICS_DT_S, SPEED_LAG_S, TURN_LAG_S,
};
pub use ground_station::AUTOPILOT_VERSION_ID;
pub use px4::{FAILSAFE_S, SETPOINT_MARGIN_M, SETPOINT_MAX_SPEED_MPS};
pub use response::FixedWing;
pub use telemetry::{heartbeat, Channel, Outgoing, ENDURANCE_S};
pub use tracking::{Sample, Tracking};

use crate::wire::{self, Frame, COMPANION_COMPID, COMPANION_SYSID};
use autopilot::{Command, Craft, FlightStack, Verdict};
use mavlink::dialects::common::{MavCmd, MavMessage, MavResult};
use mavlink::Message;
use mission_computer::{Autopilot, Home};
use params::Params;
use runtime::Vec2;
use streams::Streams;
use telemetry::Sequences;

/// The simulated autopilot of `autopilot`, in its start state: the one place that maps an
/// autopilot to its file. Every autopilot of mission-computer's registry
/// (`Autopilot::ALL`, its identity and mode numbers) has one, so a new autopilot adds its
/// file, its `mod` line and one arm here (the `match` fails to compile without it).
pub(crate) fn stack_of(autopilot: Autopilot) -> Box<dyn FlightStack> {
    match autopilot {
        Autopilot::Px4 => Box::<px4::Px4>::default(),
        Autopilot::ArduPlane => Box::<arduplane::ArduPlane>::default(),
    }
}

/// One simulated vehicle: airframe, autopilot state and MAVLink endpoint.
#[derive(Clone, Debug)]
pub struct Vehicle {
    /// System id (1 recon, 2 jammer).
    pub sysid: u8,
    /// The true state.
    pub air: Airframe,
    /// When the last valid setpoint was accepted (until then: when the vehicle was made), µs.
    last_valid_us: u64,
    /// The next sequence number of each channel.
    seq: Sequences,
    /// The parameters it flies with (settable with PARAM_SET).
    pub params: Params,
    /// Ground-station requests answered.
    pub answered: u64,
    /// Setpoints (PX4) or repositions (ArduPlane) accepted.
    pub accepted: u64,
    /// Frames refused (wrong source, wrong target, wrong frame or mask, bad values).
    pub rejected: u64,
    /// Setpoints from the mission computer its autopilot does not act on (ArduPlane:
    /// horizontal SET_POSITION_TARGET_*), dropped as the real one drops them.
    pub ignored: u64,
    /// Who flies it.
    pub autopilot: Autopilot,
    /// The map origin's latitude/longitude (for commands that carry them).
    pub home: Home,
    /// `HEARTBEAT.custom_mode` of the mode it flies in.
    pub mode: u32,
    /// Its autopilot's logic and state (setpoint, hold or guided point, failsafe).
    stack: Box<dyn FlightStack>,
    /// What it streams unasked and how often (its autopilot's defaults until asked).
    streams: Streams,
    /// The wind of the last physics interval (for reports sent on request).
    pub(crate) wind: Vec2,
    /// The load factor of its true state after every physics step (the judge's
    /// `crate::judge::LoadFactor` summarises it).
    pub load_factors: Vec<f32>,
    /// How its flight followed its autopilot's demands so far.
    pub tracking: Tracking,
}

impl Vehicle {
    /// A vehicle at `air` flown by the default autopilot (PX4, in Position mode: it flies
    /// straight until OFFBOARD).
    pub fn new(sysid: u8, air: Airframe, now_us: u64) -> Vehicle {
        Vehicle::flown_by(sysid, air, now_us, Autopilot::default(), Home::default())
    }

    /// A vehicle at `air` flown by `autopilot`, in the mode that autopilot holds course
    /// in (PX4 Position, ArduPlane CRUISE) until the mission computer takes it over.
    pub fn flown_by(
        sysid: u8,
        air: Airframe,
        now_us: u64,
        autopilot: Autopilot,
        home: Home,
    ) -> Vehicle {
        let stack = stack_of(autopilot);
        Vehicle {
            sysid,
            air,
            last_valid_us: now_us,
            seq: Sequences::default(),
            params: Params::named(stack.params()),
            answered: 0,
            accepted: 0,
            rejected: 0,
            ignored: 0,
            autopilot,
            home,
            mode: stack.start_mode(),
            streams: Streams::new(stack.streams()),
            wind: Vec2::new(0.0, 0.0),
            stack,
            load_factors: Vec::new(),
            tracking: Tracking::default(),
        }
    }

    /// The guided (or loiter) point, if its autopilot flies to one (ArduPlane).
    pub fn guided(&self) -> Option<Guided> {
        self.stack.guided()
    }

    /// Whether the vehicle is holding heading and speed for lack of setpoints.
    pub fn in_failsafe(&self) -> bool {
        self.stack.in_failsafe()
    }

    /// The setpoint being tracked, if any.
    pub fn target(&self) -> Option<Target> {
        self.stack.target()
    }

    /// What the autopilot's answers act on, at `now_us`, beside the autopilot itself.
    fn craft(&mut self, now_us: u64) -> (&mut dyn FlightStack, Craft<'_>) {
        let craft = Craft {
            mode: &mut self.mode,
            params: &mut self.params,
            accepted: &mut self.accepted,
            pos: self.air.pos,
            home: self.home,
            setpoint_age_s: now_us.saturating_sub(self.last_valid_us) as f32 * 1e-6,
        };
        (self.stack.as_mut(), craft)
    }

    /// Handles one received frame. Returns whether it was an accepted setpoint.
    pub fn handle(&mut self, f: &Frame, now_us: u64) -> bool {
        let from_companion = wire::source(&f.header) == Some((COMPANION_SYSID, COMPANION_COMPID));
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = &f.msg else {
            // Heartbeats and anything else addressed to nobody in particular: no effect.
            if !from_companion {
                self.rejected += u64::from(f.msg.target_system_id() == Some(self.sysid));
            }
            return false;
        };
        if d.target_system != self.sysid {
            return false; // for the other vehicle: not ours to count
        }
        match self.stack.setpoint(d, from_companion) {
            Verdict::Accepted => {
                self.last_valid_us = now_us;
                self.accepted += 1;
                true
            }
            Verdict::Rejected => {
                self.rejected += 1;
                false
            }
            Verdict::Ignored => {
                self.ignored += 1;
                false
            }
        }
    }

    /// A flight command from the mission computer on the mission link, as the vehicle's
    /// autopilot answers it at `now_us`.
    fn fly_command(&mut self, c: &Command, now_us: u64) -> MavResult {
        // Airborne and armed: arming is accepted by every autopilot.
        if c.id == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM && c.params[0] == 1.0 {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        let (stack, craft) = self.craft(now_us);
        stack.command(c, craft)
    }

    /// Integrates physics from `from_us` to `to_us` and returns what the autopilot says
    /// about it (a failsafe entered or left): first its stream check at `to_us`, then
    /// every physics step flown as the autopilot steers in its mode.
    pub fn advance(&mut self, from_us: u64, to_us: u64, wind: Vec2) -> Vec<Outgoing> {
        let said = self.watch(to_us);
        let p = self.params;
        self.wind = wind;
        for _ in 0..physics_steps(from_us, to_us) {
            let steer = self.steer(wind);
            let (rate, speed) = self.air.demand(steer, &p);
            self.air.steer(steer, wind, PHYSICS_DT_S, &p);
            self.load_factors.push(self.air.load_factor());
            let a = &self.air;
            self.tracking.record(
                Sample {
                    load_factor: a.load_factor(),
                    altitude_error_m: 0.0,
                    rate_demand: rate,
                    rate: a.turn_rate,
                    speed_demand: speed,
                    speed: a.airspeed_mps,
                    saturated: match steer {
                        Steer::Bank { .. } => fdm::bank_demand(steer, rate, a.airspeed_mps).1,
                        Steer::Track(_) | Steer::Fly { .. } => rate.abs() >= p.max_turn_rate,
                    },
                },
                PHYSICS_DT_S,
            );
        }
        said
    }

    /// The autopilot's stream check at `to_us` (a failsafe entered or left), as frames.
    pub fn watch(&mut self, to_us: u64) -> Vec<Outgoing> {
        let (stack, craft) = self.craft(to_us);
        let said = stack.watch(craft);
        said.iter().map(|m| self.frame(m)).collect()
    }

    /// What the autopilot asks of the airframe for the next physics step, in its mode.
    pub fn steer(&self, wind: Vec2) -> Steer {
        self.stack.steer(self.mode, &self.air, wind, &self.params)
    }
}

/// Physics steps of [`PHYSICS_DT_S`] from `from_us` to `to_us`.
pub fn physics_steps(from_us: u64, to_us: u64) -> u32 {
    ((to_us.saturating_sub(from_us)) as f32 * 1e-6 / PHYSICS_DT_S).round() as u32
}

#[cfg(test)]
mod tests {
    use super::fixtures::{frame_from, level, offboard, sp_to};
    use super::*;

    #[test]
    fn each_autopilot_starts_in_its_own_mode_under_its_own_names() {
        for &a in Autopilot::ALL {
            let v = Vehicle::flown_by(1, level(0.0, 125.0), 0, a, Home::default());
            let stack = stack_of(a);
            assert_eq!(v.mode, stack.start_mode(), "{a:?}");
            assert_eq!(v.params, Params::named(stack.params()), "{a:?}");
            assert!(!v.params.table().is_empty());
            assert_eq!(
                (v.target(), v.guided(), v.in_failsafe()),
                (None, None, false)
            );
        }
        // One MAVLink id and one parameter table per autopilot of the registry.
        let ids: std::collections::BTreeSet<_> = Autopilot::ALL
            .iter()
            .map(|a| a.profile().mav_autopilot)
            .collect();
        let tables: std::collections::BTreeSet<_> = Autopilot::ALL
            .iter()
            .map(|a| stack_of(*a).params()[0].name)
            .collect();
        let n = Autopilot::ALL.len();
        assert_eq!((ids.len(), tables.len()), (n, n));
        assert!(Autopilot::ALL.contains(&Autopilot::default()));
    }

    #[test]
    fn the_verdict_on_a_setpoint_is_counted_where_it_belongs() {
        let mut p = Vehicle::new(1, level(0.0, 125.0), 0);
        let mut a = Vehicle::flown_by(
            1,
            level(0.0, 125.0),
            0,
            Autopilot::ArduPlane,
            Home::default(),
        );
        for v in [&mut p, &mut a] {
            v.handle(&frame_from(1, 191, sp_to(1)), 7);
            v.handle(&frame_from(255, 190, sp_to(1)), 8);
        }
        let counts = |v: &Vehicle| (v.accepted, v.rejected, v.ignored, v.last_valid_us);
        assert_eq!(counts(&p), (1, 1, 0, 7), "PX4 takes the mission computer's");
        assert_eq!(counts(&a), (0, 1, 1, 0), "ArduPlane drops it");
    }

    #[test]
    fn a_clone_flies_on_by_itself() {
        let mut v = Vehicle::new(1, level(0.0, 125.0), 0);
        offboard(&mut v, 0);
        let mut twin = v.clone();
        assert_eq!(twin.target(), v.target(), "the autopilot's state is copied");
        assert_eq!(twin.advance(0, 4_000_000, Vec2::new(0.0, 0.0)).len(), 1);
        assert!(twin.in_failsafe() && !v.in_failsafe());
        assert_ne!(twin.mode, v.mode);
    }
}

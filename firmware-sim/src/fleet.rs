//! The vehicles' side: two simulated fixed-wing vehicles, the environment (wind, sensor
//! noise), their clocks and their end of the link, with the [`Judge`] scoring them. Sans-IO:
//! [`Fleet::handle`] takes received frames, [`Fleet::poll`] advances physics to `now` and
//! returns the frames the vehicles send (the judge's events among them). The mission
//! computer is not here; it sees only what the vehicles send.
//!
//! With [`Fleet::with_fdm`] and `Fdm::Jsbsim` both vehicles fly in one JSBSim child,
//! stepped together (one round trip per physics step); without it, each vehicle's
//! kinematic airframe flies itself ([`Vehicle::advance`]).
//!
//! With [`Fleet::with_signing`] the vehicles sign everything they send and refuse, before
//! any vehicle sees it, every received frame that is unsigned, badly signed, replayed or
//! stale ([`crate::signing::CrateSigning`], the `mavlink` crate's implementation), counted
//! in [`Fleet::signing_stats`].
//!
//! # Ground stations
//!
//! Ground-station requests ([`Vehicle::request`]: parameters, AUTOPILOT_VERSION, commands,
//! the empty mission) are answered on the channel they came in on. On the mission link
//! ([`Fleet::handle`]: in split mode, from the paired address only) the answers go out with
//! the next [`Fleet::poll`]. On the ground-station mirror ([`Fleet::handle_gcs`]) they are
//! returned at once, and nothing else from it is obeyed: setpoints and every other message
//! addressed to a vehicle are counted ([`Fleet::gcs_ignored`]) and dropped.

use crate::judge::Judge;
use crate::signing::{CrateSigning, SecretKey, SigningStats};
use crate::vehicle::fdm::{Fdm, FdmError, Jsbsim};
use crate::vehicle::{physics_steps, Airframe, Channel, Outgoing, Vehicle, PHYSICS_DT_S};
use crate::wire::Frame;
use mavlink::Message;
use mission_computer::Profile;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::mission::{MissionState, Outcome};
use runtime::Vec2;
use world::metrics::EpisodeStats;

/// Environment options of the simulated vehicles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Environment {
    /// Constant wind speed, m/s (direction drawn from the seed).
    pub wind_mps: f32,
    /// Standard deviation of the reported position noise, m (east and north independently).
    pub noise_m: f32,
    /// Seed of the wind direction and noise.
    pub seed: u64,
    /// Telemetry period (20 Hz).
    pub telemetry_us: u64,
    /// Decision period of the judge (1 s).
    pub decision_us: u64,
    /// Which autopilot flies each vehicle, and where the map origin is on the earth.
    pub profile: Profile,
    /// How the vehicles fly: `paper` the paper-era vehicles, an envelope the fixed-wing
    /// ones (`crate::vehicle::Airframe::envelope`).
    pub airframe: runtime::Airframe,
}

impl Default for Environment {
    fn default() -> Self {
        Environment {
            wind_mps: 0.0,
            noise_m: 0.0,
            seed: 0,
            telemetry_us: 50_000,
            decision_us: 1_000_000,
            profile: Profile::default(),
            airframe: runtime::Airframe::Paper,
        }
    }
}

/// The two vehicles, their environment and the judge.
pub struct Fleet {
    /// Recon (system 1) and jammer (system 2).
    pub vehicles: [Vehicle; 2],
    judge: Judge,
    env: Environment,
    wind: Vec2,
    rng: ChaCha8Rng,
    last_us: u64,
    next_decision_us: u64,
    next_telemetry_us: u64,
    next_heartbeat_us: u64,
    failsafe_events: u64,
    signing: Option<CrateSigning>,
    outbox: Vec<Outgoing>,
    gcs_ignored: u64,
    jsbsim: Option<Jsbsim>,
    fdm_failure: Option<FdmError>,
}

impl Fleet {
    /// Vehicles at the start of `start` (positions, headings, speeds) at time 0, judged as
    /// episode `seed`.
    pub fn new(start: &MissionState, seed: u64, env: Environment) -> Fleet {
        let mut rng = ChaCha8Rng::seed_from_u64(env.seed ^ 0x05ee_d0ff_1e1d);
        let dir: f32 = rng.gen_range(-std::f32::consts::PI..std::f32::consts::PI);
        let wind = Vec2::from_heading(dir) * env.wind_mps;
        let air = |u: &runtime::Uav| Airframe::level(u, env.airframe.envelope().copied());
        Fleet {
            vehicles: [
                Vehicle::flown_by(
                    crate::wire::RECON_SYSID,
                    air(&start.recon),
                    0,
                    env.profile.autopilots[0],
                    env.profile.home,
                ),
                Vehicle::flown_by(
                    crate::wire::JAMMER_SYSID,
                    air(&start.jammer),
                    0,
                    env.profile.autopilots[1],
                    env.profile.home,
                ),
            ],
            judge: Judge::new(start, seed),
            env,
            wind,
            rng,
            last_us: 0,
            next_decision_us: env.decision_us,
            next_telemetry_us: 0,
            next_heartbeat_us: 0,
            failsafe_events: 0,
            signing: None,
            outbox: Vec::new(),
            gcs_ignored: 0,
            jsbsim: None,
            fdm_failure: None,
        }
    }

    /// The same vehicles flown by `fdm`: under `Fdm::Jsbsim` a JSBSim child is started with
    /// both aircraft trimmed at their start states in this fleet's wind (their airframes
    /// then hold the trimmed states).
    pub fn with_fdm(mut self, fdm: Fdm) -> Result<Fleet, FdmError> {
        if fdm == Fdm::Jsbsim {
            let [r, j] = &mut self.vehicles;
            let sim = Jsbsim::open([&r.air, &j.air], self.wind)?;
            sim.write([&mut r.air, &mut j.air], self.wind);
            self.jsbsim = Some(sim);
        }
        Ok(self)
    }

    /// The flight-dynamics model's failure, if it stopped during the flight (the vehicles
    /// then stand still and the run must end with this error).
    pub fn fdm_failure(&mut self) -> Option<FdmError> {
        self.fdm_failure.take()
    }

    /// The same vehicles on a signed link: they sign what they send as link
    /// [`mission_computer::protocol::VEHICLES_LINK_ID`] and verify what they receive.
    pub fn with_signing(mut self, key: Option<SecretKey>) -> Fleet {
        self.signing =
            key.map(|k| CrateSigning::new(k, mission_computer::protocol::VEHICLES_LINK_ID));
        self
    }

    /// Frames the vehicles' link refused by signature, by kind (zero when unsigned).
    pub fn signing_stats(&self) -> SigningStats {
        self.signing
            .as_ref()
            .map(CrateSigning::stats)
            .unwrap_or_default()
    }

    /// The judge's statistics so far (trainer definitions).
    pub fn stats(&self) -> &EpisodeStats {
        self.judge.stats()
    }

    /// The judge's mission state (true positions at the last decision).
    pub fn judge(&self) -> &MissionState {
        self.judge.state()
    }

    /// How the mission ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.judge.outcome()
    }

    /// The wind, m/s (east, north).
    pub fn wind(&self) -> Vec2 {
        self.wind
    }

    /// Times a vehicle entered its no-setpoint failsafe.
    pub fn failsafe_events(&self) -> u64 {
        self.failsafe_events
    }

    /// Frames refused by the vehicles.
    pub fn rejected(&self) -> u64 {
        self.vehicles.iter().map(|v| v.rejected).sum()
    }

    /// Setpoints from the mission computer the vehicles' autopilots do not act on.
    pub fn ignored(&self) -> u64 {
        self.vehicles.iter().map(|v| v.ignored).sum()
    }

    /// Delivers a received frame to both vehicles (each keeps what is addressed to it);
    /// `false` when the link refused it (signing on and the signature not accepted).
    pub fn handle(&mut self, f: &Frame, now_us: u64) -> bool {
        if let Some(s) = &mut self.signing {
            if s.verify(&f.bytes).is_err() {
                return false;
            }
        }
        for v in &mut self.vehicles {
            match v.request_at(f, Channel::Link, now_us) {
                Some(answers) => self.outbox.extend(answers),
                None => {
                    v.handle(f, now_us);
                }
            }
        }
        true
    }

    /// A frame from the ground-station mirror: the vehicles' answers to it (signed when the
    /// link is), to be sent back to the ground station. Only requests are answered; nothing
    /// from the mirror reaches the setpoint path. A frame addressed to a vehicle that is not
    /// a request is counted in [`Fleet::gcs_ignored`]; with signing on, a frame the
    /// vehicles' link refuses is counted there (by kind) and not answered.
    pub fn handle_gcs(&mut self, f: &Frame) -> Vec<Outgoing> {
        if let Some(s) = &mut self.signing {
            if s.verify(&f.bytes).is_err() {
                return Vec::new();
            }
        }
        let mut out = Vec::new();
        let mut answered = false;
        for v in &mut self.vehicles {
            if let Some(answers) = v.request(f, Channel::Gcs) {
                out.extend(answers);
                answered = true;
            }
        }
        let to_us = f
            .msg
            .target_system_id()
            .is_some_and(|t| t == 0 || self.vehicles.iter().any(|v| v.sysid == t));
        self.gcs_ignored += u64::from(!answered && to_us);
        if let Some(s) = &self.signing {
            out = out.iter().map(|f| s.sign(f)).collect();
        }
        out
    }

    /// Frames from the ground-station mirror addressed to a vehicle that were not requests
    /// (setpoints, mode changes, ...): ignored.
    pub fn gcs_ignored(&self) -> u64 {
        self.gcs_ignored
    }

    /// Ground-station requests the vehicles answered (either channel).
    pub fn answered(&self) -> u64 {
        self.vehicles.iter().map(|v| v.answered).sum()
    }

    /// Flies both vehicles from `from_us` to `to_us` in the JSBSim child, one round trip
    /// per physics step, each as its autopilot steers.
    fn co_simulate(&mut self, from_us: u64, to_us: u64) {
        let (Some(sim), None) = (&mut self.jsbsim, &self.fdm_failure) else {
            return;
        };
        for _ in 0..physics_steps(from_us, to_us) {
            let [r, j] = &mut self.vehicles;
            let steers = [r.steer(self.wind), j.steer(self.wind)];
            let (pr, pj) = (r.params, j.params);
            let flown = sim.step(
                [&mut r.air, &mut j.air],
                [(steers[0], &pr), (steers[1], &pj)],
                self.wind,
                PHYSICS_DT_S,
            );
            match flown {
                Ok([a, b]) => {
                    r.tracking.record(a, PHYSICS_DT_S);
                    j.tracking.record(b, PHYSICS_DT_S);
                }
                Err(e) => {
                    self.fdm_failure = Some(e);
                    return;
                }
            }
        }
    }

    fn gauss(&mut self) -> f32 {
        // Box-Muller from the seeded stream.
        let u1: f32 = self.rng.gen_range(f32::EPSILON..1.0);
        let u2: f32 = self.rng.gen_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
    }

    /// Advances to `now_us` (a multiple of the telemetry period in lock-step) and returns the
    /// frames the vehicles send: failsafe notices, the judge's events at a decision,
    /// telemetry, heartbeats. Does nothing once the mission has ended.
    pub fn poll(&mut self, now_us: u64) -> Vec<Outgoing> {
        if self.outcome().is_some() {
            return Vec::new();
        }
        // Answers to requests that came in on the mission link (none in lock-step: the
        // mission computer asks nothing).
        let mut out = std::mem::take(&mut self.outbox);
        let from = self.last_us;
        if self.jsbsim.is_some() {
            let was = self.vehicles.each_ref().map(Vehicle::in_failsafe);
            for v in &mut self.vehicles {
                out.extend(v.watch(now_us));
            }
            self.co_simulate(from, now_us);
            for (v, was) in self.vehicles.iter().zip(was) {
                self.failsafe_events += u64::from(!was && v.in_failsafe());
            }
        } else {
            for v in &mut self.vehicles {
                let was = v.in_failsafe();
                out.extend(v.advance(from, now_us, self.wind));
                self.failsafe_events += u64::from(!was && v.in_failsafe());
            }
        }
        self.last_us = now_us;
        if now_us >= self.next_decision_us {
            self.judge.decide(&mut self.vehicles, self.wind, &mut out);
            self.next_decision_us += self.env.decision_us;
        }
        if now_us >= self.next_telemetry_us {
            for slot in 0..2 {
                let noise = if self.env.noise_m > 0.0 {
                    Vec2::new(self.gauss(), self.gauss()) * self.env.noise_m
                } else {
                    Vec2::new(0.0, 0.0)
                };
                let wind = self.wind;
                out.push(self.vehicles[slot].telemetry(now_us, wind, noise));
            }
            self.next_telemetry_us += self.env.telemetry_us;
        }
        if now_us >= self.next_heartbeat_us {
            for v in &mut self.vehicles {
                out.push(v.heartbeat());
            }
            self.next_heartbeat_us += 1_000_000;
        }
        if let Some(s) = &self.signing {
            out = out.iter().map(|f| s.sign(f)).collect();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{self, decode_datagram, encode, header, SetpointFields};
    use mavlink::dialects::common::{MavMessage, PARAM_REQUEST_LIST_DATA};

    fn fleet() -> Fleet {
        let s = world::scenario::Scenario::resolve("paper-3").unwrap();
        Fleet::new(&s.episode(0).unwrap().state, 0, Environment::default())
    }

    fn from(sys: u8, comp: u8, msg: &MavMessage) -> Frame {
        decode_datagram(&encode(header(sys, comp, 0), msg))
            .frames
            .remove(0)
    }

    fn list(target_system: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system,
            target_component: 0,
        })
    }

    #[test]
    fn the_mirror_is_answered_and_never_obeyed() {
        let mut w = fleet();
        // A broadcast list: both vehicles answer, four parameters each.
        let got = w.handle_gcs(&from(255, 190, &list(0)));
        assert_eq!(got.len(), 8);
        // Setpoints, even with the mission computer's ids: ignored, counted, not flown.
        let sp = wire::setpoint(SetpointFields {
            time_boot_ms: 0,
            target_system: 1,
            pos_ned_m: [0.0, 0.0, -5000.0],
            vel_ned_mps: [-200.0, 0.0, 0.0],
        });
        for (s, c) in [(255, 190), (1, 191)] {
            assert!(w.handle_gcs(&from(s, c, &sp)).is_empty());
        }
        assert_eq!(w.gcs_ignored(), 2);
        assert!(w
            .vehicles
            .iter()
            .all(|v| v.target().is_none() && v.accepted == 0));
        // A heartbeat is addressed to nobody: not counted.
        assert!(w
            .handle_gcs(&from(255, 190, &wire::companion_heartbeat()))
            .is_empty());
        assert_eq!((w.gcs_ignored(), w.answered()), (2, 2));
    }

    #[test]
    fn requests_on_the_mission_link_are_answered_with_the_next_poll() {
        let mut w = fleet();
        let quiet = fleet().poll(0).len();
        assert!(w.handle(&from(1, 191, &list(2)), 0));
        let out = w.poll(0);
        assert_eq!(
            out.len(),
            quiet + 4,
            "the jammer's four parameters, then the rest"
        );
        let first = decode_datagram(&out[0]).frames.remove(0);
        assert!(matches!(first.msg, MavMessage::PARAM_VALUE(_)));
        assert_eq!(wire::source(&first.header), Some((2, 1)));
        let again = w.poll(50_000);
        assert!(again.iter().all(|o| decode_datagram(o)
            .frames
            .iter()
            .all(|f| !matches!(f.msg, MavMessage::PARAM_VALUE(_)))));
    }
}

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
//! in [`Fleet::signing_stats`]. The mission link and the ground-station mirror keep their
//! streams apart (one verifier each): nothing arriving on the mirror, not even a replayed
//! frame with the mission computer's ids, can raise a replay floor of the mission link.
//!
//! # Ground stations
//!
//! Ground-station requests ([`Vehicle::request`]: parameters, AUTOPILOT_VERSION, commands,
//! the empty mission) are answered on the channel they came in on. On the mission link
//! ([`Fleet::handle`]: in split mode, from the paired address only) the answers go out with
//! the next [`Fleet::poll`]. On the ground-station mirror ([`Fleet::handle_gcs`]) they are
//! returned at once, and nothing else from it is obeyed: setpoints and every other message
//! addressed to a vehicle are counted ([`Fleet::gcs_ignored`]) and dropped.

use crate::judge::{Judge, LoadFactor};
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
            airframe: runtime::Airframe::default(),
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
    /// The ground-station mirror's verifier (its streams apart from the mission link's).
    gcs_signing: Option<CrateSigning>,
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
            gcs_signing: None,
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
        let end = |k| CrateSigning::new(k, mission_computer::protocol::VEHICLES_LINK_ID);
        self.signing = key.map(end);
        self.gcs_signing = key.map(end);
        self
    }

    /// Frames the vehicles refused by signature, by kind, on the mission link and the
    /// ground-station mirror together (zero when unsigned).
    pub fn signing_stats(&self) -> SigningStats {
        let of = |s: &Option<CrateSigning>| s.as_ref().map(CrateSigning::stats).unwrap_or_default();
        let mut both = of(&self.signing);
        both += of(&self.gcs_signing);
        both
    }

    /// Whether `f` would pass the mission link's signature check now, nothing recorded
    /// (always when unsigned): for a sender not paired yet (split mode).
    pub fn acceptable(&self, f: &Frame) -> bool {
        self.signing.as_ref().is_none_or(|s| s.acceptable(&f.bytes))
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

    /// The load factor each vehicle (recon, jammer) pulled so far, judged against the
    /// flight's envelope (`fixed-wing`'s under `paper`).
    pub fn load_factors(&self) -> [LoadFactor; 2] {
        let e = self
            .env
            .airframe
            .envelope()
            .copied()
            .unwrap_or(runtime::Envelope::FIXED_WING);
        let limit = 1.0 / e.bank_max_rad.cos();
        let dt = crate::vehicle::PHYSICS_DT_S;
        [0, 1].map(|k| LoadFactor::of(&self.vehicles[k].load_factors, dt, limit))
    }

    /// Sets parameter `name` of vehicle `sysid` to `value` (wire unit) before the flight,
    /// as a ground station's PARAM_SET would; a vehicle it does not name is
    /// [`crate::vehicle::params::ParamError::Unknown`].
    pub fn set_param(
        &mut self,
        sysid: u8,
        name: &str,
        value: f32,
    ) -> Result<(), crate::vehicle::params::ParamError> {
        let v = self
            .vehicles
            .iter_mut()
            .find(|v| v.sysid == sysid)
            .ok_or(crate::vehicle::params::ParamError::Unknown)?;
        v.params.set(name, value).map(|_| ())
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
        if let Some(s) = &mut self.gcs_signing {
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
        for v in &mut self.vehicles {
            v.wind = self.wind;
        }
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
                    r.load_factors.push(a.load_factor);
                    j.load_factors.push(b.load_factor);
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
    /// telemetry, heartbeats, the reports their autopilots stream. Does nothing once the mission has ended.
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
        for v in &mut self.vehicles {
            out.extend(v.report(now_us, self.wind));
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

    /// What a ground station's map reads from `out`: each vehicle's GLOBAL_POSITION_INT,
    /// VFR_HUD and EXTENDED_SYS_STATE.
    fn map_of(out: &[Outgoing]) -> Vec<(u8, MavMessage)> {
        out.iter()
            .flat_map(|d| decode_datagram(d).frames)
            .filter(|f| {
                matches!(
                    f.msg,
                    MavMessage::GLOBAL_POSITION_INT(_)
                        | MavMessage::VFR_HUD(_)
                        | MavMessage::EXTENDED_SYS_STATE(_)
                )
            })
            .map(|f| (f.header.system_id as u8, f.msg))
            .collect()
    }

    #[test]
    fn a_ground_station_map_reads_the_true_positions_speeds_and_in_air_for_each_autopilot() {
        use mission_computer::{Autopilot, Home};
        let home = Home::from_deg(47.397742, 8.545594).unwrap(); // PX4 SITL's, Zurich
        for autopilot in [Autopilot::Px4, Autopilot::ArduPlane] {
            let s = world::scenario::Scenario::resolve("paper-3").unwrap();
            let env = Environment {
                wind_mps: 12.0,
                profile: Profile {
                    autopilots: [autopilot; 2],
                    home,
                },
                ..Environment::default()
            };
            let mut w = Fleet::new(&s.episode(0).unwrap().state, 0, env);
            let mut seen = [0usize; 3];
            for k in 0..=60 {
                let out = w.poll(k * 50_000);
                for (sys, m) in map_of(&out) {
                    let v = &w.vehicles[usize::from(sys - 1)];
                    let truth = v.air.pos * 1000.0;
                    let gv = v.air.ground_velocity(w.wind());
                    match m {
                        MavMessage::GLOBAL_POSITION_INT(g) => {
                            let (n, e) = home.to_local(g.lat, g.lon);
                            let err = (Vec2::new(e, n) - truth).norm();
                            assert!(err < 1.0, "{autopilot:?} {sys}: {err} m");
                            let gs = f32::hypot(f32::from(g.vx), f32::from(g.vy)) / 100.0;
                            assert!((gs - gv.norm()).abs() < 1.0, "{gs} {}", gv.norm());
                            assert_eq!(g.relative_alt, 5_000_000);
                            seen[0] += 1;
                        }
                        MavMessage::VFR_HUD(h) => {
                            assert!((h.groundspeed - gv.norm()).abs() < 1.0);
                            assert!((h.airspeed - v.air.airspeed_mps).abs() < 1e-3);
                            seen[1] += 1;
                        }
                        MavMessage::EXTENDED_SYS_STATE(x) => {
                            assert_eq!(
                                x.landed_state,
                                mavlink::dialects::common::MavLandedState::MAV_LANDED_STATE_IN_AIR
                            );
                            seen[2] += 1;
                        }
                        _ => unreachable!(),
                    }
                }
            }
            // 3 s: PX4 5 Hz positions and 4 Hz HUD, ArduPlane 1 Hz each; both vehicles.
            let want = match autopilot {
                Autopilot::Px4 => [2 * 16, 2 * 13, 2 * 4],
                Autopilot::ArduPlane => [2 * 4, 2 * 4, 2 * 4],
            };
            assert_eq!(seen, want, "{autopilot:?}");
        }
    }

    #[test]
    fn the_mirror_is_answered_and_never_obeyed() {
        let mut w = fleet();
        // A broadcast list: both vehicles answer, every parameter of PX4's table each.
        let got = w.handle_gcs(&from(255, 190, &list(0)));
        assert_eq!(got.len(), 2 * usize::from(w.vehicles[0].params.count()));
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
            quiet + usize::from(w.vehicles[1].params.count()),
            "the jammer's parameters, then the rest"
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

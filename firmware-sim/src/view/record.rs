//! The mission as the view shows it ([`MissionRecord`]): the threats of the episode (each
//! one's nominal and suppressed radius), both tracks, which threats the jammer suppresses
//! and whether the recon is exposed at each sample, the vehicles' events (their
//! STATUSTEXT: exposure, suppression, dwell, the mission's end) and the mission
//! computer's decisions (the velocity of its setpoints, or its repositions and speed
//! changes). It is built frame by frame from what the mission computer saw, the same way
//! from a `.tlog` ([`MissionRecord::from_tlog`]) and from a live run
//! ([`MissionRecord::push`]); the threats come from the scenario and seed the run flew
//! (the tlog does not carry them), suppression and exposure from the runtime's own rules
//! applied to the reported positions. It draws nothing and serves nothing.

use crate::tlog::{self, TlogError, EPOCH_US};
use crate::wire::{self, COMPANION_COMPID, COMPANION_SYSID, JAMMER_SYSID, RECON_SYSID};
use mavlink::dialects::common::{MavCmd, MavMessage};
use mission_computer::Home;
use runtime::mission::{MissionState, MAP_KM, RING_KM};
use runtime::threat::ThreatKind;
use runtime::Vec2;
use serde::Serialize;

/// The view keeps one position sample per this interval, µs (5 Hz).
pub const SAMPLE_US: u64 = 200_000;

/// One threat on the map.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ThreatView {
    /// `sam` or `radar`.
    pub kind: &'static str,
    /// Its name in the vehicles' events (`SAM`, `radar 1`, ...).
    pub name: String,
    /// Centre, km (x east, y north).
    pub x: f32,
    /// Centre, km.
    pub y: f32,
    /// Nominal detection radius, km.
    pub radius_km: f32,
    /// Radius while suppressed, km.
    pub suppressed_km: f32,
}

/// Both vehicles at one instant.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Sample {
    /// Mission time, s.
    pub t: f64,
    /// Recon position, km.
    pub recon: [f32; 2],
    /// Jammer position, km.
    pub jammer: [f32; 2],
    /// Bit i set: threat i suppressed by the jammer here.
    pub suppressed: u16,
    /// Whether the recon is inside an effective radius here.
    pub exposed: bool,
}

/// A vehicle's event (its STATUSTEXT).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Event {
    /// Mission time, s.
    pub t: f64,
    /// System id (1 recon, 2 jammer).
    pub sys: u8,
    /// The text.
    pub text: String,
}

/// One decision of the mission computer for one vehicle.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Decision {
    /// Mission time, s.
    pub t: f64,
    /// The vehicle it commands (1 recon, 2 jammer).
    pub sys: u8,
    /// Commanded course, degrees clockwise from north (setpoints).
    pub heading_deg: Option<f32>,
    /// Commanded speed, m/s (setpoints, DO_CHANGE_SPEED).
    pub speed_mps: Option<f32>,
    /// Commanded point, km (DO_REPOSITION).
    pub to: Option<[f32; 2]>,
}

/// The mission as the view shows it (see the module docs).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MissionRecord {
    /// Scenario name.
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// Map side, km.
    pub map_km: f32,
    /// Observation ring radius around the target, km.
    pub ring_km: f32,
    /// The target (the SAM stands on it), km.
    pub target: [f32; 2],
    /// The map origin, degrees (latitude, longitude).
    pub home: [f64; 2],
    /// Threat 0 is the SAM, then the radars.
    pub threats: Vec<ThreatView>,
    /// Both vehicles every [`SAMPLE_US`] (once each has reported).
    pub samples: Vec<Sample>,
    /// The vehicles' events.
    pub events: Vec<Event>,
    /// The mission computer's decisions (a change of command).
    pub decisions: Vec<Decision>,
    /// When the mission ended (its `MISSION END` event), s.
    pub end_s: Option<f64>,
    /// How it ended.
    pub outcome: Option<String>,
    /// The last time seen, s.
    pub last_s: f64,
    #[serde(skip)]
    start: MissionState,
    /// Each vehicle's last reported position and when, µs.
    #[serde(skip)]
    latest: [Option<(Vec2, u64)>; 2],
    #[serde(skip)]
    next_sample_us: u64,
    #[serde(skip)]
    commanded: [Option<(f32, f32)>; 2],
    #[serde(skip)]
    home_e7: Home,
}

/// Degrees clockwise from north of a velocity (east, north).
fn compass(v: Vec2) -> f32 {
    (90.0 - v.heading().to_degrees()).rem_euclid(360.0)
}

impl MissionRecord {
    /// An empty record of episode `seed` of scenario `scenario` starting at `start`, its
    /// map at `home`.
    pub fn new(scenario: &str, seed: u64, start: &MissionState, home: Home) -> MissionRecord {
        let threats = start
            .threats
            .all()
            .iter()
            .enumerate()
            .map(|(i, t)| ThreatView {
                kind: match t.kind {
                    ThreatKind::Sam => "sam",
                    ThreatKind::Radar => "radar",
                },
                name: if i == 0 {
                    "SAM".into()
                } else {
                    format!("radar {i}")
                },
                x: t.centre.x,
                y: t.centre.y,
                radius_km: t.radius_km,
                suppressed_km: t.effective_radius(true),
            })
            .collect();
        MissionRecord {
            scenario: scenario.into(),
            seed,
            map_km: MAP_KM,
            ring_km: RING_KM,
            target: [start.target.x, start.target.y],
            home: [f64::from(home.lat_e7) * 1e-7, f64::from(home.lon_e7) * 1e-7],
            threats,
            samples: Vec::new(),
            events: Vec::new(),
            decisions: Vec::new(),
            end_s: None,
            outcome: None,
            last_s: 0.0,
            start: start.clone(),
            latest: [None, None],
            next_sample_us: 0,
            commanded: [None, None],
            home_e7: home,
        }
    }

    /// The record of a `.tlog` (records stamped from [`EPOCH_US`], as firmware-sim writes).
    pub fn from_tlog(
        bytes: &[u8],
        scenario: &str,
        seed: u64,
        start: &MissionState,
        home: Home,
    ) -> Result<MissionRecord, TlogError> {
        let mut r = MissionRecord::new(scenario, seed, start, home);
        for (unix_us, packet) in tlog::parse(bytes)? {
            r.push(unix_us.saturating_sub(EPOCH_US), packet);
        }
        Ok(r)
    }

    /// Takes one frame the mission computer saw at mission time `t_us` (anything else is
    /// skipped).
    pub fn push(&mut self, t_us: u64, frame: &[u8]) {
        let t = t_us as f64 / 1e6;
        self.last_s = self.last_s.max(t);
        for f in wire::decode_datagram(frame).frames {
            let Some((sys, comp)) = wire::source(&f.header) else {
                continue;
            };
            if (sys, comp) == (COMPANION_SYSID, COMPANION_COMPID) {
                self.decision(t, &f.msg);
                continue;
            }
            let slot = match sys {
                RECON_SYSID => 0,
                JAMMER_SYSID => 1,
                _ => continue,
            };
            match &f.msg {
                MavMessage::LOCAL_POSITION_NED(p) => {
                    self.latest[slot] = Some((Vec2::new(p.y / 1000.0, p.x / 1000.0), t_us));
                    self.sample(t_us);
                }
                MavMessage::STATUSTEXT(s) => {
                    let text = wire::statustext_str(s);
                    if let Some(rest) = text.strip_prefix("MISSION END ") {
                        self.end_s = Some(t);
                        self.outcome = rest.split_whitespace().next().map(str::to_string);
                    }
                    self.events.push(Event { t, sys, text });
                }
                _ => {}
            }
        }
    }

    fn sample(&mut self, t_us: u64) {
        // Both positions of one instant (a tick whose other report was lost waits for the
        // next one).
        let [Some((recon, t0)), Some((jammer, t1))] = self.latest else {
            return;
        };
        if t_us < self.next_sample_us || t0 != t1 {
            return;
        }
        self.next_sample_us = (t_us / SAMPLE_US + 1) * SAMPLE_US;
        let s = self.start.threats.suppression(jammer);
        self.samples.push(Sample {
            t: t_us as f64 / 1e6,
            recon: [recon.x, recon.y],
            jammer: [jammer.x, jammer.y],
            suppressed: s.0,
            exposed: self.start.threats.exposes(recon, s),
        });
    }

    fn decision(&mut self, t: f64, msg: &MavMessage) {
        let (sys, heading, speed, to) = match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                let v = Vec2::new(d.vy, d.vx);
                (d.target_system, Some(compass(v)), Some(v.norm()), None)
            }
            MavMessage::COMMAND_INT(d) if d.command == MavCmd::MAV_CMD_DO_REPOSITION => {
                let (n, e) = self.home_e7.to_local(d.x, d.y);
                (d.target_system, None, None, Some([e / 1000.0, n / 1000.0]))
            }
            MavMessage::COMMAND_LONG(d) if d.command == MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                (d.target_system, None, Some(d.param2), None)
            }
            _ => return,
        };
        let slot = match sys {
            RECON_SYSID => 0,
            JAMMER_SYSID => 1,
            _ => return,
        };
        // A setpoint stream repeats its decision every tick: keep the changes.
        if let (Some(h), Some(s)) = (heading, speed) {
            let same = self.commanded[slot].is_some_and(|(h0, s0)| {
                let turn = (h - h0 + 540.0).rem_euclid(360.0) - 180.0;
                turn.abs() < 0.5 && (s - s0).abs() < 0.5
            });
            if same {
                return;
            }
            self.commanded[slot] = Some((h, s));
        }
        self.decisions.push(Decision {
            t,
            sys,
            heading_deg: heading,
            speed_mps: speed,
            to,
        });
    }

    /// What was added after `from` (counts of samples, events and decisions already
    /// sent): the update a live page is pushed.
    pub fn since(&self, from: Cursor) -> serde_json::Value {
        serde_json::json!({
            "samples": &self.samples[from.samples.min(self.samples.len())..],
            "events": &self.events[from.events.min(self.events.len())..],
            "decisions": &self.decisions[from.decisions.min(self.decisions.len())..],
            "end_s": self.end_s,
            "outcome": self.outcome,
            "last_s": self.last_s,
        })
    }

    /// Where this record is now, for [`MissionRecord::since`].
    pub fn cursor(&self) -> Cursor {
        Cursor {
            samples: self.samples.len(),
            events: self.events.len(),
            decisions: self.decisions.len(),
        }
    }
}

/// How much of a record a page already has.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cursor {
    /// Samples sent.
    pub samples: usize,
    /// Events sent.
    pub events: usize,
    /// Decisions sent.
    pub decisions: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{fly, Attached, Computer, Flight, Model};
    use world::scenario::Scenario;

    fn paper3() -> (Scenario, MissionState) {
        let s = Scenario::resolve("paper-3").unwrap();
        let st = s.episode(0).unwrap().state;
        (s, st)
    }

    #[test]
    fn a_recorded_mission_has_its_threats_tracks_events_decisions_and_end() {
        let (s, start) = paper3();
        let flight = Flight::new(s, Computer::Host(Model::Homing));
        let d = fly(&flight, Attached::default()).unwrap();
        let r = MissionRecord::from_tlog(d.tlog.bytes(), "paper-3", 0, &start, Home::default())
            .unwrap();
        assert_eq!(r.threats.len(), start.threats.all().len());
        assert_eq!(
            (r.threats[0].kind, r.threats[0].name.as_str()),
            ("sam", "SAM")
        );
        assert!(r.threats[1].suppressed_km < r.threats[1].radius_km);
        assert_eq!(r.end_s, Some(d.report.sim_time_s));
        assert_eq!(r.outcome.as_deref(), Some(d.report.outcome.as_str()));
        // 5 Hz samples over the mission, the last where the judge left the vehicles (no
        // noise: the reported position is the true one).
        let n = r.samples.len() as f64;
        assert!((n - d.report.sim_time_s * 5.0).abs() <= 2.0, "{n}");
        assert!(r.samples.windows(2).all(|w| w[1].t > w[0].t));
        assert!(!r.decisions.is_empty() && r.decisions.iter().all(|x| x.heading_deg.is_some()));
        assert!(r.events.iter().any(|e| e.text.starts_with("MISSION END")));
        // An update from a cursor holds only what came after it.
        let mut half = r.clone();
        half.samples.truncate(10);
        let c = half.cursor();
        let u = r.since(c);
        assert_eq!(u["samples"].as_array().unwrap().len(), r.samples.len() - 10);
    }

    #[test]
    fn exposure_and_suppression_follow_the_runtime_rules() {
        let (_, start) = paper3();
        let mut r = MissionRecord::new("paper-3", 0, &start, Home::default());
        let sam = start.threats.sam().centre;
        let radar = start.threats.radars()[0].centre;
        // Recon on the SAM, jammer on radar 1.
        let pos = |sys: u8, p: Vec2| {
            wire::encode(
                wire::header(sys, 1, 0),
                &wire::local_position(0, [p.y * 1000.0, p.x * 1000.0, -5000.0], [0.0; 3]),
            )
        };
        r.push(0, &pos(1, sam));
        assert!(r.samples.is_empty(), "one vehicle only");
        r.push(0, &pos(2, radar));
        assert_eq!(r.samples.len(), 1);
        let s = &r.samples[0];
        assert!(s.exposed);
        assert_eq!(s.suppressed, start.threats.suppression(radar).0);
        assert!(s.suppressed & 0b10 != 0, "radar 1 suppressed");
        r.push(100_000, &pos(2, radar));
        assert_eq!(r.samples.len(), 1, "one sample per 200 ms");
        r.push(200_000, &pos(2, radar));
        assert_eq!(
            r.samples.len(),
            1,
            "the recon has not reported at 200 ms yet"
        );
        r.push(200_000, &pos(1, sam));
        assert_eq!(r.samples.len(), 2);
    }
}

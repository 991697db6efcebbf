//! What the mission-computer test binaries share: a briefing, a brain and telemetry.
#![allow(dead_code)]

use mission_computer::frame::encode;
use mission_computer::mavlink::dialects::common::LOCAL_POSITION_NED_DATA;
use mission_computer::Briefing;
use runtime::{Action, Observation, ThreatMap, Vec2};

/// Target at (80, 80) km, SAM radius 20 km, no radars.
pub fn brief() -> Briefing {
    let target = Vec2::new(80.0, 80.0);
    Briefing {
        target,
        threats: ThreatMap::new(target, 20.0).unwrap(),
    }
}

/// A brain that always flies straight on.
pub fn straight(_: &Observation) -> Action {
    Action([0.0; 4])
}

/// `LOCAL_POSITION_NED` from `sys`/`comp` at (east, north) km, 5 km up, flying north-east
/// at 124.5 m/s.
pub fn telemetry(sys: u8, comp: u8, t_ms: u32, east_km: f32, north_km: f32) -> Vec<u8> {
    let d = LOCAL_POSITION_NED_DATA {
        time_boot_ms: t_ms,
        x: north_km * 1000.0,
        y: east_km * 1000.0,
        z: -5000.0,
        vx: 88.0,
        vy: 88.0,
        vz: 0.0,
    };
    encode(sys, comp, 0, &d).raw_bytes().to_vec()
}

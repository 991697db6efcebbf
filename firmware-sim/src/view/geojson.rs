//! A mission as GeoJSON (RFC 7946), for GIS tools (QGIS, geojson.io): one
//! `FeatureCollection` of both tracks (`LineString`), each threat's nominal and suppressed
//! detection circle (`Polygon`, 72 vertices) with its centre (`Point`), the observation
//! ring, and every event and decision at the vehicle's position then (`Point`). Positions
//! go from the map's kilometres to longitude and latitude through the run's home, with the
//! conversion the vehicles use ([`mission_computer::Home::to_global`]). It reads a
//! [`MissionRecord`] and nothing else.

use super::record::MissionRecord;
use mission_computer::Home;
use serde_json::{json, Value};

/// Vertices of a threat's circle.
const CIRCLE_VERTICES: usize = 72;

/// `[longitude, latitude]` of a map point `x` east, `y` north, km.
fn lon_lat(home: Home, x: f32, y: f32) -> [f64; 2] {
    let (lat, lon) = home.to_global(y * 1000.0, x * 1000.0);
    [f64::from(lon) * 1e-7, f64::from(lat) * 1e-7]
}

fn circle(home: Home, x: f32, y: f32, r_km: f32) -> Value {
    let ring: Vec<[f64; 2]> = (0..=CIRCLE_VERTICES)
        .map(|i| {
            let a = i as f32 / CIRCLE_VERTICES as f32 * std::f32::consts::TAU;
            lon_lat(home, x + r_km * a.cos(), y + r_km * a.sin())
        })
        .collect();
    json!({"type": "Polygon", "coordinates": [ring]})
}

fn feature(geometry: Value, properties: Value) -> Value {
    json!({"type": "Feature", "geometry": geometry, "properties": properties})
}

/// The position of vehicle `sys` (1 recon, 2 jammer) at `t`, s: the last sample at or
/// before it (the first one before any).
fn at(r: &MissionRecord, sys: u8, t: f64) -> Option<[f32; 2]> {
    let i = r.samples.partition_point(|s| s.t <= t).saturating_sub(1);
    r.samples
        .get(i)
        .map(|s| if sys == 1 { s.recon } else { s.jammer })
}

/// The GeoJSON of `r` (see the module docs).
pub fn geojson(r: &MissionRecord) -> Value {
    let home = Home::from_deg(r.home[0], r.home[1]).unwrap_or_default();
    let mut features = Vec::new();
    for (sys, name) in [(1u8, "recon"), (2, "jammer")] {
        let line: Vec<[f64; 2]> = r
            .samples
            .iter()
            .map(|s| {
                let p = if sys == 1 { s.recon } else { s.jammer };
                lon_lat(home, p[0], p[1])
            })
            .collect();
        features.push(feature(
            json!({"type": "LineString", "coordinates": line}),
            json!({"kind": "track", "vehicle": name, "sys": sys}),
        ));
    }
    for t in &r.threats {
        let props = |what: &str| {
            json!({"kind": what, "threat": t.kind, "name": t.name,
            "radius_km": t.radius_km, "suppressed_km": t.suppressed_km})
        };
        features.push(feature(
            json!({"type": "Point", "coordinates": lon_lat(home, t.x, t.y)}),
            props("threat"),
        ));
        features.push(feature(
            circle(home, t.x, t.y, t.radius_km),
            props("nominal radius"),
        ));
        features.push(feature(
            circle(home, t.x, t.y, t.suppressed_km),
            props("suppressed radius"),
        ));
    }
    features.push(feature(
        circle(home, r.target[0], r.target[1], r.ring_km),
        json!({"kind": "observation ring", "radius_km": r.ring_km}),
    ));
    for e in &r.events {
        if let Some(p) = at(r, e.sys, e.t) {
            features.push(feature(
                json!({"type": "Point", "coordinates": lon_lat(home, p[0], p[1])}),
                json!({"kind": "event", "t": e.t, "sys": e.sys, "text": e.text}),
            ));
        }
    }
    for d in &r.decisions {
        if let Some(p) = at(r, d.sys, d.t) {
            features.push(feature(
                json!({"type": "Point", "coordinates": lon_lat(home, p[0], p[1])}),
                json!({"kind": "decision", "t": d.t, "sys": d.sys, "heading_deg": d.heading_deg,
                    "speed_mps": d.speed_mps, "to_km": d.to}),
            ));
        }
    }
    json!({"type": "FeatureCollection", "name": format!("{} seed {}", r.scenario, r.seed),
        "features": features})
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire;

    #[test]
    fn tracks_threats_and_events_land_where_the_home_puts_them() {
        let s = world::scenario::Scenario::resolve("paper-3").unwrap();
        let start = s.episode(0).unwrap().state;
        let home = Home::from_deg(47.397742, 8.545594).unwrap();
        let mut r = MissionRecord::new("paper-3", 0, &start, home);
        for (k, sys) in [(0u64, 1u8), (0, 2), (200_000, 1), (200_000, 2)] {
            let km = 10.0 + k as f32 * 1e-5;
            let msg = wire::local_position(0, [km * 1000.0, km * 1000.0, -5000.0], [0.0; 3]);
            r.push(k, &wire::encode(wire::header(sys, 1, 0), &msg));
        }
        let text = wire::statustext(
            mavlink::dialects::common::MavSeverity::MAV_SEVERITY_NOTICE,
            "MISSION END success step 2",
        );
        r.push(300_000, &wire::encode(wire::header(1, 1, 0), &text));
        let g = geojson(&r);
        assert_eq!(g["type"], "FeatureCollection");
        let f = g["features"].as_array().unwrap();
        // 2 tracks, 3 features per threat, the ring, 1 event.
        assert_eq!(f.len(), 2 + 3 * r.threats.len() + 1 + 1);
        let track = f[0]["geometry"]["coordinates"].as_array().unwrap();
        assert_eq!(track.len(), 2);
        let (lat, lon) = home.to_global(10_000.0, 10_000.0);
        assert_eq!(track[0][0].as_f64().unwrap(), f64::from(lon) * 1e-7);
        assert_eq!(track[0][1].as_f64().unwrap(), f64::from(lat) * 1e-7);
        let ring = f[3]["geometry"]["coordinates"][0].as_array().unwrap();
        assert_eq!(ring.len(), CIRCLE_VERTICES + 1);
        assert_eq!(ring[0], ring[CIRCLE_VERTICES], "closed");
        let ev = f.last().unwrap();
        assert_eq!(ev["properties"]["text"], "MISSION END success step 2");
        assert_eq!(ev["geometry"]["coordinates"], track[1]);
    }
}

//! The `fixed-wing` vehicles end to end: both autopilots fly the shipped policy within the
//! envelope's load factor, the mission computer reads each vehicle's limits by name at
//! start-up, and a vehicle set below the envelope's bank (`FW_R_LIM` 20 degrees) is said
//! in STATUSTEXT, marked in the report and flown within its own limit. `paper` reads
//! nothing and reports the paper-era load factors.

mod common;
use common::frames;
use firmware_sim::mavlink::dialects::common::MavMessage;
use firmware_sim::sim::{self, Attached, Computer, Debrief, Flight, Model};
use firmware_sim::wire;
use mission_computer::{Autopilot, Profile};
use runtime::Airframe;
use std::sync::Arc;
use world::scenario::Scenario;

/// The shipped policy over paper-3, flown by `autopilot` with `airframe`.
fn flight(autopilot: Autopilot, airframe: Airframe) -> Flight {
    let blob = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/default.bin"
    ))
    .expect("models/default.bin");
    let mut scenario = Scenario::resolve("paper-3").expect("paper-3");
    scenario.airframe = airframe;
    Flight {
        profile: Profile::both(autopilot),
        ..Flight::new(scenario, Computer::Host(Model::Blob(Arc::from(blob))))
    }
}

fn fly(f: &Flight) -> Debrief {
    sim::fly(f, Attached::default()).expect("run")
}

/// Parameters by (system id, name).
type Named = Vec<(u8, String)>;

/// The names the mission computer asked for with PARAM_REQUEST_READ, and the PARAM_VALUE
/// answers it got.
fn reads_and_answers(tlog: &[u8]) -> (Named, Named) {
    let (mut asked, mut told) = (Vec::new(), Vec::new());
    for f in frames(tlog) {
        match &f.msg {
            MavMessage::PARAM_REQUEST_READ(d) => {
                asked.push((d.target_system, wire::param_name(&d.param_id[..])))
            }
            MavMessage::PARAM_VALUE(d) => {
                told.push((f.header.system_id as u8, wire::param_name(&d.param_id[..])))
            }
            _ => {}
        }
    }
    (asked, told)
}

fn computer_texts(tlog: &[u8]) -> Vec<String> {
    frames(tlog)
        .into_iter()
        .filter(|f| wire::source(&f.header) == Some((1, 191)))
        .filter_map(|f| match &f.msg {
            MavMessage::STATUSTEXT(d) => Some(wire::statustext_str(d)),
            _ => None,
        })
        .collect()
}

#[test]
fn both_autopilots_fly_the_policy_within_the_envelopes_load_factor() {
    for a in [Autopilot::Px4, Autopilot::ArduPlane] {
        let d = fly(&flight(a, Airframe::FIXED_WING));
        let r = &d.report;
        assert_eq!(r.airframe, "fixed-wing");
        for (k, l) in r.load_factor.iter().enumerate() {
            assert!((l.limit - std::f32::consts::SQRT_2).abs() < 1e-5);
            // The target: at most 5 % above the 45-degree bank's 1.414 g.
            assert!(l.max <= 1.05 * l.limit, "{a:?} vehicle {k}: {l:?}");
            assert!(l.p50 >= 1.0 && l.p50 <= l.p95 && l.p95 <= l.max);
        }
        assert_eq!(r.envelope_unfit, [false, false]);
        assert_eq!(r.envelope_shaped, 0);
        // Three limits read by name from each vehicle, each answered once.
        let (asked, told) = reads_and_answers(d.tlog.bytes());
        assert_eq!(asked.len(), 6, "{a:?}: {asked:?}");
        let mut want = asked.clone();
        want.sort();
        let mut got = told.clone();
        got.sort();
        assert_eq!(got, want, "{a:?}");
        assert!(asked
            .iter()
            .all(|(_, n)| a.profile().limit_params.names().contains(&n.as_str())));
    }
}

#[test]
fn paper_reads_nothing_and_reports_the_paper_era_load_factor() {
    let d = fly(&flight(Autopilot::Px4, Airframe::Paper));
    let (asked, told) = reads_and_answers(d.tlog.bytes());
    assert!(asked.is_empty() && told.is_empty());
    assert_eq!(d.report.airframe, "paper");
    // Eq. 1's 45-degree heading jumps: far above any fixed-wing's load factor.
    assert!(
        d.report.load_factor.iter().any(|l| l.max > 5.0),
        "{:?}",
        d.report.load_factor
    );
}

#[test]
fn a_vehicle_with_fw_r_lim_20_degrees_is_reported_and_flown_within_it() {
    let f = Flight {
        params: vec![(1, "FW_R_LIM".into(), 20.0)],
        ..flight(Autopilot::Px4, Airframe::FIXED_WING)
    };
    let d = fly(&f);
    assert_eq!(d.report.envelope_unfit, [true, false]);
    let said = computer_texts(d.tlog.bytes());
    assert!(
        said.iter()
            .any(|t| t == "MC recon limits below envelope: adapted"),
        "{said:?}"
    );
    // The recon's autopilot never banks past 20 degrees: n <= 1 / cos(20 deg) = 1.064.
    let n20 = 1.0 / 20f32.to_radians().cos();
    let recon = d.report.load_factor[0];
    assert!(recon.max <= n20 * (1.0 + 1e-5), "{recon:?}");
    // An ArduPlane's ROLL_LIMIT_DEG is read the same way.
    let f = Flight {
        params: vec![(2, "ROLL_LIMIT_DEG".into(), 30.0)],
        ..flight(Autopilot::ArduPlane, Airframe::FIXED_WING)
    };
    let d = fly(&f);
    assert_eq!(d.report.envelope_unfit, [false, true]);
    assert!(d.report.load_factor[1].max <= 1.0 / 30f32.to_radians().cos() * (1.0 + 1e-5));
    // A value the autopilot refuses is an error naming it.
    let bad = Flight {
        params: vec![(1, "FW_R_LIM".into(), 90.0)],
        ..flight(Autopilot::Px4, Airframe::FIXED_WING)
    };
    let e = sim::fly(&bad, Attached::default()).err().expect("refused");
    assert!(e.to_string().contains("FW_R_LIM"), "{e}");
}

//! `--fdm jsbsim`: a paper-3 mission flown by JSBSim's aircraft behind the same MAVLink
//! boundary (when the Python module is installed; `.ci/run` installs it), the lock-step
//! co-simulation's determinism, and the one-line errors when the module or the
//! interpreter is missing.

mod common;
use common::*;
use firmware_sim::fleet::{Environment, Fleet};
use firmware_sim::sim::{self, Attached, Computer, Flight, Model};
use firmware_sim::vehicle::fdm::{self, Fdm, PYTHON_ENV};
use std::path::PathBuf;
use std::process::Command;
use world::scenario::Scenario;

/// Whether `python3` imports jsbsim; says why the test is skipped when it does not.
fn has_jsbsim_or_say(what: &str) -> bool {
    let there = Command::new("python3")
        .args(["-c", "import jsbsim"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !there {
        eprintln!("python3 cannot import jsbsim (pip install jsbsim==1.3.3): {what} skipped");
    }
    there
}

#[test]
fn paper_3_flies_under_jsbsim_behind_the_same_boundary() {
    if !has_jsbsim_or_say("the paper-3 mission under --fdm jsbsim") {
        return;
    }
    let scenario = Scenario::resolve("paper-3").unwrap();
    let flight = Flight {
        fdm: Fdm::Jsbsim,
        wind_mps: 5.0,
        ..Flight::new(scenario, Computer::Host(Model::Homing))
    };
    let d = sim::fly(&flight, Attached::default()).expect("flies");
    let r = &d.report;
    assert_ne!(r.outcome, "unfinished", "{r:?}");
    assert!(r.setpoints_sent > 100 && r.tlog_records > 1000, "{r:?}");
    assert_eq!(r.packets_rejected, 0);
    let f = r
        .flight
        .as_ref()
        .expect("the flight statistics are reported");
    assert_eq!((f.fdm, f.aircraft), ("jsbsim", fdm::AIRCRAFT));
    for v in &f.vehicles {
        assert_eq!(
            v.steps,
            u64::from(r.steps) * 100,
            "every physics step sampled"
        );
        assert!(v.max_altitude_error_m < 100.0, "{v:?}");
        assert!(
            v.min_airspeed_mps > fdm::MIN_AIRSPEED_MPS - 10.0
                && v.max_airspeed_mps < fdm::MAX_AIRSPEED_MPS + 10.0,
            "{v:?}"
        );
        assert!(v.max_load_factor > 1.0 && v.max_load_factor < 3.0, "{v:?}");
    }
    // The kinematic default reports no flight statistics unless asked.
    let kinematic = Flight {
        fdm: Fdm::Kinematic,
        ..flight.clone()
    };
    assert!(sim::fly(&kinematic, Attached::default())
        .unwrap()
        .report
        .flight
        .is_none());
}

#[test]
fn the_co_simulation_is_deterministic_and_attitude_comes_from_it() {
    if !has_jsbsim_or_say("the co-simulation's determinism") {
        return;
    }
    let ep = Scenario::resolve("paper-3").unwrap().episode(3).unwrap();
    let env = Environment {
        wind_mps: 8.0,
        seed: 3,
        ..Environment::default()
    };
    let fly = || {
        let mut f = Fleet::new(&ep.state, 3, env).with_fdm(Fdm::Jsbsim).unwrap();
        let mut sent = Vec::new();
        for k in 0..=200u64 {
            sent.extend(f.poll(k * 50_000));
        }
        (sent, f.vehicles.each_ref().map(|v| v.air))
    };
    let (a, b) = (fly(), fly());
    assert_eq!(a, b, "the same seed flies the same bits");
    for air in a.1 {
        let att = air.attitude.expect("the FDM's attitude");
        assert_eq!(air.attitude(), att);
        assert!(att.pitch.abs() < 0.3, "{att:?}");
    }
}

/// An interpreter that is Python without its site packages (so without jsbsim).
fn python_without_site() -> PathBuf {
    let p = tmp("python-without-site");
    std::fs::write(&p, "#!/bin/sh\nexec python3 -S \"$@\"\n").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    p
}

fn run_with_python(python: &std::path::Path) -> (bool, String) {
    let o = bin()
        .env(PYTHON_ENV, python)
        .args(["run", "--transport", "memory", "--fdm", "jsbsim"])
        .args(homing())
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_missing_module_or_interpreter_is_a_one_line_error_that_says_what_to_do() {
    let python3 = Command::new("python3").args(["-c", "pass"]).output();
    if !python3.is_ok_and(|o| o.status.success()) {
        eprintln!("no python3: the missing-module error is not exercised");
    } else {
        let (ok, err) = run_with_python(&python_without_site());
        assert!(!ok);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("Python module `jsbsim`") && err.contains("pip install jsbsim"),
            "{err}"
        );
    }
    let (ok, err) = run_with_python(std::path::Path::new("/nonexistent/python3"));
    assert!(!ok);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("cannot start /nonexistent/python3") && err.contains(PYTHON_ENV),
        "{err}"
    );
}

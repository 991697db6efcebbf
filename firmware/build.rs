//! Puts memory.x on the linker path and copies the test vectors (model blob, recorded
//! observations, host-computed actions) into OUT_DIR for `include_bytes!`.
//!
//! The vectors come from `$MCU_FIXTURES` (default `target/fixtures` beside this file),
//! written by `trainer export --fixtures` (tools/mcu-check does all of it). The mission image's
//! policy blob is `$MC_MODEL`, default `../models/default.bin`; its MAVLink 2 signing key is
//! `$MC_SIGNING_KEY` (a key file of 64 hex characters, as `firmware-sim --signing-key`),
//! default none: the image then speaks unsigned MAVLink. Its autopilot profile is
//! `$MC_AUTOPILOT`, for both vehicles: any name `mission_computer::Autopilot::from_name`
//! takes (`px4`, `ardupilot`), unset or empty for the registry's default; the name is passed
//! on to the image (`rustc-env`), which looks it up at compile time, so this script keeps no
//! list of autopilots. The home position is the `mission-computer` default.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    let here = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap());
    fs::copy(here.join("memory.x"), out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=MCU_FIXTURES");
    let fixtures = env::var_os("MCU_FIXTURES")
        .map(PathBuf::from)
        .unwrap_or_else(|| here.join("target/fixtures"));
    for f in ["model.bin", "obs.bin", "expected.bin"] {
        let src = fixtures.join(f);
        println!("cargo:rerun-if-changed={}", src.display());
        if fs::copy(&src, out.join(f)).is_err() {
            // The check image then reports a load error under QEMU; the mission image
            // (src/bin/mission.rs) does not use the fixtures, so its build must not need them.
            println!(
                "cargo:warning={} missing: the check image will fail; run tools/mcu-check (or trainer export --fixtures DIR and set MCU_FIXTURES=DIR)",
                src.display()
            );
            fs::write(out.join(f), []).unwrap();
        }
    }
    // The mission image's policy: $MC_MODEL, else the shipped default blob.
    println!("cargo:rerun-if-env-changed=MC_MODEL");
    let model = env::var_os("MC_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| here.join("../models/default.bin"));
    println!("cargo:rerun-if-changed={}", model.display());
    fs::copy(&model, out.join("mission_model.bin"))
        .unwrap_or_else(|e| panic!("{}: {e}; set MC_MODEL=BLOB", model.display()));
    // The signing key: 32 bytes in OUT_DIR/signing_key.bin, or an empty file for none.
    println!("cargo:rerun-if-env-changed=MC_SIGNING_KEY");
    let key = match env::var_os("MC_SIGNING_KEY").map(PathBuf::from) {
        None => Vec::new(),
        Some(path) => {
            println!("cargo:rerun-if-changed={}", path.display());
            let text =
                fs::read(&path).unwrap_or_else(|e| panic!("signing key {}: {e}", path.display()));
            let digits: Vec<u8> = text
                .into_iter()
                .filter(|c| !c.is_ascii_whitespace())
                .collect();
            let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
            if digits.len() != 64 || digits.iter().any(|&c| hex(c).is_none()) {
                panic!(
                    "signing key {}: expected 64 hex characters (32 bytes)",
                    path.display()
                );
            }
            digits
                .chunks(2)
                .map(|p| hex(p[0]).unwrap_or(0) << 4 | hex(p[1]).unwrap_or(0))
                .collect()
        }
    };
    fs::write(out.join("signing_key.bin"), key).unwrap();
    // The autopilot profile's name, for src/bin/mission.rs to look up in the one registry
    // (an unknown name fails that compilation).
    println!("cargo:rerun-if-env-changed=MC_AUTOPILOT");
    let autopilot = match env::var("MC_AUTOPILOT") {
        Ok(name) => name,
        Err(env::VarError::NotPresent) => String::new(),
        Err(env::VarError::NotUnicode(name)) => panic!("MC_AUTOPILOT={name:?}: not UTF-8"),
    };
    println!("cargo:rustc-env=MC_AUTOPILOT={autopilot}");
    // The airframe the image's mission computer flies (`paper` or `fixed-wing`; empty: the
    // default), as `firmware-sim pil --airframe` must fly the host side.
    println!("cargo:rerun-if-env-changed=MC_AIRFRAME");
    let airframe = env::var("MC_AIRFRAME").unwrap_or_default();
    println!("cargo:rustc-env=MC_AIRFRAME={airframe}");
}

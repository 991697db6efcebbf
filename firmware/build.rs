//! Puts memory.x on the linker path and copies the test vectors (model blob, recorded
//! observations, host-computed actions) into OUT_DIR for `include_bytes!`.
//!
//! The vectors come from `$MCU_FIXTURES` (default `target/fixtures` beside this file),
//! written by `trainer export --fixtures` (tools/mcu-check does all of it). The mission image's
//! policy blob is `$MC_MODEL`, default `../models/default.bin`.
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
}

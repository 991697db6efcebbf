//! Embeds the shipped default policy: copies `models/default.bin` (workspace root) into
//! OUT_DIR, or writes an empty file when it is missing, so the build never fails on it and the
//! binary reports the missing model clearly at run time.
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let src = manifest.join("../models/default.bin");
    let out =
        PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets it")).join("default.bin");
    println!("cargo:rerun-if-changed={}", src.display());
    println!(
        "cargo:rerun-if-changed={}",
        manifest.join("../models").display()
    );
    let bytes = std::fs::read(&src).unwrap_or_default();
    std::fs::write(&out, bytes).expect("OUT_DIR is writable");
}

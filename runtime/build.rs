//! Enables the DSP-extension assembly of the int8 kernels (`cfg(uavm_smlad)`) when building
//! for ARMv7E-M (Cortex-M4/M7: `thumbv7em-none-eabi`, `thumbv7em-none-eabihf`), whose
//! `sxtb16`, `smlad` and `smlald` it uses, and the single-precision FPU's input
//! quantisation (`cfg(uavm_vfp)`, `vcvt` to fixed point) on the hard-float target. Stable
//! Rust does not expose ARM target features to `cfg`, so the target name decides, as in the
//! `cortex-m` crate's build script.
fn main() {
    println!("cargo::rustc-check-cfg=cfg(uavm_smlad)");
    println!("cargo::rustc-check-cfg=cfg(uavm_vfp)");
    println!("cargo::rerun-if-changed=build.rs");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumbv7em-") {
        println!("cargo::rustc-cfg=uavm_smlad");
        if target.ends_with("eabihf") {
            println!("cargo::rustc-cfg=uavm_vfp");
        }
    }
}

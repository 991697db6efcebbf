//! Generates the mission's MAVLink dialect (`dialect/emitters.xml`: the common set plus
//! EMITTER_REPORT) with the `mavlink` crate's own generator, `mavlink-bindgen`, into
//! `OUT_DIR/emitters.rs`, declared by `OUT_DIR/dialect.rs` (included by `src/dialect.rs`). It does nothing else.

fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("dialect");
    let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let xml = dir.join("emitters.xml");
    let generated =
        mavlink_bindgen::generate(mavlink_bindgen::XmlDefinitions::Files(vec![xml]), &out)
            .expect("dialect/emitters.xml generates");
    mavlink_bindgen::emit_cargo_build_messages(&generated);
    // The generator's own `mod.rs` gates each dialect behind a `dialect-NAME` feature of
    // the mavlink crate; this crate declares the one module itself (the path is resolved
    // beside this file, in OUT_DIR).
    let declaration = "#[allow(missing_docs, unexpected_cfgs, unused_imports, non_camel_case_types, \
                       non_snake_case, clippy::all, clippy::pedantic)]\n#[rustfmt::skip]\npub mod emitters;\n";
    std::fs::write(out.join("dialect.rs"), declaration).expect("OUT_DIR is writable");
    for included in ["common.xml", "standard.xml", "minimal.xml"] {
        println!("cargo:rerun-if-changed={}", dir.join(included).display());
    }
    // The generated code names optional features of the mavlink crate this crate has not.
    println!("cargo:rustc-check-cfg=cfg(feature, values(\"serde\", \"arbitrary\", \"ts-rs\"))");
    println!("cargo:rerun-if-changed=build.rs");
}

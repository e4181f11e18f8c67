//! Compiles `schemas/grainflow/v1/*.proto` with protox (pure Rust, no protoc) and prost-build.
//! The same FileDescriptorSet (imports included) is written to OUT_DIR so that the crate can
//! embed it as the MCAP schema data.

use std::path::PathBuf;

use prost::Message as _;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let schemas = manifest.join("../../schemas");
    let files = ["grainflow/v1/run.proto", "grainflow/v1/step.proto"];
    for f in &files {
        println!("cargo:rerun-if-changed={}", schemas.join(f).display());
    }
    let mut fds = protox::compile(files, [&schemas])?;
    // The embedded descriptors keep field comments out (smaller schema records); the .proto
    // files in schemas/ are the documentation.
    for file in &mut fds.file {
        file.source_code_info = None;
    }
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("grainflow_v1.fds"), fds.encode_to_vec())?;
    prost_build::Config::new().compile_fds(fds)?;
    Ok(())
}

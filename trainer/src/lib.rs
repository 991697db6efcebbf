//! The host side of the mission planner: environment, training, evaluation, plots, export.
//!
//! - [`scenario`]: the named layouts and scenario files of docs/spec.md, seeded episode draws.
//! - [`env`]: the mission environment (kinematics and rules from the `runtime` crate,
//!   reward from [`reward`], termination kept apart from truncation).
//! - [`path`]: shortest safe paths around radar discs (FL ratio, solvability, planner).
//! - [`pilot`], [`planner`]: the `straight` probe and the classical cooperative planner.
//! - [`metrics`], [`eval`]: the paper's metrics over seeded, parallel evaluations.
//! - [`plot`]: trajectory figures in the style of the paper's Fig. 7; [`report`]: learning
//!   curves, metric tables and metric-versus-radar-count figures (Figs. 6 and 9).
//! - [`nn`]: MLPs, their gradients and Adam; [`learn`]: one learner interface, one driver,
//!   and PPO, A2C, TRPO and TD3 on it; [`checkpoint`]: the checkpoint frame; [`export`]: model
//!   blobs for the runtime.
//!
//! It does not speak MAVLink (that is `firmware-sim`) and does not run on the MCU (that is
//! `runtime`).

pub mod checkpoint;
pub mod env;
pub mod eval;
pub mod export;
pub mod learn;
pub mod metrics;
pub mod nn;
pub mod path;
pub mod pilot;
pub mod planner;
pub mod plot;
pub mod policies;
pub mod report;
pub mod reward;
pub mod scenario;

/// Reads at most `cap` bytes of `path`; a larger file (or an endless one such as
/// `/dev/zero`) is an error, not a read until memory runs out.
pub fn read_capped(path: &std::path::Path, cap: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(cap + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {cap} bytes"),
        ));
    }
    Ok(bytes)
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, synced, then renamed,
/// so a crash leaves either the old file or the new one, never half of one.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

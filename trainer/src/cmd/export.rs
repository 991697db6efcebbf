//! `trainer export` (checkpoint -> model blob, with optional parity check and firmware test
//! vectors) and `trainer inspect` (describe a blob and verify it as the runtime would).
use anyhow::{bail, ensure, Context, Result};
use clap::{Args, ValueEnum};
use runtime::model::format::{self, CRC_LEN};
use runtime::model::{peek_header, Policy, Quantization, MAX_LAYERS, MAX_WIDTH};
use std::path::{Path, PathBuf};
use trainer::checkpoint::{load_policy, PolicySnapshot};
use trainer::export::{self as ex, CHECK_SCENARIOS, MAX_RECORDED_OBS};
use world::files::{read_capped, write_atomic, FileError, MAX_BLOB_BYTES};
use world::out;
use world::scenario::Scenario;

/// Quantisation choices of `--quantize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum QuantizeArg {
    /// int8 weights, int32 biases, Q4.12 activations.
    Int8,
    /// f32 throughout (the reference path).
    None,
}

/// Arguments of `trainer export`.
#[derive(Args)]
pub struct ExportArgs {
    /// Checkpoint to export (e.g. models/default/final.ckpt).
    #[arg(
        long,
        required_unless_present = "synthetic",
        conflicts_with = "synthetic"
    )]
    pub checkpoint: Option<PathBuf>,
    /// Instead of a checkpoint: a seeded random actor with these hidden widths (e.g.
    /// `64,32`), for CI and demos before a trained policy exists.
    #[arg(long, value_delimiter = ',')]
    pub synthetic: Option<Vec<usize>>,
    /// Seed of `--synthetic`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Observation encoder version of `--synthetic`'s actor (1: the 50-feature prefix;
    /// default this build's version).
    #[arg(long, requires = "synthetic", default_value_t = runtime::ENCODER_VERSION,
          value_parser = clap::value_parser!(u16).range(1..=runtime::ENCODER_VERSION as i64))]
    pub encoder_version: u16,
    /// Weight storage and arithmetic.
    #[arg(long, value_enum, default_value = "int8")]
    pub quantize: QuantizeArg,
    /// Output blob (written atomically, and only once the parity check, if any, passed).
    #[arg(long)]
    pub out: PathBuf,
    /// Blob format version: 3 (int8 weights paired for the Cortex-M4's dual 16-bit
    /// multiply-accumulate, the even row's sign folded in, aligned for word loads), 2 or 1
    /// (for runtimes that read only up to those; same actions).
    #[arg(long, default_value_t = format::FORMAT_VERSION,
          value_parser = clap::value_parser!(u16).range(1..=format::FORMAT_VERSION as i64))]
    pub format_version: u16,
    /// Compare the written blob with the f32 reference (`Mlp::forward_reference`) on this
    /// many observations recorded from evaluation episodes of paper-1..4 and random-1..4
    /// (flown by the f32 policy); 0 skips the check.
    #[arg(long, default_value_t = 0)]
    pub parity_obs: usize,
    /// First episode seed of the parity check's observations.
    #[arg(long, default_value_t = 0)]
    pub parity_seed: u64,
    /// Fail (writing no blob) when the parity check's max absolute action difference
    /// exceeds this; a finite number >= 0.
    #[arg(long, default_value_t = 0.02)]
    pub max_diff: f32,
    /// int8: round the weights GPTQ-style against this many observations recorded from
    /// evaluation episodes (seeds 1000.., disjoint from the parity check's 0..); 0 rounds
    /// to nearest.
    #[arg(long, default_value_t = 4000)]
    pub calibration_obs: usize,
    /// Also write firmware test vectors into this directory: `obs.bin` (recorded plus
    /// adversarial observations, f32 LE) and `expected.bin` (this blob's actions, f32 LE).
    #[arg(long)]
    pub fixtures: Option<PathBuf>,
    /// Recorded observations in the firmware test vectors (adversarial ones are added).
    #[arg(long, default_value_t = 40)]
    pub fixture_obs: usize,
}

/// Arguments of `trainer inspect`.
#[derive(Args)]
pub struct InspectArgs {
    /// Model blob to inspect.
    pub model: PathBuf,
}

fn snapshot(a: &ExportArgs) -> Result<PolicySnapshot> {
    match (&a.checkpoint, &a.synthetic) {
        (Some(c), _) => Ok(load_policy(c)?),
        (None, Some(h)) => Ok(ex::synthetic_snapshot_for(a.encoder_version, h, a.seed)),
        (None, None) => bail!("give --checkpoint or --synthetic"),
    }
}

fn check_scenarios() -> Result<Vec<Scenario>> {
    CHECK_SCENARIOS
        .iter()
        .map(|s| Scenario::resolve(s).map_err(Into::into))
        .collect()
}

/// Runs `trainer export`: builds the blob, runs the parity gate, and only then writes the
/// blob (atomically) and the test vectors.
pub fn run_export(a: ExportArgs) -> Result<()> {
    if !(a.max_diff.is_finite() && a.max_diff >= 0.0) {
        bail!("--max-diff {}: must be a finite number >= 0", a.max_diff);
    }
    // Counts are checked before anything is allocated for them.
    for (flag, n) in [
        ("--calibration-obs", a.calibration_obs),
        ("--parity-obs", a.parity_obs),
        ("--fixture-obs", a.fixture_obs),
    ] {
        ensure!(
            n <= MAX_RECORDED_OBS,
            "{flag} {n}: at most {MAX_RECORDED_OBS} observations"
        );
    }
    if let Some(h) = &a.synthetic {
        ensure!(
            h.len() < MAX_LAYERS && h.iter().all(|w| (1..=MAX_WIDTH).contains(w)),
            "--synthetic {h:?}: at most {} hidden widths of 1..={MAX_WIDTH} each (the runtime's limits)",
            MAX_LAYERS - 1
        );
    }
    if let Some(dir) = &a.fixtures {
        if dir.symlink_metadata().is_ok() && !dir.is_dir() {
            bail!(
                "--fixtures {}: exists and is not a directory (the test vectors go into a directory)",
                dir.display()
            );
        }
    }
    let snap = snapshot(&a)?;
    let q = match a.quantize {
        QuantizeArg::Int8 => Quantization::Int8,
        QuantizeArg::None => Quantization::F32,
    };
    let calib = if q == Quantization::Int8 && a.calibration_obs > 0 {
        ex::record_observations(&snap.actor, &check_scenarios()?, a.calibration_obs, 1000)?
    } else {
        Vec::new()
    };
    let blob = ex::export_blob_as(&snap, q, &calib, a.format_version)?;
    let policy = Policy::from_bytes(&blob)
        .map_err(|e| anyhow::anyhow!("the exported blob is refused by the runtime: {e}"))?;
    if a.parity_obs > 0 {
        let obs = ex::record_observations(
            &snap.actor,
            &check_scenarios()?,
            a.parity_obs,
            a.parity_seed,
        )?;
        let r = ex::parity(
            |o| policy.act(o),
            |o| ex::reference_action(&snap.actor, o),
            &obs,
        );
        out!(
            "parity vs f32 reference on {} observations from evaluation episodes: max |diff| {:.6}, mean |diff| {:.6}",
            r.observations, r.max_abs_diff, r.mean_abs_diff
        );
        out!("{}", serde_json::to_string(&r)?);
        if r.max_abs_diff.is_nan() || r.max_abs_diff > a.max_diff {
            bail!(
                "max action difference {:.6} exceeds --max-diff {}: {} not written",
                r.max_abs_diff,
                a.max_diff,
                a.out.display()
            );
        }
    }
    write_atomic(&a.out, &blob).with_context(|| format!("writing {}", a.out.display()))?;
    out!(
        "wrote {} ({} bytes, format version {}, {:?}, dims {:?}, {} MACs)",
        a.out.display(),
        blob.len(),
        a.format_version,
        q,
        policy.dims(),
        policy.macs()
    );
    if let Some(dir) = &a.fixtures {
        let mut obs = ex::record_observations(&snap.actor, &check_scenarios()?, a.fixture_obs, 0)?;
        obs.extend(ex::adversarial_observations());
        let (o, e) = ex::fixture_bytes(&policy, &obs);
        for (name, bytes) in [("obs.bin", &o), ("expected.bin", &e)] {
            let p = dir.join(name);
            write_atomic(&p, bytes).with_context(|| {
                format!("--fixtures {}: writing {}", dir.display(), p.display())
            })?;
        }
        out!("wrote {} test vectors into {}", obs.len(), dir.display());
    }
    Ok(())
}

fn describe(path: &Path, bytes: &[u8]) -> Result<()> {
    out!("{}: {} bytes", path.display(), bytes.len());
    match peek_header(bytes) {
        Ok((h, rest)) => {
            let header_len = bytes.len() - CRC_LEN - rest.len();
            out!(
                "  magic              {:?}",
                String::from_utf8_lossy(&h.magic)
            );
            match format::WeightLayout::of_version(h.format_version) {
                Some(l) => out!(
                    "  format version     {} (int8 layout {l:?})",
                    h.format_version
                ),
                None => out!("  format version     {}", h.format_version),
            }
            out!(
                "  encoder version    {} (this runtime: {})",
                h.encoder_version,
                runtime::ENCODER_VERSION
            );
            out!("  quantisation       {:?}", h.quantization);
            out!(
                "  hidden activation  {:?} (output linear)",
                h.hidden_activation
            );
            out!(
                "  activation format  Q{}.{}",
                16 - h.activation_frac_bits,
                h.activation_frac_bits
            );
            out!("  dims               {:?}", &h.dims[..]);
            out!("  action scale       {:?}", h.action_scale);
            out!("  action offset      {:?}", h.action_offset);
            out!("  header bytes       {header_len}");
            out!("  layer bytes        {}", rest.len());
        }
        Err(e) => out!("  header             unreadable ({e})"),
    }
    match format::checksum_verdict(bytes) {
        Some((stored, computed)) if stored == computed => {
            out!("  checksum           ok (CRC-32 {stored:#010x})")
        }
        Some((stored, computed)) => {
            out!("  checksum           MISMATCH (stored {stored:#010x}, computed {computed:#010x})")
        }
        None => out!("  checksum           missing"),
    }
    Ok(())
}

/// Runs `trainer inspect`.
pub fn run_inspect(a: InspectArgs) -> Result<()> {
    let bytes = read_capped(&a.model, MAX_BLOB_BYTES).map_err(|e| match e {
        FileError::TooLarge { .. } => anyhow::anyhow!(
            "{e}: not a model blob (a training checkpoint becomes one with `trainer export --checkpoint {} --out BLOB.bin`)",
            a.model.display()
        ),
        e => e.into(),
    })?;
    if bytes.starts_with(trainer::checkpoint::MAGIC) {
        bail!(
            "{}: a training checkpoint (it starts with UAVPPOCK), not a model blob: make a blob with `trainer export --checkpoint {} --out BLOB.bin`",
            a.model.display(),
            a.model.display()
        );
    }
    describe(&a.model, &bytes)?;
    match Policy::from_bytes(&bytes) {
        Ok(p) => {
            out!("  MACs per inference {}", p.macs());
            out!("  verdict            accepted by the runtime");
            Ok(())
        }
        Err(e) => {
            out!("  verdict            REJECTED");
            bail!("{}: rejected: {e}", a.model.display())
        }
    }
}

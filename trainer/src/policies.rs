//! Turning a `--policy` argument into a pilot factory: `straight`, `planner`, or a path to
//! a trained checkpoint (`.ckpt`) or an exported model blob (`.bin`).

use crate::pilot::{Pilot, PilotFactory, Straight};
use crate::planner::Planner;

/// Why a `--policy` argument could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// Neither a known name nor a usable file.
    #[error(
        "unknown policy `{0}`: expected straight, planner, a .ckpt checkpoint or a .bin model blob"
    )]
    Unknown(String),
    /// A file that could not be loaded.
    #[error("policy {path}: {why}")]
    Load {
        /// The file.
        path: String,
        /// Why.
        why: String,
    },
}

/// The pilot factory for a `--policy` argument.
pub fn resolve(arg: &str) -> Result<Box<PilotFactory>, PolicyError> {
    match arg {
        "straight" => Ok(Box::new(|| Box::new(Straight) as Box<dyn Pilot>)),
        "planner" => Ok(Box::new(|| Box::new(Planner::default()) as Box<dyn Pilot>)),
        _ if arg.ends_with(".ckpt") => {
            // The deterministic policy: the actor's mean action, clamped to [-1, 1].
            let snap = crate::checkpoint::load_policy(std::path::Path::new(arg)).map_err(|e| {
                PolicyError::Load {
                    path: arg.to_string(),
                    why: e.to_string(),
                }
            })?;
            if snap.encoder_version != runtime::observation::ENCODER_VERSION {
                return Err(PolicyError::Load {
                    path: arg.to_string(),
                    why: format!(
                        "trained against observation encoder version {}, this build encodes version {}",
                        snap.encoder_version,
                        runtime::observation::ENCODER_VERSION
                    ),
                });
            }
            let actor = snap.actor;
            Ok(Box::new(move || {
                Box::new(crate::ppo::MeanPilot::new(actor.clone())) as Box<dyn Pilot>
            }))
        }
        _ if arg.ends_with(".bin") => blob_factory(arg),
        _ => Err(PolicyError::Unknown(arg.to_string())),
    }
}

/// A model blob flown through `runtime::Policy`, exactly as the mission computer runs it.
struct BlobPilot(runtime::Policy<'static>);

impl Pilot for BlobPilot {
    fn act(&mut self, env: &crate::env::Env) -> runtime::Action {
        self.0.act(&env.observation())
    }
}

/// Loads and validates a `.bin` model blob. The bytes are leaked once per call (a few KiB,
/// kept for the life of the process) so that every pilot borrows the same validated view.
fn blob_factory(arg: &str) -> Result<Box<PilotFactory>, PolicyError> {
    let load = |why: String| PolicyError::Load {
        path: arg.to_string(),
        why,
    };
    let bytes = std::fs::read(arg).map_err(|e| load(e.to_string()))?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    let policy = runtime::Policy::from_bytes(bytes).map_err(|e| load(e.to_string()))?;
    Ok(Box::new(move || {
        Box::new(BlobPilot(policy)) as Box<dyn Pilot>
    }))
}

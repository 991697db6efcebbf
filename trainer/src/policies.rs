//! Turning a `--policy` argument into a pilot factory: `straight`, `planner`,
//! `planner-clairvoyant` (the planner that knows every threat from the start: the upper
//! reference on threats that change in flight), or a path to a trained checkpoint (`.ckpt`)
//! or an exported model blob (`.bin`).

use crate::pilot::{Pilot, PilotFactory, Straight};
use crate::planner::{Planner, Sight};
use std::sync::Arc;

/// Why a `--policy` argument could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// Neither a known name nor a usable file.
    #[error(
        "unknown policy `{0}`: expected straight, planner, planner-clairvoyant, a .ckpt checkpoint or a .bin model blob"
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
        "planner-clairvoyant" => Ok(Box::new(|| {
            Box::new(Planner::with_sight(Sight::Clairvoyant)) as Box<dyn Pilot>
        })),
        _ if arg.ends_with(".ckpt") => {
            // The deterministic policy: the actor's mean action, clamped to [-1, 1].
            let snap = crate::checkpoint::load_policy(std::path::Path::new(arg)).map_err(|e| {
                PolicyError::Load {
                    path: arg.to_string(),
                    why: e.to_string(),
                }
            })?;
            // Any version the snapshot check accepted: an older actor reads its prefix of
            // the observation (see runtime::observation::input_dim).
            let actor = snap.actor;
            Ok(Box::new(move || {
                Box::new(crate::pilot::MeanPilot::new(actor.clone())) as Box<dyn Pilot>
            }))
        }
        _ if arg.ends_with(".bin") => blob_factory(arg),
        _ => Err(PolicyError::Unknown(arg.to_string())),
    }
}

/// `runtime::Policy` borrowing the blob it was validated from.
type BorrowedPolicy<'a> = runtime::Policy<'a>;

self_cell::self_cell!(
    /// A model blob's bytes and the validated `runtime::Policy` that borrows them, owned
    /// together (freed with the last pilot, validated once).
    struct LoadedBlob {
        owner: Box<[u8]>,
        #[covariant]
        dependent: BorrowedPolicy,
    }
);

/// A model blob flown through `runtime::Policy`, exactly as the mission computer runs it.
struct BlobPilot(Arc<LoadedBlob>);

impl Pilot for BlobPilot {
    fn act(&mut self, env: &crate::env::Env) -> runtime::Action {
        self.0.borrow_dependent().act(&env.observation())
    }
}

/// Loads and validates a `.bin` model blob once; every pilot shares the validated view.
fn blob_factory(arg: &str) -> Result<Box<PilotFactory>, PolicyError> {
    let load = |why: String| PolicyError::Load {
        path: arg.to_string(),
        why,
    };
    let bytes = world::files::read_capped(std::path::Path::new(arg), world::files::MAX_BLOB_BYTES)
        .map_err(|e| load(e.why()))?;
    let blob = LoadedBlob::try_new(bytes.into_boxed_slice(), |b| runtime::Policy::from_bytes(b))
        .map_err(|e| load(e.to_string()))?;
    let blob = Arc::new(blob);
    Ok(Box::new(move || {
        Box::new(BlobPilot(Arc::clone(&blob))) as Box<dyn Pilot>
    }))
}

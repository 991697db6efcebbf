//! Neural networks for training: small dense MLPs, their gradients and Adam.
//!
//! The shared data layout (used by checkpoints and by `export`) is [`Mlp`]: a list of
//! [`Dense`] layers, weights row-major `[outputs][inputs]`, tanh between layers and a linear
//! output layer.
//!
//! - [`batch`]: fast batched forward/backward ([`forward_batch`], [`backward_batch`]) and
//!   the single-sample [`Forward`] for rollouts, checked against [`Mlp::forward_reference`]
//!   and finite differences in its tests.
//! - [`deploy`]: [`DeployedActor`], the deterministic policy run by the runtime's own f32
//!   layer kernel (evaluation flies the exported blob's exact function).
//! - [`init`]: orthogonal initialisation and the normal sampler.
//! - [`adam`]: the optimiser.
//! - [`quant`]: the exporter's int8 weight grid, for quantisation-aware training.
pub mod adam;
pub mod batch;
pub mod deploy;
pub mod init;
mod mlp;
pub mod quant;
pub use adam::{Adam, AdamStep};
pub use batch::{backward_batch, forward_batch, Forward, Grads, Prepared, Tape};
pub use deploy::DeployedActor;
pub use mlp::{Dense, Mlp};

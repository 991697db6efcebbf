//! Neural networks for training: small dense MLPs, their gradients and Adam.
//!
//! The shared data layout (used by checkpoints and by `export`) is [`Mlp`]: a list of
//! [`Dense`] layers, weights row-major `[outputs][inputs]`, tanh between layers and a linear
//! output layer.
mod mlp;
pub use mlp::{Dense, Mlp};

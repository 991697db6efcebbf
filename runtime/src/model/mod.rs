//! Model blobs and policy inference: validate once at the boundary, then trust.
//!
//! - [`format`]: the wire format (postcard header and layer records, CRC-32 trailer), the
//!   one definition both the trainer's exporter and this loader use. Specified with byte
//!   examples and a versioning promise in `docs/model-format.md`.
//! - [`Policy`]: [`Policy::from_bytes`] checks everything (magic, versions, checksum,
//!   dimensions against [`MAX_LAYERS`] and [`MAX_WIDTH`], value ranges, no trailing bytes)
//!   and borrows the blob (zero copy: on the MCU the weights stay in flash); afterwards
//!   [`Policy::act`] cannot fail.
//! - [`LoadError`]: why a blob was rejected, named by phase.
//! - [`kernels`]: the f32 reference path and the int8 path (per-channel int8 weights,
//!   int32 biases and accumulators, Q4.12 activations, fixed-point requantisation, a
//!   table tanh), each branch-free over data.

pub mod error;
pub mod format;
pub mod kernels;
mod policy;

pub use error::{Field, LoadError};
pub use format::{
    Activation, Header, LayerRecord, Quantization, WeightLayout, FORMAT_VERSION, MAGIC,
    SUPPORTED_VERSIONS,
};
pub use policy::{check_envelope, peek_header, scaled_action, Policy};

/// Most layers (hidden layers + the output layer) a policy may have.
pub const MAX_LAYERS: usize = 4;
/// Widest hidden or output layer a policy may have (a layer's outputs).
///
/// The input layer is not bounded by it: its width is fixed by the blob's observation
/// encoder version ([`crate::observation::input_dim`], checked exactly at load, and wider
/// than this for versions 2 and 3), not chosen by the blob, and the inference buffers are
/// sized for the wider of the two (a compile-time check in `policy.rs`).
pub const MAX_WIDTH: usize = 64;

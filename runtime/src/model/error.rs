//! Why a blob was rejected. Variants are named by the phase of loading that failed, in
//! the order [`crate::model::Policy::from_bytes`] checks them.

use core::fmt;

/// A rejected model blob. Small and `Copy`; the `Display` text is one line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadError {
    /// Envelope: fewer bytes than magic + version + checksum.
    EnvelopeTooShort {
        /// Length of the input.
        len: usize,
    },
    /// Envelope: the first four bytes are not `UAVM`.
    EnvelopeBadMagic,
    /// Envelope: a format version this runtime does not read.
    EnvelopeUnsupportedVersion {
        /// The blob's format version (0 when it could not be decoded).
        found: u16,
    },
    /// Envelope: a version-3 blob not 4-byte aligned in memory, on a build that reads its
    /// weights with word-multiple loads (ARMv7E-M; other builds read any address).
    EnvelopeMisaligned,
    /// Envelope: the CRC-32 over the body does not match the stored one.
    EnvelopeChecksum {
        /// Stored checksum.
        stored: u32,
        /// Checksum of the body as received.
        computed: u32,
    },
    /// Header: the postcard header could not be decoded.
    HeaderMalformed,
    /// Header: trained against another observation encoder.
    HeaderEncoderVersion {
        /// The blob's encoder version.
        found: u16,
        /// This runtime's encoder version.
        expected: u16,
    },
    /// Header: an activation fixed-point format other than Q4.12.
    HeaderActivationBits {
        /// The blob's value.
        found: u8,
    },
    /// Header: input width is not the width of the blob's observation encoder version.
    HeaderInputWidth {
        /// The blob's input width.
        found: u16,
        /// The width of its encoder version.
        expected: u16,
    },
    /// Header: output width is not the action width.
    HeaderOutputWidth {
        /// The blob's output width.
        found: u16,
    },
    /// Capacity: more layers than the runtime has room for (or none).
    CapacityLayers {
        /// The blob's layer count.
        found: usize,
    },
    /// Capacity: a hidden layer wider than the runtime's buffers (or empty).
    CapacityWidth {
        /// Layer index (0 = first layer).
        layer: u8,
        /// Its output width.
        found: u16,
    },
    /// Header: an action scale or offset is not finite or too large.
    HeaderActionScaling {
        /// Action component.
        component: u8,
    },
    /// Layer: the postcard layer record could not be decoded.
    LayerMalformed {
        /// Layer index.
        layer: u8,
    },
    /// Layer: a version-3 record's alignment field is not the zero padding that puts its
    /// weights on a 4-byte boundary of the blob.
    LayerAlignment {
        /// Layer index.
        layer: u8,
    },
    /// Layer: a field has the wrong number of bytes for the layer's dimensions.
    LayerFieldSize {
        /// Layer index.
        layer: u8,
        /// Which field.
        field: Field,
    },
    /// Layer: a value is out of its documented range (non-finite f32, weight -128, bias
    /// too large, scale not finite and positive, multiplier or shift out of range or
    /// inconsistent with the scale).
    LayerValue {
        /// Layer index.
        layer: u8,
        /// Which field.
        field: Field,
        /// Output channel (row).
        channel: u16,
    },
    /// Body: bytes left between the last layer and the checksum.
    TrailingBytes {
        /// How many.
        count: usize,
    },
}

/// A field of a layer record, for [`LoadError`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Weights.
    Weights,
    /// Biases.
    Bias,
    /// Weight scales.
    Scales,
    /// Requantisation multipliers.
    Multipliers,
    /// Requantisation shifts.
    Shifts,
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Field::Weights => "weights",
            Field::Bias => "bias",
            Field::Scales => "scales",
            Field::Multipliers => "multipliers",
            Field::Shifts => "shifts",
        })
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LoadError::EnvelopeTooShort { len } => {
                write!(f, "envelope: {len} bytes is too short for a model blob")
            }
            LoadError::EnvelopeBadMagic => write!(f, "envelope: bad magic (not a UAVM model blob)"),
            LoadError::EnvelopeUnsupportedVersion { found } => write!(
                f,
                "envelope: format version {found} is not supported (this runtime reads {} to {})",
                super::format::SUPPORTED_VERSIONS[0],
                super::format::SUPPORTED_VERSIONS[super::format::SUPPORTED_VERSIONS.len() - 1]
            ),
            LoadError::EnvelopeMisaligned => write!(
                f,
                "envelope: the blob is not 4-byte aligned in memory (this build reads version-3 weights by words)"
            ),
            LoadError::EnvelopeChecksum { stored, computed } => write!(
                f,
                "envelope: CRC-32 mismatch (stored {stored:#010x}, computed {computed:#010x})"
            ),
            LoadError::HeaderMalformed => write!(f, "header: malformed postcard header"),
            LoadError::HeaderEncoderVersion { found, expected } => write!(
                f,
                "header: trained against observation encoder {found}, this runtime encodes 1 to {expected}"
            ),
            LoadError::HeaderActivationBits { found } => write!(
                f,
                "header: activation fraction bits {found} not supported (expected {})",
                super::format::ACT_FRAC_BITS
            ),
            LoadError::HeaderInputWidth { found, expected } => write!(
                f,
                "header: input width {found}, the blob's observation encoder has {expected}"
            ),
            LoadError::HeaderOutputWidth { found } => write!(
                f,
                "header: output width {found}, the action has {}",
                crate::action::ACTION_DIM
            ),
            LoadError::CapacityLayers { found } => write!(
                f,
                "capacity: {found} layers, this runtime runs 1 to {}",
                super::MAX_LAYERS
            ),
            LoadError::CapacityWidth { layer, found } => write!(
                f,
                "capacity: layer {layer} has width {found}, this runtime runs 1 to {}",
                super::MAX_WIDTH
            ),
            LoadError::HeaderActionScaling { component } => write!(
                f,
                "header: action scale or offset {component} not finite or beyond ±1e6"
            ),
            LoadError::LayerMalformed { layer } => {
                write!(f, "layer {layer}: malformed postcard layer record")
            }
            LoadError::LayerAlignment { layer } => write!(
                f,
                "layer {layer}: alignment field is not the padding that puts the weights on a 4-byte boundary"
            ),
            LoadError::LayerFieldSize { layer, field } => {
                write!(
                    f,
                    "layer {layer}: {field} have the wrong size for the dimensions"
                )
            }
            LoadError::LayerValue {
                layer,
                field,
                channel,
            } => write!(
                f,
                "layer {layer}: {field} of channel {channel} out of range"
            ),
            LoadError::TrailingBytes { count } => {
                write!(f, "body: {count} trailing bytes after the last layer")
            }
        }
    }
}

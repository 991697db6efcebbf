//! The wire format of a model blob, versions 1 and 2 (specified in `docs/model-format.md`).
//!
//! ```text
//! blob   = body crc32
//! body   = Header LayerRecord{n_layers}        (postcard, back to back)
//! crc32  = CRC-32/ISO-HDLC of body, 4 bytes little-endian
//! ```
//!
//! These types are the single definition of the format: the trainer serialises them with
//! postcard, the runtime deserialises them (borrowing the byte fields, no copy).
//!
//! The two versions differ in one thing only, the order of int8 weights ([`WeightLayout`]):
//! version 1 interleaves blocks of 8 rows input by input (one byte load per
//! multiply-accumulate), version 2 packs two rows x two inputs per 32-bit word, the operand
//! shape of the Cortex-M4 dual 16-bit multiply-accumulate (`smlad`). Header, records, f32
//! layers and the arithmetic are the same, so a policy exported in both versions computes
//! bit-identical actions.

use crate::action::ACTION_DIM;
use serde::{Deserialize, Serialize};

/// The first four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"UAVM";
/// The format version the trainer writes by default (the newest).
pub const FORMAT_VERSION: u16 = 2;
/// Every format version this runtime reads.
pub const SUPPORTED_VERSIONS: [u16; 2] = [1, 2];
/// Bytes of the trailing checksum.
pub const CRC_LEN: usize = 4;
/// Largest number of entries in [`Header::dims`] the wire format admits (8 layers). The
/// runtime's own capacity ([`crate::model::MAX_LAYERS`]) is smaller and checked separately.
pub const WIRE_MAX_DIMS: usize = 9;
/// Fractional bits of the int8 path's fixed-point activations (Q4.12, which fits an `i16`:
/// activations lie in `[-4096, 4096]`); the only value versions 1 and 2 accept.
pub const ACT_FRAC_BITS: u8 = 12;
/// One activation step of the int8 path: `2^-ACT_FRAC_BITS`.
pub const ACT_ONE: i32 = 1 << ACT_FRAC_BITS;
/// Largest magnitude of an int8 bias (so that bias + accumulator cannot overflow `i32`).
pub const BIAS_LIMIT: i32 = 1 << 30;
/// Largest magnitude of a weight scale or an action scale/offset the runtime accepts.
pub const SCALE_LIMIT: f32 = 1.0e6;
/// Smallest and largest requantisation shift (see [`LayerRecord::shifts`]): with the
/// multiplier in [`MULT_RANGE`] this admits hidden-layer weight scales in `[2^-33, 0.5)`,
/// i.e. weights up to 63 and biases up to 2^17 in magnitude.
pub const SHIFT_RANGE: (u8, u8) = (32, 63);
/// Requantisation multipliers are normalised into `[2^30, 2^31)`.
pub const MULT_RANGE: (i32, i32) = (1 << 30, i32::MAX);

/// The CRC-32 used by the format: CRC-32/ISO-HDLC (zlib, PNG, Ethernet), bitwise (no table,
/// so it costs no flash on the MCU; it runs once per load).
pub const CRC32: crc::Crc<u32, crc::NoTable> =
    crc::Crc::<u32, crc::NoTable>::new(&crc::CRC_32_ISO_HDLC);

/// How the layers are stored and computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Quantization {
    /// f32 weights and biases, f32 activations (the reference path). Wire tag 0.
    F32,
    /// int8 weights with per-output-channel f32 scales, int32 biases, Q4.12 activations,
    /// fixed-point requantisation. Wire tag 1.
    Int8,
}

/// The activation after every layer but the last (the last is linear).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// Hyperbolic tangent. Wire tag 0.
    Tanh,
}

/// The fixed header at the start of every blob.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// [`MAGIC`].
    pub magic: [u8; 4],
    /// [`FORMAT_VERSION`].
    pub format_version: u16,
    /// The observation encoder version the policy was trained against
    /// ([`crate::observation::ENCODER_VERSION`]).
    pub encoder_version: u16,
    /// Storage and arithmetic of the layers.
    pub quantization: Quantization,
    /// Activation of the hidden layers.
    pub hidden_activation: Activation,
    /// [`ACT_FRAC_BITS`] (recorded for every blob, used by int8).
    pub activation_frac_bits: u8,
    /// Layer widths, input first: `[OBS_DIM, hidden.., ACTION_DIM]`; `dims.len() - 1` layers.
    pub dims: heapless::Vec<u16, WIRE_MAX_DIMS>,
    /// Action scaling: `action[i] = clamp(out[i] * action_scale[i] + action_offset[i], -1, 1)`.
    pub action_scale: [f32; ACTION_DIM],
    /// See [`Header::action_scale`].
    pub action_offset: [f32; ACTION_DIM],
}

/// One layer `y = W x + b` with `inputs = dims[k]`, `outputs = dims[k + 1]`. Every field is
/// a postcard byte string (varint length, then the bytes); multi-byte numbers inside are
/// little-endian.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LayerRecord<'a> {
    /// f32: row-major `[outputs][inputs]`, 4 bytes each. int8 (1 byte each, -127..=127):
    /// in the version's [`WeightLayout`] ([`int8_weight_index`], [`int8_weights_len`]).
    #[serde(borrow)]
    pub weights: &'a [u8],
    /// `[outputs]`: f32, or int32 in units of `scale[o] * 2^-ACT_FRAC_BITS`.
    #[serde(borrow)]
    pub bias: &'a [u8],
    /// int8 only: `[outputs]` f32 weight scales (`w = q * scale[o]`), finite, positive.
    #[serde(borrow)]
    pub scales: &'a [u8],
    /// int8 hidden layers only: `[outputs]` int32 multipliers `m[o]` in [`MULT_RANGE`], with
    /// `m[o] * 2^-shift[o] = scale[o]` (requantisation of the accumulator to Q4.12).
    #[serde(borrow)]
    pub multipliers: &'a [u8],
    /// int8 hidden layers only: `[outputs]` shifts in [`SHIFT_RANGE`].
    #[serde(borrow)]
    pub shifts: &'a [u8],
}

/// The CRC-32 of `body`.
pub fn crc32(body: &[u8]) -> u32 {
    CRC32.checksum(body)
}

/// Splits a blob into its body and stored checksum, and says whether the checksum matches
/// (`None` when the blob is too short to hold one).
pub fn checksum_verdict(blob: &[u8]) -> Option<(u32, u32)> {
    let split = blob.len().checked_sub(CRC_LEN)?;
    let (body, tail) = blob.split_at(split);
    let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    Some((stored, crc32(body)))
}

/// The order of int8 weights in [`LayerRecord::weights`], fixed by the format version.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightLayout {
    /// Version 1: rows in blocks of [`INT8_ROW_BLOCK`], each block column-interleaved (the
    /// block's 8 weights of input `j` adjacent), then the `outputs % 8` remaining rows
    /// row-major. Exactly `inputs * outputs` bytes.
    RowBlocks,
    /// Version 2: 32-bit words `[w(2p, 2j), w(2p+1, 2j), w(2p, 2j+1), w(2p+1, 2j+1)]` for
    /// row pair `p` and input pair `j` (entries past the last row or input are 0). Row pairs
    /// go in quads of two pairs (rows `4q..4q+4`), whose words alternate input pair by input
    /// pair (`(2q, j), (2q+1, j)`); a last odd pair follows with its words in input order.
    /// `4 * ceil(outputs / 2) * ceil(inputs / 2)` bytes.
    PairedWords,
}

impl WeightLayout {
    /// The layout of a supported format version (`None` for any other).
    pub const fn of_version(version: u16) -> Option<WeightLayout> {
        match version {
            1 => Some(WeightLayout::RowBlocks),
            2 => Some(WeightLayout::PairedWords),
            _ => None,
        }
    }
}

/// Bytes of int8 weights of an `outputs x inputs` layer in `layout`.
pub const fn int8_weights_len(layout: WeightLayout, inputs: usize, outputs: usize) -> usize {
    match layout {
        WeightLayout::RowBlocks => inputs * outputs,
        WeightLayout::PairedWords => 4 * outputs.div_ceil(2) * inputs.div_ceil(2),
    }
}

/// Byte offset of int8 weight `(row, col)` of an `outputs x inputs` layer in `layout`.
pub const fn int8_weight_index(
    layout: WeightLayout,
    row: usize,
    col: usize,
    inputs: usize,
    outputs: usize,
) -> usize {
    match layout {
        WeightLayout::RowBlocks => row_block_index(row, col, inputs, outputs),
        WeightLayout::PairedWords => paired_word_index(row, col, inputs, outputs),
    }
}

/// Writes the row-major int8 weights `row_major` of an `outputs x inputs` layer into `out`
/// in `layout`, padding bytes 0: what the exporter stores in [`LayerRecord::weights`].
///
/// # Panics
///
/// When `row_major` does not hold `inputs * outputs` weights or `out` is not
/// [`int8_weights_len`] bytes long (a caller's sizing mistake, not a property of any blob).
pub fn lay_out_int8_weights(
    layout: WeightLayout,
    row_major: &[i8],
    inputs: usize,
    outputs: usize,
    out: &mut [u8],
) {
    assert_eq!(row_major.len(), inputs * outputs, "row-major weights");
    assert_eq!(
        out.len(),
        int8_weights_len(layout, inputs, outputs),
        "weight bytes"
    );
    out.fill(0);
    for (i, &v) in row_major.iter().enumerate() {
        out[int8_weight_index(layout, i / inputs, i % inputs, inputs, outputs)] = v as u8;
    }
}

/// The row of the int8 weight at byte offset `i` in `layout`, for reporting (a padding
/// byte of [`WeightLayout::PairedWords`] reports the row it would belong to, which may be
/// `outputs`).
pub const fn int8_weight_row(
    layout: WeightLayout,
    i: usize,
    inputs: usize,
    outputs: usize,
) -> usize {
    match layout {
        WeightLayout::RowBlocks => row_block_row(i, inputs, outputs),
        WeightLayout::PairedWords => paired_word_position(i, inputs, outputs).0,
    }
}

/// Whether byte `i` of a [`WeightLayout::PairedWords`] layer is padding (past the last row
/// or input), which must be 0.
pub const fn paired_word_is_padding(i: usize, inputs: usize, outputs: usize) -> bool {
    let (row, col) = paired_word_position(i, inputs, outputs);
    row >= outputs || col >= inputs
}

/// Rows per interleaved block of int8 weights (see [`int8_weight_index`]).
pub const INT8_ROW_BLOCK: usize = 8;

/// [`WeightLayout::RowBlocks`]: rows in blocks of [`INT8_ROW_BLOCK`], each block stored
/// column-interleaved (the block's weights of input `col` are adjacent), then the
/// `outputs % INT8_ROW_BLOCK` remaining rows row-major.
const fn row_block_index(row: usize, col: usize, inputs: usize, outputs: usize) -> usize {
    const B: usize = INT8_ROW_BLOCK;
    let blocked = outputs / B * B;
    if row < blocked {
        (row / B) * B * inputs + col * B + row % B
    } else {
        row * inputs + col
    }
}

const fn row_block_row(i: usize, inputs: usize, outputs: usize) -> usize {
    const B: usize = INT8_ROW_BLOCK;
    let blocked = outputs / B * B;
    if i < blocked * inputs {
        (i / (B * inputs)) * B + i % B
    } else {
        i / inputs
    }
}

/// Rows per quad of [`WeightLayout::PairedWords`] (two row pairs sharing each activation load).
pub const PAIRED_QUAD_ROWS: usize = 4;

const fn paired_word_index(row: usize, col: usize, inputs: usize, outputs: usize) -> usize {
    let pairs_in = inputs.div_ceil(2);
    let quads = outputs.div_ceil(2) / 2;
    let (p, j) = (row / 2, col / 2);
    let byte = (row % 2) + 2 * (col % 2);
    let word = if p / 2 < quads {
        (p / 2) * 2 * pairs_in + 2 * j + p % 2
    } else {
        2 * quads * pairs_in + j
    };
    4 * word + byte
}

/// `(row, col)` that byte `i` of a [`WeightLayout::PairedWords`] layer holds (possibly
/// past the last row or input: padding).
const fn paired_word_position(i: usize, inputs: usize, outputs: usize) -> (usize, usize) {
    let pairs_in = inputs.div_ceil(2);
    let quads = outputs.div_ceil(2) / 2;
    let (word, byte) = (i / 4, i % 4);
    let (p, j) = if word < 2 * quads * pairs_in {
        let q = word / (2 * pairs_in);
        let r = word % (2 * pairs_in);
        (2 * q + r % 2, r / 2)
    } else {
        (2 * quads, word - 2 * quads * pairs_in)
    };
    (2 * p + byte % 2, 2 * j + byte / 2)
}

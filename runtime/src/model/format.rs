//! The wire format of a model blob, versions 1, 2 and 3 (specified in
//! `docs/model-format.md`).
//!
//! ```text
//! blob   = body crc32
//! body   = Header Layer{n_layers}               (postcard, back to back)
//! Layer  = LayerRecord                          (versions 1 and 2)
//!        | Align LayerRecord                    (version 3: Align puts the weights on a
//!                                                4-byte boundary of the blob)
//! crc32  = CRC-32/ISO-HDLC of body, 4 bytes little-endian
//! ```
//!
//! These types are the single definition of the format: the trainer serialises them with
//! postcard, the runtime deserialises them (borrowing the byte fields, no copy).
//!
//! The versions differ in the order and encoding of int8 weights ([`WeightLayout`]) and in
//! the alignment field only: version 1 interleaves blocks of 8 rows input by input (one
//! byte load per multiply-accumulate), version 2 packs two rows x two inputs per 32-bit
//! word, the operand shape of the Cortex-M4 dual 16-bit multiply-accumulate (`smlad`), and
//! version 3 keeps version 2's words but stores each half as the one `i16` `w(even row) +
//! 256 w(odd row)` (the even row's sign folded into the odd row's byte), so that one
//! sign extension per word serves both rows, and aligns every layer's weights to 4 bytes
//! for word-multiple loads. Header, records, f32 layers and the arithmetic are the same,
//! so a policy exported in every version computes bit-identical actions.

use crate::action::ACTION_DIM;
use serde::{Deserialize, Serialize};

/// The first four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"UAVM";
/// The format version the trainer writes by default (the newest).
pub const FORMAT_VERSION: u16 = 3;
/// Every format version this runtime reads.
pub const SUPPORTED_VERSIONS: [u16; 3] = [1, 2, 3];
/// Bytes of the trailing checksum.
pub const CRC_LEN: usize = 4;
/// Largest number of entries in [`Header::dims`] the wire format admits (8 layers). The
/// runtime's own capacity ([`crate::model::MAX_LAYERS`]) is smaller and checked separately.
pub const WIRE_MAX_DIMS: usize = 9;
/// Fractional bits of the int8 path's fixed-point activations (Q4.12, which fits an `i16`:
/// activations lie in `[-4096, 4096]`); the only value versions 1 to 3 accept.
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
    /// Version 3: the words of [`WeightLayout::PairedWords`] in the same order, each 16-bit
    /// half holding the little-endian `i16` `w(2p, c) + 256 * w(2p+1, c)` instead of two
    /// separate bytes: its low byte is the even row's weight, its high byte the odd row's
    /// minus 1 when the even row's is negative (the borrow of the sum). Sign-extending the
    /// low bytes (`sxtb16`) gives the even row's two weights; the word read as two `i16`
    /// multiplies into `S(even) + 256 S(odd)` (`smlald`), so the odd row costs no
    /// extension. Padding entries are weight 0 (an odd last row's high bytes are then the
    /// borrow, `ff` under a negative even weight). Same size as version 2.
    FoldedPairs,
}

impl WeightLayout {
    /// The layout of a supported format version (`None` for any other).
    pub const fn of_version(version: u16) -> Option<WeightLayout> {
        match version {
            1 => Some(WeightLayout::RowBlocks),
            2 => Some(WeightLayout::PairedWords),
            3 => Some(WeightLayout::FoldedPairs),
            _ => None,
        }
    }
}

/// Whether the layer records of format `version` start with the alignment field (version
/// 3 on): a postcard byte string of 0 to 3 zero bytes, exactly [`alignment_padding`] long,
/// so that the record's weights begin at a multiple of [`WEIGHT_ALIGN`] from the blob's
/// first byte.
pub const fn has_alignment_field(version: u16) -> bool {
    version >= 3
}

/// The boundary, in bytes from the start of the blob, on which version 3 places every
/// layer's weights (the Cortex-M4 kernel reads them with `ldm`, which needs word alignment).
pub const WEIGHT_ALIGN: usize = 4;

/// Zero bytes in the alignment field of a version-3 layer record that starts `offset` bytes
/// into the blob and holds `weights_len` weight bytes: the field (its one-byte length and
/// the zeros) and the weights' varint length then end on a multiple of [`WEIGHT_ALIGN`].
pub const fn alignment_padding(offset: usize, weights_len: usize) -> usize {
    let varint = if weights_len < 1 << 7 {
        1
    } else if weights_len < 1 << 14 {
        2
    } else if weights_len < 1 << 21 {
        3
    } else if weights_len < 1 << 28 {
        4
    } else {
        5
    };
    (WEIGHT_ALIGN - (offset + 1 + varint) % WEIGHT_ALIGN) % WEIGHT_ALIGN
}

/// The alignment field of a layer record that starts `offset` bytes into a blob of format
/// `version` and holds `weights_len` weight bytes, as postcard encodes it (the length byte,
/// then that many zeros): what a writer puts before each version-3 record (empty before
/// version 3).
pub fn alignment_field(version: u16, offset: usize, weights_len: usize) -> heapless::Vec<u8, 4> {
    let mut field = heapless::Vec::new();
    if has_alignment_field(version) {
        let pad = alignment_padding(offset, weights_len);
        // 1 + pad <= 4 = the capacity.
        let _ = field.push(pad as u8);
        for _ in 0..pad {
            let _ = field.push(0);
        }
    }
    field
}

/// Bytes of int8 weights of an `outputs x inputs` layer in `layout`.
pub const fn int8_weights_len(layout: WeightLayout, inputs: usize, outputs: usize) -> usize {
    match layout {
        WeightLayout::RowBlocks => inputs * outputs,
        WeightLayout::PairedWords | WeightLayout::FoldedPairs => {
            4 * outputs.div_ceil(2) * inputs.div_ceil(2)
        }
    }
}

/// Byte offset of int8 weight `(row, col)` of an `outputs x inputs` layer in `layout` (in
/// [`WeightLayout::FoldedPairs`], the byte that carries it: an odd row's byte holds it
/// minus the even row's borrow, see [`fold_halfword`]).
pub const fn int8_weight_index(
    layout: WeightLayout,
    row: usize,
    col: usize,
    inputs: usize,
    outputs: usize,
) -> usize {
    match layout {
        WeightLayout::RowBlocks => row_block_index(row, col, inputs, outputs),
        WeightLayout::PairedWords | WeightLayout::FoldedPairs => {
            paired_word_index(row, col, inputs, outputs)
        }
    }
}

/// The [`WeightLayout::FoldedPairs`] half-word of an even-row weight `even` and the odd
/// row's weight `odd` below it: `even + 256 * odd` as little-endian bytes.
pub const fn fold_halfword(even: i8, odd: i8) -> [u8; 2] {
    (even as i16).wrapping_add((odd as i16) << 8).to_le_bytes()
}

/// The two weights of a [`WeightLayout::FoldedPairs`] half-word (inverse of
/// [`fold_halfword`]): `(even, odd)`. A half-word no pair of weights in `-127..=127` folds
/// to (odd 128 or -128) reads as odd -128, which the loader rejects like any -128.
pub const fn unfold_halfword(h: [u8; 2]) -> (i8, i8) {
    let even = h[0] as i8;
    let odd = ((i16::from_le_bytes(h) as i32 - even as i32) >> 8) as i8;
    (even, odd)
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
    if layout == WeightLayout::FoldedPairs {
        // Version 2's bytes, each half-word then folded (bytes 0 and 2 are even rows').
        for h in out.chunks_exact_mut(2) {
            let f = fold_halfword(h[0] as i8, h[1] as i8);
            h.copy_from_slice(&f);
        }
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
        WeightLayout::PairedWords | WeightLayout::FoldedPairs => {
            paired_word_position(i, inputs, outputs).0
        }
    }
}

/// Whether byte `i` of a [`WeightLayout::PairedWords`] (or the weight carried by byte `i`
/// of a [`WeightLayout::FoldedPairs`]) layer is padding (past the last row or input), which
/// must be 0.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_layouts_round_trip() {
        let layouts = [
            WeightLayout::RowBlocks,
            WeightLayout::PairedWords,
            WeightLayout::FoldedPairs,
        ];
        for layout in layouts {
            for (n, m) in [(50, 64), (64, 7), (3, 2), (5, 9), (1, 1), (63, 33), (2, 6)] {
                let len = int8_weights_len(layout, n, m);
                let mut seen = [false; 66 * 66];
                for r in 0..m {
                    for c in 0..n {
                        let i = int8_weight_index(layout, r, c, n, m);
                        assert!(i < len && !seen[i], "{layout:?} {n}x{m} ({r}, {c})");
                        seen[i] = true;
                        assert_eq!(int8_weight_row(layout, i, n, m), r);
                    }
                }
                // Every byte not holding a weight is padding, and only those.
                for (i, &s) in seen[..len].iter().enumerate() {
                    let pad = layout != WeightLayout::RowBlocks && paired_word_is_padding(i, n, m);
                    assert_eq!(pad, !s, "{layout:?} {n}x{m} byte {i}");
                }
            }
        }
        assert_eq!(
            int8_weights_len(WeightLayout::PairedWords, 63, 33),
            4 * 17 * 32
        );
        assert_eq!(int8_weights_len(WeightLayout::RowBlocks, 63, 33), 63 * 33);
    }

    #[test]
    fn paired_layout_golden_offsets() {
        // 6 rows x 3 inputs: one quad (rows 0-3), then the pair of rows 4-5; two input
        // pairs, the second half padding. Quad words alternate row pair 0 / row pair 1.
        let idx = |r, c| int8_weight_index(WeightLayout::PairedWords, r, c, 3, 6);
        assert_eq!([idx(0, 0), idx(1, 0), idx(0, 1), idx(1, 1)], [0, 1, 2, 3]);
        assert_eq!([idx(2, 0), idx(3, 0), idx(2, 1), idx(3, 1)], [4, 5, 6, 7]);
        assert_eq!([idx(0, 2), idx(1, 2), idx(2, 2), idx(3, 2)], [8, 9, 12, 13]);
        assert_eq!(
            [idx(4, 0), idx(5, 1), idx(4, 2), idx(5, 2)],
            [16, 19, 20, 21]
        );
        assert!(paired_word_is_padding(10, 3, 6) && paired_word_is_padding(23, 3, 6));
        assert_eq!(int8_weights_len(WeightLayout::PairedWords, 3, 6), 24);
    }

    #[test]
    fn folded_halfwords_golden_and_round_trip() {
        // Low byte the even row's weight, high byte the odd row's minus the borrow.
        assert_eq!(fold_halfword(-3, 5), [0xfd, 0x04]); // -3 + 1280 = 1277 = 0x04fd
        assert_eq!(fold_halfword(3, 5), [0x03, 0x05]);
        assert_eq!(fold_halfword(-1, 0), [0xff, 0xff]);
        assert_eq!(fold_halfword(127, -127), [0x7f, 0x81]);
        assert_eq!(fold_halfword(-127, -127), [0x81, 0x80]);
        for e in -127..=127i8 {
            for o in -127..=127i8 {
                let h = fold_halfword(e, o);
                assert_eq!(unfold_halfword(h), (e, o));
                assert_eq!(i16::from_le_bytes(h), e as i16 + 256 * o as i16);
            }
        }
        // Half-words no valid pair folds to read as an odd weight of -128.
        assert_eq!(unfold_halfword([0x80, 0x7f]).1, -128); // would be 128
        assert_eq!(unfold_halfword([0x00, 0x80]).1, -128);
    }

    #[test]
    fn folded_layout_is_the_paired_one_with_halfwords_folded() {
        let rows: [i8; 12] = [1, -2, 3, -4, 5, -6, -7, 8, 9, 10, -11, 12]; // 4 x 3
        let mut v2 = [0u8; 16];
        let mut v3 = [0u8; 16];
        lay_out_int8_weights(WeightLayout::PairedWords, &rows, 3, 4, &mut v2);
        lay_out_int8_weights(WeightLayout::FoldedPairs, &rows, 3, 4, &mut v3);
        for (h2, h3) in v2.chunks_exact(2).zip(v3.chunks_exact(2)) {
            assert_eq!(fold_halfword(h2[0] as i8, h2[1] as i8), [h3[0], h3[1]]);
        }
        // Row 1's weight of input 0 (-4 over row 0's 1: no borrow), row 3's of input 0
        // (10 over row 2's -7: borrow, 9), rows 0 and 1 of the padding input 3 (0).
        assert_eq!(v3[1] as i8, -4);
        assert_eq!((v3[4] as i8, v3[5] as i8), (-7, 9));
        assert_eq!(&v3[10..12], &[0, 0]);
    }

    #[test]
    fn alignment_padding_puts_weights_on_a_word() {
        for offset in 0..64 {
            for len in [0, 1, 127, 128, 3200, 16383, 16384, 1 << 21] {
                let pad = alignment_padding(offset, len);
                let varint = postcard::to_slice(&(len as u32), &mut [0u8; 8])
                    .unwrap()
                    .len();
                assert!(pad < WEIGHT_ALIGN);
                assert_eq!(
                    (offset + 1 + pad + varint) % WEIGHT_ALIGN,
                    0,
                    "{offset} {len}"
                );
                let field = alignment_field(3, offset, len);
                assert_eq!(field.len(), 1 + pad);
                assert_eq!(field[0] as usize, pad);
                assert!(field[1..].iter().all(|&b| b == 0));
                assert!(alignment_field(2, offset, len).is_empty());
            }
        }
    }
}

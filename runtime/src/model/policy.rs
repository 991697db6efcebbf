//! [`Policy`]: a validated, borrowed view of a model blob, and its inference.

use super::error::{Field, LoadError};
use super::format::{
    self, Activation, Header, LayerRecord, Quantization, WeightLayout, ACT_FRAC_BITS, BIAS_LIMIT,
    CRC_LEN, MAGIC, MULT_RANGE, SCALE_LIMIT, SHIFT_RANGE, SUPPORTED_VERSIONS, WEIGHT_ALIGN,
};
use super::kernels;
use super::{MAX_LAYERS, MAX_WIDTH};
use crate::action::{Action, ACTION_DIM};
use crate::kinematics::clamp_unit;
use crate::observation::{input_dim, Observation, ENCODER_VERSION, OBS_DIM};

const _: () = assert!(ACTION_DIM <= MAX_WIDTH);
/// Activation buffer length: the widest input (the observation) or hidden layer.
const BUF: usize = if OBS_DIM > MAX_WIDTH {
    OBS_DIM
} else {
    MAX_WIDTH
};
const _: () = assert!(BUF % 2 == 0);
// Every input width a blob can declare is its encoder version's, and each fits the buffers
// (the input is not bounded by MAX_WIDTH; see its docs).
const _: () = {
    let mut v = 1;
    while v <= ENCODER_VERSION {
        match input_dim(v) {
            Some(w) => assert!(w <= BUF),
            None => panic!("a version below ENCODER_VERSION without a layout"),
        }
        v += 1;
    }
};
// The paired int8 path keeps activations as whole pairs.
const _: () = assert!(MAX_WIDTH % 2 == 0);

/// A loaded policy: the blob's bytes, borrowed (in flash on the MCU) and fully validated.
///
/// Construct it with [`Policy::from_bytes`]; after that [`Policy::act`] cannot fail or
/// panic, runs a fixed sequence of operations for a given model (loops run over the
/// model's dimensions only, never over data values), and returns finite actions in
/// `[-1, 1]` for any observation, NaN and infinities included:
///
/// - each observation feature is sanitised first: NaN reads as 0, everything else is
///   clamped to `[-1, 1]` (every feature of [`crate::observation`] lies in that range, so
///   valid observations pass unchanged);
/// - the output is scaled by the header's action scaling and clamped to `[-1, 1]`.
///
/// The struct is small (a few slices per layer); the activation buffers live on the stack
/// during [`Policy::act`] (at most `2 * max(OBS_DIM, MAX_WIDTH)` words).
///
/// A blob trained against an older observation encoder reads the prefix of the
/// observation that its version defines (see [`crate::observation::input_dim`]).
#[derive(Clone, Copy, Debug)]
pub struct Policy<'a> {
    quantization: Quantization,
    encoder_version: u16,
    format_version: u16,
    layout: WeightLayout,
    n_layers: usize,
    dims: [usize; MAX_LAYERS + 1],
    layers: [LayerRecord<'a>; MAX_LAYERS],
    action_scale: [f32; ACTION_DIM],
    action_offset: [f32; ACTION_DIM],
}

/// Whether this build reads aligned-format weights with word-multiple loads, which fault on
/// a misaligned address (the ARMv7E-M kernel's `ldm`): such a build needs a version-3 blob
/// itself 4-byte aligned in memory ([`LoadError::EnvelopeMisaligned`]). Other builds read
/// any address.
const NEEDS_ALIGNED_BLOB: bool = cfg!(uavm_smlad);

/// Reads the fixed envelope: magic and format version (and, on a build that needs it, that
/// a version-3 blob lies 4-byte aligned in memory). Used by [`Policy::from_bytes`] and by
/// tools that describe a blob they may reject.
pub fn check_envelope(bytes: &[u8]) -> Result<(), LoadError> {
    envelope(bytes, NEEDS_ALIGNED_BLOB)
}

/// [`check_envelope`] for a build that does (`aligned`) or does not need version-3 blobs
/// aligned in memory.
fn envelope(bytes: &[u8], aligned: bool) -> Result<(), LoadError> {
    // magic (4) + version (>= 1 byte) + crc (4)
    if bytes.len() < MAGIC.len() + 1 + CRC_LEN {
        return Err(LoadError::EnvelopeTooShort { len: bytes.len() });
    }
    if bytes[..4] != MAGIC {
        return Err(LoadError::EnvelopeBadMagic);
    }
    match postcard::take_from_bytes::<u16>(&bytes[4..bytes.len() - CRC_LEN]) {
        Ok((v, _)) if SUPPORTED_VERSIONS.contains(&v) => {
            let misaligned = bytes.as_ptr() as usize % WEIGHT_ALIGN != 0;
            if aligned && format::has_alignment_field(v) && misaligned {
                return Err(LoadError::EnvelopeMisaligned);
            }
            Ok(())
        }
        Ok((found, _)) => Err(LoadError::EnvelopeUnsupportedVersion { found }),
        Err(_) => Err(LoadError::EnvelopeUnsupportedVersion { found: 0 }),
    }
}

/// Decodes the header of a blob without checking the checksum or anything after the
/// header (for `trainer inspect`). Returns the header and the rest of the body.
pub fn peek_header(bytes: &[u8]) -> Result<(Header, &[u8]), LoadError> {
    check_envelope(bytes)?;
    let body = &bytes[..bytes.len() - CRC_LEN];
    postcard::take_from_bytes::<Header>(body).map_err(|_| LoadError::HeaderMalformed)
}

/// The output stage of every blob: the network's outputs scaled by the header's action
/// scaling (`out * scale + offset`) and clamped by [`clamp_unit`] (NaN reads as 0).
/// [`Policy::act`] ends with it, and so does the trainer's deployed actor, so the two agree
/// on the last bits too (with the exporter's `scale = 1, offset = 0` this turns a -0.0
/// output into +0.0, which a bit-exact comparison sees).
///
/// Always inlined: on the MCU a call here costs instructions per inference
/// (`tools/mcu-check` counts them).
#[inline(always)]
pub fn scaled_action(
    out: &[f32; ACTION_DIM],
    scale: &[f32; ACTION_DIM],
    offset: &[f32; ACTION_DIM],
) -> Action {
    let mut a = [0.0f32; ACTION_DIM];
    for (i, v) in a.iter_mut().enumerate() {
        *v = clamp_unit(out[i] * scale[i] + offset[i]);
    }
    Action(a)
}

fn le_f32(c: &[u8]) -> f32 {
    f32::from_le_bytes([c[0], c[1], c[2], c[3]])
}

fn le_i32(c: &[u8]) -> i32 {
    i32::from_le_bytes([c[0], c[1], c[2], c[3]])
}

/// Whether `m * 2^-shift` equals the positive finite `scale` to 1e-6 relative:
/// `|m - scale * 2^shift| <= 1e-6 * scale * 2^shift`, decided exactly in integers (no
/// soft-float on the MCU). With `scale = mant * 2^e` (`mant < 2^24`) and `k = e + shift`
/// the two sides are `m * 2^-min(k, 0)` and `mant * 2^max(k, 0)`. With `m` in
/// `[2^30, 2^31)` a match needs `k` in 6..=8 for a normal scale and at most 31 for a
/// subnormal one, so any `|k| > 32` is a mismatch (and keeps both sides below 2^64).
fn multiplier_matches(m: i32, shift: u8, scale: f32) -> bool {
    let bits = scale.to_bits();
    let exp = ((bits >> 23) & 0xff) as i32;
    let mant = (bits & 0x7f_ffff) as u64 | if exp == 0 { 0 } else { 1 << 23 };
    let k = exp.max(1) - 150 + shift as i32;
    if !(-32..=32).contains(&k) || m <= 0 {
        return false;
    }
    let (a, b) = if k >= 0 {
        (m as u64, mant << k)
    } else {
        ((m as u64) << -k, mant)
    };
    a.abs_diff(b).checked_mul(1_000_000).is_some_and(|d| d <= b)
}

/// The byte index of the first int8 weight out of range (-128) or of the first non-zero
/// padding weight (odd widths of the paired layouts), if any. A
/// [`WeightLayout::FoldedPairs`] weight is read through its half-word (an odd row's byte
/// alone is not its weight).
fn first_bad_weight(
    w: &[u8],
    layout: WeightLayout,
    inputs: usize,
    outputs: usize,
) -> Option<usize> {
    // Only odd widths leave padding in the paired layouts.
    let padded = layout != WeightLayout::RowBlocks && (inputs % 2 == 1 || outputs % 2 == 1);
    let bad = |i: usize, v: i8| {
        v == i8::MIN || (padded && v != 0 && format::paired_word_is_padding(i, inputs, outputs))
    };
    if layout == WeightLayout::FoldedPairs {
        w.chunks_exact(2).enumerate().find_map(|(k, h)| {
            let (even, odd) = format::unfold_halfword([h[0], h[1]]);
            let i = 2 * k;
            if bad(i, even) {
                Some(i)
            } else if bad(i + 1, odd) {
                Some(i + 1)
            } else {
                None
            }
        })
    } else {
        w.iter().enumerate().position(|(i, &b)| bad(i, b as i8))
    }
}

fn validate_layer(
    layer: u8,
    rec: &LayerRecord<'_>,
    q: Quantization,
    layout: WeightLayout,
    inputs: usize,
    outputs: usize,
    hidden: bool,
) -> Result<(), LoadError> {
    let size = |field: Field, got: usize, want: usize| {
        if got == want {
            Ok(())
        } else {
            Err(LoadError::LayerFieldSize { layer, field })
        }
    };
    let value = |field: Field, channel: usize| LoadError::LayerValue {
        layer,
        field,
        channel: channel as u16,
    };
    match q {
        Quantization::F32 => {
            size(Field::Weights, rec.weights.len(), 4 * inputs * outputs)?;
            size(Field::Bias, rec.bias.len(), 4 * outputs)?;
            size(Field::Scales, rec.scales.len(), 0)?;
            size(Field::Multipliers, rec.multipliers.len(), 0)?;
            size(Field::Shifts, rec.shifts.len(), 0)?;
            for (o, row) in rec.weights.chunks_exact(4 * inputs).enumerate() {
                if row.chunks_exact(4).any(|c| !le_f32(c).is_finite()) {
                    return Err(value(Field::Weights, o));
                }
            }
            for (o, c) in rec.bias.chunks_exact(4).enumerate() {
                if !le_f32(c).is_finite() {
                    return Err(value(Field::Bias, o));
                }
            }
        }
        Quantization::Int8 => {
            let n_weights = format::int8_weights_len(layout, inputs, outputs);
            size(Field::Weights, rec.weights.len(), n_weights)?;
            size(Field::Bias, rec.bias.len(), 4 * outputs)?;
            size(Field::Scales, rec.scales.len(), 4 * outputs)?;
            let req = if hidden { outputs } else { 0 };
            size(Field::Multipliers, rec.multipliers.len(), 4 * req)?;
            size(Field::Shifts, rec.shifts.len(), req)?;
            if let Some(i) = first_bad_weight(rec.weights, layout, inputs, outputs) {
                let row = format::int8_weight_row(layout, i, inputs, outputs);
                return Err(value(Field::Weights, row));
            }
            for (o, c) in rec.bias.chunks_exact(4).enumerate() {
                let b = le_i32(c);
                if !(-BIAS_LIMIT..=BIAS_LIMIT).contains(&b) {
                    return Err(value(Field::Bias, o));
                }
            }
            for (o, c) in rec.scales.chunks_exact(4).enumerate() {
                let s = le_f32(c);
                // NaN fails both comparisons.
                if !(s > 0.0 && s <= SCALE_LIMIT) {
                    return Err(value(Field::Scales, o));
                }
            }
            let channels = rec
                .multipliers
                .chunks_exact(4)
                .zip(rec.shifts)
                .zip(rec.scales.chunks_exact(4));
            for (o, ((m, &sh), s)) in channels.enumerate() {
                let m = le_i32(m);
                if !(MULT_RANGE.0..=MULT_RANGE.1).contains(&m) {
                    return Err(value(Field::Multipliers, o));
                }
                if !(SHIFT_RANGE.0..=SHIFT_RANGE.1).contains(&sh) {
                    return Err(value(Field::Shifts, o));
                }
                if !multiplier_matches(m, sh, le_f32(s)) {
                    return Err(value(Field::Multipliers, o));
                }
            }
        }
    }
    Ok(())
}

impl<'a> Policy<'a> {
    /// Validates a blob and returns the policy it holds, borrowing `bytes`.
    ///
    /// Checks, in this order (the first failure is returned): length, magic, format
    /// version, CRC-32 of the body, header decoding, encoder version, activation format,
    /// input and output widths, layer count and widths against [`MAX_LAYERS`] and
    /// [`MAX_WIDTH`], action scaling, then per layer: decoding, field sizes and value
    /// ranges; finally that no bytes are left before the checksum.
    ///
    /// ```
    /// use runtime::model::{LoadError, Policy};
    /// assert_eq!(Policy::from_bytes(b"UAVM").unwrap_err(), LoadError::EnvelopeTooShort { len: 4 });
    /// assert_eq!(Policy::from_bytes(b"not a model").unwrap_err(), LoadError::EnvelopeBadMagic);
    /// ```
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Policy<'a>, LoadError> {
        check_envelope(bytes)?;
        let (stored, computed) =
            format::checksum_verdict(bytes).ok_or(LoadError::EnvelopeTooShort { len: 0 })?;
        if stored != computed {
            return Err(LoadError::EnvelopeChecksum { stored, computed });
        }
        let body = &bytes[..bytes.len() - CRC_LEN];
        let (h, mut rest) =
            postcard::take_from_bytes::<Header>(body).map_err(|_| LoadError::HeaderMalformed)?;
        // The envelope read the same version bytes; a header that decodes them differently
        // is malformed.
        let layout =
            WeightLayout::of_version(h.format_version).ok_or(LoadError::HeaderMalformed)?;
        let Some(obs_width) = input_dim(h.encoder_version) else {
            return Err(LoadError::HeaderEncoderVersion {
                found: h.encoder_version,
                expected: ENCODER_VERSION,
            });
        };
        let Activation::Tanh = h.hidden_activation;
        if h.activation_frac_bits != ACT_FRAC_BITS {
            return Err(LoadError::HeaderActivationBits {
                found: h.activation_frac_bits,
            });
        }
        let n_layers = h.dims.len().saturating_sub(1);
        if n_layers == 0 || n_layers > MAX_LAYERS {
            return Err(LoadError::CapacityLayers { found: n_layers });
        }
        if h.dims[0] as usize != obs_width {
            return Err(LoadError::HeaderInputWidth {
                found: h.dims[0],
                expected: obs_width as u16,
            });
        }
        if h.dims[n_layers] as usize != ACTION_DIM {
            return Err(LoadError::HeaderOutputWidth {
                found: h.dims[n_layers],
            });
        }
        let mut dims = [0usize; MAX_LAYERS + 1];
        dims[0] = obs_width;
        for (k, (d, &w)) in dims.iter_mut().zip(h.dims.iter()).enumerate().skip(1) {
            if w == 0 || w as usize > MAX_WIDTH {
                return Err(LoadError::CapacityWidth {
                    layer: (k - 1) as u8,
                    found: w,
                });
            }
            *d = w as usize;
        }
        for (i, (&s, &o)) in h.action_scale.iter().zip(&h.action_offset).enumerate() {
            if !(s.abs() <= SCALE_LIMIT && o.abs() <= SCALE_LIMIT) {
                return Err(LoadError::HeaderActionScaling { component: i as u8 });
            }
        }
        let mut layers = [LayerRecord::default(); MAX_LAYERS];
        let aligned = format::has_alignment_field(h.format_version);
        for k in 0..n_layers {
            let malformed = LoadError::LayerMalformed { layer: k as u8 };
            let start = bytes.len() - CRC_LEN - rest.len();
            let mut pad: &[u8] = &[];
            if aligned {
                (pad, rest) = postcard::take_from_bytes::<&[u8]>(rest).map_err(|_| malformed)?;
            }
            let (rec, r) =
                postcard::take_from_bytes::<LayerRecord<'a>>(rest).map_err(|_| malformed)?;
            if aligned
                && (pad.len() != format::alignment_padding(start, rec.weights.len())
                    || pad.iter().any(|&b| b != 0))
            {
                return Err(LoadError::LayerAlignment { layer: k as u8 });
            }
            validate_layer(
                k as u8,
                &rec,
                h.quantization,
                layout,
                dims[k],
                dims[k + 1],
                k + 1 < n_layers,
            )?;
            layers[k] = rec;
            rest = r;
        }
        if !rest.is_empty() {
            return Err(LoadError::TrailingBytes { count: rest.len() });
        }
        Ok(Policy {
            quantization: h.quantization,
            encoder_version: h.encoder_version,
            format_version: h.format_version,
            layout,
            n_layers,
            dims,
            layers,
            action_scale: h.action_scale,
            action_offset: h.action_offset,
        })
    }

    /// The action for an observation (see the type's docs for the guarantees).
    pub fn act(&self, obs: &Observation) -> Action {
        let out = match self.quantization {
            Quantization::F32 => self.forward_f32(obs),
            Quantization::Int8 => self.forward_int8(obs),
        };
        scaled_action(&out, &self.action_scale, &self.action_offset)
    }

    fn forward_f32(&self, obs: &Observation) -> [f32; ACTION_DIM] {
        let mut a = [0.0f32; BUF];
        let mut b = [0.0f32; BUF];
        for (x, &o) in a.iter_mut().zip(&obs.0[..self.dims[0]]) {
            *x = clamp_unit(o);
        }
        let (mut cur, mut next) = (&mut a, &mut b);
        for k in 0..self.n_layers {
            let (n_in, n_out) = (self.dims[k], self.dims[k + 1]);
            let l = &self.layers[k];
            let hidden = k + 1 < self.n_layers;
            kernels::dense_f32(l.weights, l.bias, &cur[..n_in], &mut next[..n_out], hidden);
            core::mem::swap(&mut cur, &mut next);
        }
        let mut out = [0.0f32; ACTION_DIM];
        out.copy_from_slice(&cur[..ACTION_DIM]);
        out
    }

    fn forward_int8(&self, obs: &Observation) -> [f32; ACTION_DIM] {
        let acc = match self.layout {
            WeightLayout::RowBlocks => self.accumulate_row_blocks(obs),
            WeightLayout::PairedWords => self.accumulate_paired(obs, kernels::matvec_i8_paired),
            WeightLayout::FoldedPairs => self.accumulate_paired(obs, kernels::matvec_i8_folded),
        };
        let l = &self.layers[self.n_layers - 1];
        let mut out = [0.0f32; ACTION_DIM];
        for ((o, &acc), s) in out.iter_mut().zip(acc.iter()).zip(l.scales.chunks_exact(4)) {
            *o = kernels::dequantize(acc, le_f32(s));
        }
        out
    }

    /// The int8 output layer's accumulators, version 2 or 3 layout (`matvec`, the version's
    /// kernel): activations travel as packed `i16` pairs.
    #[inline(always)]
    fn accumulate_paired(
        &self,
        obs: &Observation,
        matvec: kernels::PairedMatvec,
    ) -> [i32; ACTION_DIM] {
        let mut x = [0u32; BUF / 2];
        let mut acc = [0i32; MAX_WIDTH];
        let n_obs = self.dims[0];
        kernels::quantize_input_pairs(&obs.0[..n_obs], &mut x[..n_obs.div_ceil(2)]);
        for k in 0..self.n_layers {
            let (n_in, n_out) = (self.dims[k], self.dims[k + 1]);
            let l = &self.layers[k];
            let xs = &x[..n_in.div_ceil(2)];
            matvec(l.weights, l.bias, xs, &mut acc[..n_out]);
            if k + 1 < self.n_layers {
                let next = &mut x[..n_out.div_ceil(2)];
                kernels::requantize_tanh_pairs(l.multipliers, l.shifts, &acc[..n_out], next);
            }
        }
        let mut out = [0i32; ACTION_DIM];
        out.copy_from_slice(&acc[..ACTION_DIM]);
        out
    }

    /// The int8 output layer's accumulators, version 1 layout.
    fn accumulate_row_blocks(&self, obs: &Observation) -> [i32; ACTION_DIM] {
        let mut a = [0i32; BUF];
        let mut b = [0i32; BUF];
        for (x, &o) in a.iter_mut().zip(&obs.0[..self.dims[0]]) {
            *x = kernels::quantize_input(o);
        }
        let (mut cur, mut next) = (&mut a, &mut b);
        for k in 0..self.n_layers {
            let (n_in, n_out) = (self.dims[k], self.dims[k + 1]);
            let l = &self.layers[k];
            kernels::matvec_i8(l.weights, l.bias, &cur[..n_in], &mut next[..n_out]);
            if k + 1 < self.n_layers {
                kernels::requantize_tanh(l.multipliers, l.shifts, &mut next[..n_out]);
            }
            core::mem::swap(&mut cur, &mut next);
        }
        let mut out = [0i32; ACTION_DIM];
        out.copy_from_slice(&cur[..ACTION_DIM]);
        out
    }

    /// The storage and arithmetic of this policy.
    pub fn quantization(&self) -> Quantization {
        self.quantization
    }

    /// The observation encoder version the blob was trained against (its input is that
    /// version's prefix of the observation).
    pub fn encoder_version(&self) -> u16 {
        self.encoder_version
    }

    /// The blob's format version (one of [`SUPPORTED_VERSIONS`]).
    pub fn format_version(&self) -> u16 {
        self.format_version
    }

    /// Layer widths, input first (`n_layers + 1` entries).
    pub fn dims(&self) -> &[usize] {
        &self.dims[..=self.n_layers]
    }

    /// Multiply-accumulates per inference (sum of `inputs * outputs` over the layers).
    pub fn macs(&self) -> usize {
        self.dims().windows(2).map(|w| w[0] * w[1]).sum()
    }

    /// Action scaling `(scale, offset)` from the header.
    pub fn action_scaling(&self) -> ([f32; ACTION_DIM], [f32; ACTION_DIM]) {
        (self.action_scale, self.action_offset)
    }
}

#[cfg(test)]
mod tests {
    use super::{envelope, multiplier_matches};
    use crate::model::LoadError;

    #[test]
    fn a_build_that_reads_words_refuses_a_misaligned_version_3_blob() {
        /// Word-aligned bytes.
        #[repr(align(4))]
        struct Aligned([u8; 32]);
        let mut a = Aligned([0; 32]);
        let bytes = &mut a.0;
        // Only the envelope matters here: magic, a version byte, then anything.
        bytes[..5].copy_from_slice(b"UAVM\x03");
        assert_eq!(envelope(&bytes[..16], true), Ok(()));
        bytes.copy_within(0..16, 1);
        assert_eq!(
            envelope(&bytes[1..17], true),
            Err(LoadError::EnvelopeMisaligned)
        );
        assert_eq!(envelope(&bytes[1..17], false), Ok(()));
        // Versions 1 and 2 are read by bytes: any address.
        bytes[5] = 2;
        assert_eq!(envelope(&bytes[1..17], true), Ok(()));
    }

    /// The float definition the integer check implements.
    fn by_f64(m: i32, shift: u8, scale: f32) -> bool {
        ((m as f64 * 2f64.powi(-(shift as i32))) / scale as f64 - 1.0).abs() <= 1e-6
    }

    #[test]
    fn multiplier_check_golden() {
        // 0.01 = 1374389535 * 2^-37 (to 3e-10).
        assert!(multiplier_matches(1_374_389_535, 37, 0.01));
        assert!(!multiplier_matches(1_374_389_535, 38, 0.01));
        // 0.01 in f32 is 10737418 * 2^-30 = 1374389504 * 2^-37, and 1e-6 of that is 1374.4
        // multiplier steps: 1374 off passes, 1375 off fails, either way.
        assert!(multiplier_matches(1_374_389_504 + 1374, 37, 0.01));
        assert!(!multiplier_matches(1_374_389_504 + 1375, 37, 0.01));
        assert!(multiplier_matches(1_374_389_504 - 1374, 37, 0.01));
        assert!(!multiplier_matches(1_374_389_504 - 1375, 37, 0.01));
        // 2^-3 exactly: m = 2^30 at shift 33.
        assert!(multiplier_matches(1 << 30, 33, 0.125));
        assert!(!multiplier_matches(1 << 30, 33, f32::from_bits(1)));
    }

    #[test]
    fn multiplier_check_agrees_with_the_float_definition() {
        let mut st = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..200_000u32 {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            let shift = 32 + (st % 32) as u8;
            let scale = f32::from_bits(((st >> 8) as u32 % 0x4970_0000).max(1));
            // Half the cases near the exact multiplier, half arbitrary.
            let exact = (scale as f64 * 2f64.powi(shift as i32)).round();
            let m = if i % 2 == 0 && exact < 2.1e9 {
                (exact as i64 + ((st >> 40) % 4001) as i64 - 2000).clamp(1, i32::MAX as i64) as i32
            } else {
                ((st >> 33) as i32).max(1)
            };
            let (got, want) = (multiplier_matches(m, shift, scale), by_f64(m, shift, scale));
            // The float definition rounds; disagreeing exactly at the boundary is allowed.
            if got != want {
                let rel = (m as f64 * 2f64.powi(-(shift as i32))) / scale as f64 - 1.0;
                assert!(
                    (rel.abs() - 1e-6).abs() < 1e-12,
                    "m {m} shift {shift} scale {scale}"
                );
            }
        }
    }
}

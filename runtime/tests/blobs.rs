//! Model blobs at the boundary: shipped blobs load; every single-bit flip, every truncation
//! and every hand-made malformed blob is rejected with the documented `LoadError`, and
//! nothing panics. Arbitrary and mutated bytes (with a repaired checksum, so they reach the
//! header and layer checks) are fed to `from_bytes` by proptest with a large case count.

use proptest::prelude::*;
use runtime::model::format::{self, Header, LayerRecord, WeightLayout, ACT_FRAC_BITS};
use runtime::model::{Activation, Field, LoadError, Policy, Quantization, MAX_WIDTH};
use runtime::{Observation, ENCODER_VERSION, OBS_DIM};

/// Blobs written by `trainer export --synthetic` (trainer's tests check that the exporter
/// still produces exactly these bytes): format version 1 (the first three), 2 and 3.
const SHIPPED: [(&str, &[u8]); 7] = [
    (
        "synthetic-64-32-int8",
        include_bytes!("data/synthetic-64-32-int8.bin"),
    ),
    (
        "synthetic-48-48-int8",
        include_bytes!("data/synthetic-48-48-int8.bin"),
    ),
    (
        "synthetic-16-f32",
        include_bytes!("data/synthetic-16-f32.bin"),
    ),
    (
        "synthetic-64-32-int8-v2",
        include_bytes!("data/synthetic-64-32-int8-v2.bin"),
    ),
    (
        "synthetic-63-33-int8-v2",
        include_bytes!("data/synthetic-63-33-int8-v2.bin"),
    ),
    (
        "synthetic-64-32-int8-v3",
        include_bytes!("data/synthetic-64-32-int8-v3.bin"),
    ),
    (
        "synthetic-63-33-int8-v3",
        include_bytes!("data/synthetic-63-33-int8-v3.bin"),
    ),
];

fn with_crc(mut body: Vec<u8>) -> Vec<u8> {
    let crc = format::crc32(&body);
    body.extend(crc.to_le_bytes());
    body
}

fn ser<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut buf = vec![0u8; 1 << 16];
    let n = postcard::to_slice(v, &mut buf).unwrap().len();
    buf.truncate(n);
    buf
}

/// A header of an observation-encoder-1 blob (50 inputs, the prefix of the current
/// observation), as most hand-made blobs here are; [`header_v`] for another version.
fn header(q: Quantization, dims: &[u16]) -> Header {
    header_v(1, q, dims)
}

fn header_v(encoder_version: u16, q: Quantization, dims: &[u16]) -> Header {
    Header {
        magic: format::MAGIC,
        format_version: format::FORMAT_VERSION,
        encoder_version,
        quantization: q,
        hidden_activation: Activation::Tanh,
        activation_frac_bits: ACT_FRAC_BITS,
        dims: heapless::Vec::from_slice(dims).unwrap(),
        action_scale: [1.0; 4],
        action_offset: [0.0; 4],
    }
}

/// Owned fields of one int8 layer (weights 1, bias 0, scale 0.01, requant for hidden).
struct Int8Layer {
    w: Vec<u8>,
    b: Vec<u8>,
    s: Vec<u8>,
    m: Vec<u8>,
    sh: Vec<u8>,
}

/// The weight layout of `format::FORMAT_VERSION`, which [`header`] writes.
const LAYOUT: WeightLayout = WeightLayout::FoldedPairs;

/// Appends a layer record to `body` as `format::FORMAT_VERSION` writes it (after its
/// alignment field).
fn push_record(body: &mut Vec<u8>, rec: &LayerRecord<'_>) {
    let field = format::alignment_field(format::FORMAT_VERSION, body.len(), rec.weights.len());
    body.extend(&field);
    body.extend(ser(rec));
}

fn int8_layer(inputs: usize, outputs: usize, hidden: bool) -> Int8Layer {
    let scale = 0.01f32; // = 1374389535 * 2^-37
    let mut w = vec![0u8; format::int8_weights_len(LAYOUT, inputs, outputs)];
    format::lay_out_int8_weights(LAYOUT, &vec![1; inputs * outputs], inputs, outputs, &mut w);
    Int8Layer {
        w,
        b: vec![0u8; 4 * outputs],
        s: (0..outputs).flat_map(|_| scale.to_le_bytes()).collect(),
        m: if hidden {
            (0..outputs)
                .flat_map(|_| 1_374_389_535i32.to_le_bytes())
                .collect()
        } else {
            vec![]
        },
        sh: if hidden { vec![37; outputs] } else { vec![] },
    }
}

impl Int8Layer {
    fn record(&self) -> LayerRecord<'_> {
        LayerRecord {
            weights: &self.w,
            bias: &self.b,
            scales: &self.s,
            multipliers: &self.m,
            shifts: &self.sh,
        }
    }
}

/// A hand-assembled int8 blob with the given dims (all layers well formed).
fn int8_blob(dims: &[u16], h: Header) -> Vec<u8> {
    let mut body = ser(&h);
    let n = dims.len() - 1;
    for k in 0..n {
        let l = int8_layer(dims[k] as usize, dims[k + 1] as usize, k + 1 < n);
        push_record(&mut body, &l.record());
    }
    with_crc(body)
}

fn probe_observations() -> Vec<Observation> {
    let mut v = vec![Observation::default()];
    for fill in [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e30,
        -1.0,
        1.0,
        0.5,
    ] {
        v.push(Observation([fill; OBS_DIM]));
    }
    let mut ramp = [0.0f32; OBS_DIM];
    for (i, x) in ramp.iter_mut().enumerate() {
        *x = (i as f32 / OBS_DIM as f32) * 2.0 - 1.0;
    }
    v.push(Observation(ramp));
    v
}

fn assert_unit_actions(p: &Policy<'_>) {
    for o in probe_observations() {
        for a in p.act(&o).0 {
            assert!(a.is_finite() && (-1.0..=1.0).contains(&a), "{a}");
        }
    }
}

#[test]
fn shipped_blobs_load_and_act_in_range() {
    for (name, blob) in SHIPPED {
        let p = Policy::from_bytes(blob).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Observation encoder 1 blobs (50 inputs): older blobs keep loading.
        assert_eq!((p.encoder_version(), p.dims()[0]), (1, 50), "{name}");
        assert!(blob.len() <= 8192, "{name}: {} bytes", blob.len());
        assert_unit_actions(&p);
    }
}

#[test]
fn every_single_bit_flip_is_rejected() {
    for (name, blob) in SHIPPED {
        let mut b = blob.to_vec();
        for i in 0..b.len() {
            for bit in 0..8 {
                b[i] ^= 1 << bit;
                assert!(
                    Policy::from_bytes(&b).is_err(),
                    "{name}: flip of byte {i} bit {bit} accepted"
                );
                b[i] ^= 1 << bit;
            }
        }
        assert!(Policy::from_bytes(&b).is_ok());
    }
}

#[test]
fn every_truncation_and_extension_is_rejected() {
    for (name, blob) in SHIPPED {
        for len in 0..blob.len() {
            assert!(
                Policy::from_bytes(&blob[..len]).is_err(),
                "{name}: truncation to {len} accepted"
            );
        }
        let mut longer = blob.to_vec();
        longer.push(0);
        assert!(Policy::from_bytes(&longer).is_err());
    }
}

#[test]
fn envelope_errors_by_phase() {
    assert_eq!(
        Policy::from_bytes(b"").unwrap_err(),
        LoadError::EnvelopeTooShort { len: 0 }
    );
    assert_eq!(
        Policy::from_bytes(b"PK\x03\x04 a zip file").unwrap_err(),
        LoadError::EnvelopeBadMagic
    );
    let blob = SHIPPED[0].1;
    let mut v4 = blob.to_vec();
    v4[4] = 4; // format version 4
    assert_eq!(
        Policy::from_bytes(&v4).unwrap_err(),
        LoadError::EnvelopeUnsupportedVersion { found: 4 }
    );
    assert_eq!(
        LoadError::EnvelopeUnsupportedVersion { found: 4 }.to_string(),
        "envelope: format version 4 is not supported (this runtime reads 1 to 3)"
    );
    let mut bad = blob.to_vec();
    let last = bad.len() - 1;
    bad[last] ^= 0x80;
    assert!(matches!(
        Policy::from_bytes(&bad).unwrap_err(),
        LoadError::EnvelopeChecksum { .. }
    ));
}

#[test]
fn hand_made_blob_is_accepted_and_computes_the_documented_value() {
    // 50 -> 4, int8, all weights 1 with scale 0.01, bias 0: out = 0.01 * sum(x) for
    // Q4.12 inputs, so x = 0.5 everywhere gives 0.01 * 50 * 0.5 = 0.25.
    let blob = int8_blob(&[50, 4], header(Quantization::Int8, &[50, 4]));
    let p = Policy::from_bytes(&blob).unwrap();
    let a = p.act(&Observation([0.5; OBS_DIM]));
    for v in a.0 {
        assert!((v - 0.25).abs() < 1e-6, "{v}");
    }
    // And one hidden layer: tanh(0.01 * 25) = 0.2449, then 0.01 * 4 * 0.2449 ~ 0.0098.
    let blob = int8_blob(&[50, 4, 4], header(Quantization::Int8, &[50, 4, 4]));
    let p = Policy::from_bytes(&blob).unwrap();
    let a = p.act(&Observation([0.5; OBS_DIM]));
    for v in a.0 {
        assert!((v - 0.01 * 4.0 * 0.25f32.tanh()).abs() < 1e-4, "{v}");
    }
}

#[test]
fn each_encoder_version_reads_its_prefix_of_the_observation() {
    // All weights 1, scale 0.01: out = 0.01 * the sum of the inputs the blob reads. The
    // observation holds 0.5 in version 1's 50 features, 0.75 in version 2's other 72 and
    // 0.25 in version 3's other 36 and 0.5 in version 4's other 2 (0.25, 0.79, 0.88 and
    // 0.89: below the action clip at 1).
    let mut o = [0.75f32; OBS_DIM];
    o[..50].fill(0.5);
    o[122..158].fill(0.25);
    o[158..].fill(0.5);
    let o = Observation(o);
    let q = Quantization::Int8;
    let b1 = int8_blob(&[50, 4], header_v(1, q, &[50, 4]));
    let v1 = Policy::from_bytes(&b1).unwrap();
    assert_eq!((v1.encoder_version(), v1.dims()[0]), (1, 50));
    let b2 = int8_blob(&[122, 4], header_v(2, q, &[122, 4]));
    let v2 = Policy::from_bytes(&b2).unwrap();
    assert_eq!((v2.encoder_version(), v2.dims()[0]), (2, 122));
    let b3 = int8_blob(&[158, 4], header_v(3, q, &[158, 4]));
    let v3 = Policy::from_bytes(&b3).unwrap();
    assert_eq!((v3.encoder_version(), v3.dims()[0]), (3, 158));
    assert_eq!(OBS_DIM, 160);
    let d = OBS_DIM as u16;
    let b4 = int8_blob(&[d, 4], header_v(4, q, &[d, 4]));
    let v4 = Policy::from_bytes(&b4).unwrap();
    assert_eq!((v4.encoder_version(), v4.dims()[0]), (4, OBS_DIM));
    // 0.75, 0.5 and 0.25 are exact in Q4.12.
    let want2 = 0.01 * (25.0 + 72.0 * 0.75);
    let want3 = want2 + 0.01 * 36.0 * 0.25;
    let want4 = want3 + 0.01 * 2.0 * 0.5;
    let acts = v1.act(&o).0.into_iter().zip(v2.act(&o).0).zip(v3.act(&o).0);
    for (((a1, a2), a3), a4) in acts.zip(v4.act(&o).0) {
        assert!((a1 - 0.25).abs() < 1e-6, "{a1}");
        assert!((a2 - want2).abs() < 1e-5, "{a2} against {want2}");
        assert!((a3 - want3).abs() < 1e-5, "{a3} against {want3}");
        assert!((a4 - want4).abs() < 1e-5, "{a4} against {want4}");
    }
}

#[test]
fn the_input_width_is_the_encoder_versions_not_bounded_by_max_width() {
    // The observation is wider than MAX_WIDTH: a blob reading all of it, with hidden
    // layers at MAX_WIDTH, loads and acts (int8: paired inputs, and f32); one more hidden
    // output is refused, by layer.
    let (d, w) = (OBS_DIM as u16, MAX_WIDTH as u16);
    const { assert!(OBS_DIM > MAX_WIDTH) };
    let q = Quantization::Int8;
    let dims = [d, w, w, 4];
    let blob = int8_blob(&dims, header_v(ENCODER_VERSION, q, &dims));
    let p = Policy::from_bytes(&blob).unwrap();
    assert_eq!(p.dims()[0], OBS_DIM);
    for o in probe_observations() {
        assert!(p.act(&o).0.iter().all(|a| a.is_finite() && a.abs() <= 1.0));
    }
    let f32_blob = with_crc({
        let h = header_v(ENCODER_VERSION, Quantization::F32, &[d, 4]);
        let mut body = ser(&h);
        let weights: Vec<u8> = (0..OBS_DIM * 4)
            .flat_map(|_| 0.01f32.to_le_bytes())
            .collect();
        let bias = vec![0u8; 16];
        push_record(
            &mut body,
            &LayerRecord {
                weights: &weights,
                bias: &bias,
                scales: &[],
                multipliers: &[],
                shifts: &[],
            },
        );
        body
    });
    let p = Policy::from_bytes(&f32_blob).unwrap();
    let a = p.act(&Observation([0.5; OBS_DIM]));
    let want = 0.01 * 0.5 * OBS_DIM as f32;
    assert!(a.0.iter().all(|&x| (x - want).abs() < 1e-4), "{a:?}");
    let wide = [d, w, w + 1, 4];
    assert_eq!(
        Policy::from_bytes(&int8_blob(&wide, header_v(ENCODER_VERSION, q, &wide))).unwrap_err(),
        LoadError::CapacityWidth {
            layer: 1,
            found: w + 1
        }
    );
}

#[test]
fn header_and_capacity_errors_by_phase() {
    let q = Quantization::Int8;
    let mut h = header(q, &[50, 4]);
    h.encoder_version = ENCODER_VERSION + 1;
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[50, 4], h)).unwrap_err(),
        LoadError::HeaderEncoderVersion {
            found: ENCODER_VERSION + 1,
            expected: ENCODER_VERSION
        }
    );
    let mut h = header(q, &[50, 4]);
    h.activation_frac_bits = 8;
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[50, 4], h)).unwrap_err(),
        LoadError::HeaderActivationBits { found: 8 }
    );
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[49, 4], header(q, &[49, 4]))).unwrap_err(),
        LoadError::HeaderInputWidth {
            found: 49,
            expected: 50
        }
    );
    // A version-2 header with version 1's width, a version-3 one with version 2's, a
    // version-4 one with version 3's.
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[50, 4], header_v(2, q, &[50, 4]))).unwrap_err(),
        LoadError::HeaderInputWidth {
            found: 50,
            expected: 122
        }
    );
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[122, 4], header_v(3, q, &[122, 4]))).unwrap_err(),
        LoadError::HeaderInputWidth {
            found: 122,
            expected: 158
        }
    );
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[158, 4], header_v(4, q, &[158, 4]))).unwrap_err(),
        LoadError::HeaderInputWidth {
            found: 158,
            expected: OBS_DIM as u16
        }
    );
    let mut h = header(q, &[50, 4]);
    h.encoder_version = 0;
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[50, 4], h)).unwrap_err(),
        LoadError::HeaderEncoderVersion {
            found: 0,
            expected: ENCODER_VERSION
        }
    );
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[50, 3], header(q, &[50, 3]))).unwrap_err(),
        LoadError::HeaderOutputWidth { found: 3 }
    );
    let deep = [50, 8, 8, 8, 8, 4];
    assert_eq!(
        Policy::from_bytes(&int8_blob(&deep, header(q, &deep))).unwrap_err(),
        LoadError::CapacityLayers { found: 5 }
    );
    let wide = [50, MAX_WIDTH as u16 + 1, 4];
    assert_eq!(
        Policy::from_bytes(&int8_blob(&wide, header(q, &wide))).unwrap_err(),
        LoadError::CapacityWidth {
            layer: 0,
            found: MAX_WIDTH as u16 + 1
        }
    );
    let zero = [50, 0, 4];
    assert_eq!(
        Policy::from_bytes(&int8_blob(&zero, header(q, &zero))).unwrap_err(),
        LoadError::CapacityWidth { layer: 0, found: 0 }
    );
    let mut h = header(q, &[50, 4]);
    h.action_scale[2] = f32::NAN;
    assert_eq!(
        Policy::from_bytes(&int8_blob(&[50, 4], h)).unwrap_err(),
        LoadError::HeaderActionScaling { component: 2 }
    );
    // Widest supported shape: three hidden layers of MAX_WIDTH.
    let max = [50, 64, 64, 64, 4];
    let blob = int8_blob(&max, header(q, &max));
    let p = Policy::from_bytes(&blob).unwrap();
    assert_eq!(p.macs(), 50 * 64 + 2 * 64 * 64 + 64 * 4);
    assert_unit_actions(&p);
}

#[test]
fn layer_errors_by_phase() {
    let q = Quantization::Int8;
    let dims = [50u16, 8, 4];
    let build = |edit: &dyn Fn(&mut Int8Layer)| {
        let mut body = ser(&header(q, &dims));
        let mut l0 = int8_layer(50, 8, true);
        edit(&mut l0);
        push_record(&mut body, &l0.record());
        push_record(&mut body, &int8_layer(8, 4, false).record());
        with_crc(body)
    };
    let err = |edit: &dyn Fn(&mut Int8Layer)| Policy::from_bytes(&build(edit)).unwrap_err();
    assert!(Policy::from_bytes(&build(&|_| {})).is_ok());
    assert_eq!(
        err(&|l| {
            l.w.pop();
        }),
        LoadError::LayerFieldSize {
            layer: 0,
            field: Field::Weights
        }
    );
    assert_eq!(
        err(&|l| l.w[format::int8_weight_index(LAYOUT, 5, 3, 50, 8)] = 0x80),
        LoadError::LayerValue {
            layer: 0,
            field: Field::Weights,
            channel: 5
        }
    );
    assert_eq!(
        err(&|l| l.b[4..8].copy_from_slice(&((1 << 30) + 1i32).to_le_bytes())),
        LoadError::LayerValue {
            layer: 0,
            field: Field::Bias,
            channel: 1
        }
    );
    for bad in [f32::NAN, 0.0, -0.01, f32::INFINITY] {
        assert_eq!(
            err(&|l| l.s[8..12].copy_from_slice(&bad.to_le_bytes())),
            LoadError::LayerValue {
                layer: 0,
                field: Field::Scales,
                channel: 2
            }
        );
    }
    assert_eq!(
        err(&|l| l.m[0..4].copy_from_slice(&1000i32.to_le_bytes())),
        LoadError::LayerValue {
            layer: 0,
            field: Field::Multipliers,
            channel: 0
        }
    );
    assert_eq!(
        err(&|l| l.sh[7] = 64),
        LoadError::LayerValue {
            layer: 0,
            field: Field::Shifts,
            channel: 7
        }
    );
    // A multiplier that is in range but does not match the scale.
    assert_eq!(
        err(&|l| l.sh[7] = 38),
        LoadError::LayerValue {
            layer: 0,
            field: Field::Multipliers,
            channel: 7
        }
    );
    // A padding byte of the paired layout that is not 0 (7 rows: row 7 is padding and
    // reports as channel 7).
    let odd = [50u16, 7, 4];
    let mut body = ser(&header(q, &odd));
    let mut l0 = int8_layer(50, 7, true);
    let pad = (0..l0.w.len())
        .find(|&i| format::paired_word_is_padding(i, 50, 7))
        .unwrap();
    assert_eq!(format::int8_weight_row(LAYOUT, pad, 50, 7), 7);
    l0.w[pad] = 1;
    push_record(&mut body, &l0.record());
    push_record(&mut body, &int8_layer(7, 4, false).record());
    assert_eq!(
        Policy::from_bytes(&with_crc(body)).unwrap_err(),
        LoadError::LayerValue {
            layer: 0,
            field: Field::Weights,
            channel: 7
        }
    );
    assert!(Policy::from_bytes(&int8_blob(&odd, header(q, &odd))).is_ok());
    // Trailing bytes inside the checksummed body.
    let mut body = ser(&header(q, &[50, 4]));
    push_record(&mut body, &int8_layer(50, 4, false).record());
    body.push(0);
    assert_eq!(
        Policy::from_bytes(&with_crc(body)).unwrap_err(),
        LoadError::TrailingBytes { count: 1 }
    );
    // A missing layer.
    let body = ser(&header(q, &[50, 8, 4]));
    assert_eq!(
        Policy::from_bytes(&with_crc(body)).unwrap_err(),
        LoadError::LayerMalformed { layer: 0 }
    );
}

#[test]
fn version_3_aligns_every_layers_weights_and_rejects_other_padding() {
    let q = Quantization::Int8;
    for dims in [[50u16, 8, 4], [50, 7, 4], [158, 64, 4]] {
        let h = header_v(if dims[0] == 50 { 1 } else { 3 }, q, &dims);
        let blob = int8_blob(&dims, h.clone());
        assert!(Policy::from_bytes(&blob).is_ok(), "{dims:?}");
        // Each record's weights start on a 4-byte boundary of the blob.
        let mut off = ser(&h).len();
        for k in 0..2 {
            let l = int8_layer(dims[k] as usize, dims[k + 1] as usize, k == 0);
            let field = format::alignment_field(3, off, l.w.len());
            let rec = ser(&l.record());
            // The record opens with the weights' varint length (1 or 2 bytes here).
            let varint = if l.w.len() < 128 { 1 } else { 2 };
            assert_eq!(&rec[varint..varint + l.w.len()], &l.w[..]);
            let at = off + field.len() + varint;
            assert_eq!(at % format::WEIGHT_ALIGN, 0, "{dims:?} layer {k}");
            off += field.len() + rec.len();
        }
    }
    // One zero too many or too few, or a non-zero padding byte: LayerAlignment.
    let dims = [50u16, 8, 4];
    let build = |edit: &dyn Fn(&mut Vec<u8>)| {
        let mut body = ser(&header(q, &dims));
        let l0 = int8_layer(50, 8, true);
        let mut field = format::alignment_field(3, body.len(), l0.w.len()).to_vec();
        edit(&mut field);
        body.extend(field);
        body.extend(ser(&l0.record()));
        push_record(&mut body, &int8_layer(8, 4, false).record());
        with_crc(body)
    };
    assert!(Policy::from_bytes(&build(&|_| {})).is_ok());
    let grow = |f: &mut Vec<u8>| {
        f[0] += 1;
        f.push(0);
    };
    assert_eq!(
        Policy::from_bytes(&build(&grow)).unwrap_err(),
        LoadError::LayerAlignment { layer: 0 }
    );
    let nonzero = |f: &mut Vec<u8>| {
        if f.len() == 1 {
            f[0] = 1;
            f.push(7);
        } else {
            f[1] = 7;
        }
    };
    assert_eq!(
        Policy::from_bytes(&build(&nonzero)).unwrap_err(),
        LoadError::LayerAlignment { layer: 0 }
    );
}

#[test]
fn errors_display_as_one_line() {
    let errs = [
        LoadError::EnvelopeTooShort { len: 3 },
        LoadError::EnvelopeBadMagic,
        LoadError::EnvelopeMisaligned,
        LoadError::LayerAlignment { layer: 2 },
        LoadError::EnvelopeChecksum {
            stored: 1,
            computed: 2,
        },
        LoadError::CapacityWidth {
            layer: 1,
            found: 99,
        },
        LoadError::LayerValue {
            layer: 0,
            field: Field::Scales,
            channel: 3,
        },
    ];
    for e in errs {
        let s = e.to_string();
        assert!(!s.is_empty() && !s.contains('\n'), "{s}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = Policy::from_bytes(&bytes);
        for version in format::SUPPORTED_VERSIONS {
            let mut magic = b"UAVM".to_vec();
            magic.push(version as u8);
            magic.extend(&bytes);
            let _ = Policy::from_bytes(&with_crc(magic));
        }
    }

    #[test]
    fn mutated_blobs_with_repaired_checksum_never_panic(
        which in 0usize..SHIPPED.len(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let blob = SHIPPED[which].1;
        let mut body = blob[..blob.len() - 4].to_vec();
        for (i, v) in &edits {
            let i = i.index(body.len());
            body[i] = *v;
        }
        if truncate {
            body.truncate(cut.index(body.len()));
        }
        if let Ok(p) = Policy::from_bytes(&with_crc(body)) {
            // Whatever passes validation must still act safely.
            assert_unit_actions(&p);
        }
    }
}

//! The observation encoder's output, pinned bit for bit: a hash of [`encode`] over many
//! varied mission states (0 to 8 radars, suppressed or not, inside and outside threats and
//! the map, coinciding points, non-finite positions), taken over each encoder version's
//! prefix. A change to any feature of any version changes a hash; a refactor of the
//! encoder must leave all of them as they are. The states are drawn by a seeded generator
//! here and flown by a straight-line integrator of this file, so that the hashes depend
//! on the encoder (and the threat geometry it reads) only, not on the kinematics.

use runtime::observation::{bounds, encode_into, input_dim};
use runtime::threat::MAX_RADARS;
use runtime::{encode, MissionState, Observation, Suppression, ThreatMap, Uav, Vec2, OBS_DIM};

/// splitmix64: a tiny seeded generator, fixed here so the states never change.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        let u = (self.next() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * u
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    fn point(&mut self, lo: f32, hi: f32) -> Vec2 {
        Vec2::new(self.range(lo, hi), self.range(lo, hi))
    }
}

/// FNV-1a over the bits of `values`, continuing from `h`.
fn fnv(mut h: u64, values: &[f32]) -> u64 {
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// One varied mission state (`case` picks the special situations now and then).
fn state(r: &mut Rng, case: u64) -> MissionState {
    let target = r.point(10.0, 90.0);
    let mut threats = ThreatMap::new(target, r.range(5.0, 25.0)).unwrap();
    let radars = r.below(MAX_RADARS as u64 + 1) as usize;
    for _ in 0..radars {
        threats
            .push_radar(r.point(0.0, 100.0), r.range(2.0, 20.0))
            .unwrap();
    }
    let uav = |r: &mut Rng| Uav {
        pos: r.point(-5.0, 105.0),
        psi: r.range(-4.0, 4.0),
        speed_mps: r.range(40.0, 220.0),
    };
    let (mut recon, mut jammer) = (uav(r), uav(r));
    match case % 8 {
        // The jammer near a threat (suppressing it), the recon near another.
        1 | 2 => {
            let all = threats.all();
            let t = all[r.below(all.len() as u64) as usize];
            jammer.pos = t.centre + Vec2::new(r.range(-20.0, 20.0), r.range(-20.0, 20.0));
            let t = all[r.below(all.len() as u64) as usize];
            recon.pos = t.centre + Vec2::new(r.range(-25.0, 25.0), r.range(-25.0, 25.0));
        }
        // Coinciding points: zero-length bearings.
        3 => recon.pos = target,
        4 => jammer.pos = recon.pos,
        // Non-finite inputs (only on a terminal step in practice).
        5 if case % 5 == 0 => recon.pos.x = f32::NAN,
        5 if case % 5 == 1 => jammer.pos.y = f32::INFINITY,
        5 if case % 5 == 2 => recon.psi = f32::NAN,
        _ => {}
    }
    let mut m = MissionState::new(recon, jammer, target, threats);
    m.step = r.below(600) as u32;
    m.dwell = r.below(100) as u16;
    m.recon_track = r.below(8) as u16;
    m.jammer_track = r.below(8) as u16;
    if case % 7 == 6 {
        // Suppression bits as recorded, whatever the jammer's position.
        m.suppression = Suppression(r.below(1 << 9) as u16);
    }
    m
}

/// Moves both UAVs one straight-line decision with a random turn (not the kinematics: the
/// hashes must not move when the flight model does).
fn fly(r: &mut Rng, m: &mut MissionState) {
    for u in [&mut m.recon, &mut m.jammer] {
        u.psi += r.range(-0.8, 0.8);
        u.speed_mps = r.range(50.0, 200.0);
        u.pos = u.pos + Vec2::from_heading(u.psi) * (u.speed_mps * 0.004);
    }
    m.step += 1;
    m.dwell = (m.dwell + r.below(2) as u16).min(120);
    m.suppression = m.threats.suppression(m.jammer.pos);
    // The banks (version 4) follow from the headings, not from the generator: the states
    // of the older versions' hashes stay the ones they were recorded on.
    m.bank_rad = [(7.0 * m.recon.psi).sin(), (5.0 * m.jammer.psi).cos()];
}

/// The hash of each encoder version's prefix over every state, in version order.
fn hashes() -> ([u64; 4], Coverage) {
    let mut r = Rng(0x5eed_0b5e_7e57);
    let mut h = [FNV_OFFSET; 4];
    let mut c = Coverage::default();
    let mut reused = Observation([f32::MAX; OBS_DIM]);
    for case in 0..600u64 {
        let mut m = state(&mut r, case);
        for _ in 0..30 {
            let o = encode(&m);
            // The in-place encoder writes every feature, whatever the buffer held.
            encode_into(&m, &mut reused);
            assert_eq!(
                o.0.map(f32::to_bits),
                reused.0.map(f32::to_bits),
                "case {case}"
            );
            for (v, hv) in h.iter_mut().enumerate() {
                let width = input_dim(v as u16 + 1).unwrap();
                *hv = fnv(*hv, &o.0[..width]);
            }
            c.count(&m, &o);
            fly(&mut r, &mut m);
        }
    }
    (h, c)
}

/// How many of the hashed states show each situation the hashes must cover.
#[derive(Debug, Default)]
struct Coverage {
    states: usize,
    suppressed: usize,
    inside_a_threat: usize,
    full_map: usize,
    non_finite: usize,
}

impl Coverage {
    fn count(&mut self, m: &MissionState, o: &Observation) {
        self.states += 1;
        self.suppressed += (m.suppression.0 != 0) as usize;
        self.inside_a_threat += m.threats.exposes(m.recon.pos, m.suppression) as usize;
        self.full_map += (m.threats.all().len() == MAX_RADARS + 1) as usize;
        self.non_finite += o.0.iter().any(|x| !x.is_finite()) as usize;
    }
}

#[test]
fn encoder_output_is_bit_identical_to_the_recorded_hashes() {
    let (h, c) = hashes();
    assert_eq!(c.states, 18_000);
    for (what, k) in [
        ("suppressed", c.suppressed),
        ("inside a threat", c.inside_a_threat),
        ("eight radars", c.full_map),
        ("non-finite", c.non_finite),
    ] {
        assert!(k >= 300, "{what}: {k} of {c:?}");
    }
    // Version 3's hash moved once, with the clamp of the passages' direction to [-1, 1]
    // (it had read 1.0000001 in some states): 0x89f2_1c95_99ec_01bf before.
    let want: [u64; 4] = [
        0x33f2_62c7_a345_205f,
        0x71fe_a8fc_efe1_0815,
        0x65b4_135c_e9da_7923,
        0xa62b_9870_dfa2_5ada,
    ];
    assert_eq!(h, want, "{h:#018x?}");
}

#[test]
fn bounds_are_bit_identical_to_the_recorded_hash() {
    let b = bounds();
    let flat: Vec<f32> = b.iter().flat_map(|&(lo, hi)| [lo, hi]).collect();
    let h = fnv(FNV_OFFSET, &flat);
    assert_eq!(h, 0xfcad_3ec2_078f_3a25, "{h:#018x}");
}

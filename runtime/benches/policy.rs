//! ns per inference on the host, for the int8 and f32 paths, over the shipped network
//! (`models/default.bin`, and `default-f32.bin` beside this file: the same checkpoint
//! exported with `--quantize none`) and the synthetic test blobs (`cargo bench -p runtime`).
//! The MCU numbers come from `tools/mcu-check`. Each is measured twice: in wall time
//! (`policy/...`) and in the thread's CPU time (`policy-cpu/...`, which on a shared machine
//! leaves out the time other processes held the core).
#![allow(missing_docs)] // criterion_group! generates undocumented items
use criterion::measurement::Measurement;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use runtime::{Observation, Policy, OBS_DIM};

mod cpu_time;

const BLOBS: [(&str, &[u8]); 7] = [
    (
        "int8 shipped default 158-64-32-4",
        include_bytes!("../../models/default.bin"),
    ),
    (
        "f32 shipped default 158-64-32-4",
        include_bytes!("default-f32.bin"),
    ),
    (
        "int8 v2 50-64-32-4",
        include_bytes!("../tests/data/synthetic-64-32-int8-v2.bin"),
    ),
    (
        "int8 v1 50-64-32-4",
        include_bytes!("../tests/data/synthetic-64-32-int8.bin"),
    ),
    (
        "int8 v1 50-48-48-4",
        include_bytes!("../tests/data/synthetic-48-48-int8.bin"),
    ),
    ("f32 50-64-32-4", include_bytes!("synthetic-64-32-f32.bin")),
    (
        "f32 50-16-4",
        include_bytes!("../tests/data/synthetic-16-f32.bin"),
    ),
];

fn observation() -> Observation {
    let mut o = [0.0f32; OBS_DIM];
    for (i, x) in o.iter_mut().enumerate() {
        *x = ((i * 37 % 101) as f32 / 50.0) - 1.0;
    }
    Observation(o)
}

fn bench_with<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let obs = observation();
    let mut g = c.benchmark_group(group);
    for (name, blob) in BLOBS {
        let p = Policy::from_bytes(blob).expect("shipped blob loads");
        g.bench_function(format!("act {name} ({} MACs)", p.macs()), |b| {
            b.iter(|| black_box(&p).act(black_box(&obs)))
        });
    }
    g.bench_function("from_bytes int8 v2 50-64-32-4 (CRC + validation)", |b| {
        b.iter(|| Policy::from_bytes(black_box(BLOBS[2].1)).is_ok())
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    bench_with(c, "policy");
}

fn bench_cpu(c: &mut Criterion<cpu_time::ThreadCpuTime>) {
    bench_with(c, "policy-cpu");
}

criterion_group!(benches, bench);
criterion_group! {
    name = benches_cpu;
    config = Criterion::default().with_measurement(cpu_time::ThreadCpuTime);
    targets = bench_cpu
}
criterion_main!(benches, benches_cpu);

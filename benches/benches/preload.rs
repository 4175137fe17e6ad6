//! Full preload of the 10,000-vertex synthetic groom (400 wavy strands × 25 points, 0.1 m,
//! real hair, full gravity) with the DER Newton backend: the project's performance goal is
//! paper quality in ≤ 0.5 s wall on a 2-core machine.
//!
//! `cargo bench -p preload-benches --bench preload` measures the fast method. The paper
//! method takes minutes per preload (about two million settles), too long for criterion's ten
//! samples; set `PRELOAD_BENCH_PAPER=1` to include it, or time it once with
//! `preload run GROOM --method paper` (see the closing notes).

use criterion::{Criterion, criterion_group, criterion_main};
use preload_groom::Groom;
use preload_optimizer::{PreloadSettings, preload};
use preload_pipeline::BackendSpec;
use preload_settle::Load;
use preload_sim::{Material, ModelKind};
use std::hint::black_box;

fn groom() -> Groom {
    preload_benches::wavy_10k()
}

fn bench_preload(c: &mut Criterion) {
    let goal = groom();
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let backend = BackendSpec::newton(ModelKind::Der, Material::default())
        .build()
        .expect("valid default backend");
    let mut group = c.benchmark_group("preload_400x25");
    group.sample_size(10);
    let mut methods = vec![("fast", PreloadSettings::fast())];
    // Minutes per preload: only on request (see the module docs).
    if std::env::var_os("PRELOAD_BENCH_PAPER").is_some() {
        methods.push(("paper", PreloadSettings::paper()));
    }
    for (name, settings) in methods {
        group.bench_function(name, |b| {
            b.iter(|| {
                let r = preload(&goal, backend.as_ref(), load, &settings, None, &|_| {})
                    .expect("preload runs");
                black_box(r.report.totals.settle_calls)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_preload);
criterion_main!(benches);

//! One backward-Euler frame (24 fps, one step) of the 10,000-vertex synthetic groom (400 wavy
//! strands × 25 points, 0.1 m, real hair, DER, Newton, no colliders) during a head turn.
//!
//! `cargo bench -p preload-benches --bench dynamics`. The groom is preloaded once (fast
//! method); each sample starts a fresh simulation and steps it to the middle of a 30° turn
//! that starts at once (untimed), then times the next frame. Two cases: preloaded, and the
//! groom as its own rest shape (which sags, so its frames move more). Anchor: Takahashi &
//! Batty 2024 report 3.3 s per frame for 1.9K strands × 100 vertices without collisions
//! (about 17 ms per frame per 1,000 vertices); divide the time here by 10 for ms per frame
//! per 1,000 vertices.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use preload_groom::Groom;
use preload_optimizer::{PreloadSettings, preload};
use preload_pipeline::{BackendSpec, Config, DynamicsContext};
use preload_settle::Load;
use preload_sim::dynamics::{Keyframe, Motion};
use preload_sim::{Material, ModelKind};
use std::hint::black_box;

/// Frames stepped (untimed) before the timed one.
const WARM_FRAMES: usize = 6;

fn groom() -> Groom {
    preload_benches::wavy_10k()
}

/// 30° about the up axis in 0.5 s, from t = 0, about the origin (the scalp sphere's centre).
fn turn() -> Motion {
    let key = |time: f64, angle: f64| Keyframe {
        time,
        translation: [0.0; 3],
        axis: Some([0.0, 1.0, 0.0]),
        angle,
    };
    Motion {
        pivot: Some([0.0; 3]),
        keys: vec![key(0.0, 0.0), key(0.5, 30.0)],
    }
}

fn bench_frame(c: &mut Criterion) {
    let goal = groom();
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let backend = BackendSpec::newton(ModelKind::Der, Material::default())
        .build()
        .expect("valid default backend");
    let settings = PreloadSettings::default();
    let preloaded = preload(&goal, backend.as_ref(), load, &settings, None, &|_| {})
        .expect("preload runs")
        .to_groom(&goal);
    let mut plain = goal.clone();
    plain.rest_points = None;
    plain.pinned = None;
    let motion = turn();
    let mut g = goal.clone();
    let ctx = DynamicsContext::new(Config::default(), None, &mut g).expect("valid context");
    let mut group = c.benchmark_group("dynamics_frame_400x25");
    group.sample_size(10);
    for (name, groom) in [("preloaded", &preloaded), ("groom_as_rest", &plain)] {
        group.bench_function(name, |b| {
            b.iter_batched(
                || {
                    let mut run = ctx.start(groom, &motion).expect("simulation starts");
                    for _ in 0..=WARM_FRAMES {
                        let _ = run.frame();
                    }
                    run
                },
                |mut run| black_box(run.frame().0.solver_iterations),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench_frame);
criterion_main!(benches);

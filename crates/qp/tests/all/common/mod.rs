//! Helpers shared by the integration tests of preload-qp.
#![allow(dead_code)]

use std::path::PathBuf;

use preload_groom::Groom;
use preload_settle::{Clamp, Load, Pin, StrandProblem, StrandSettled};
use preload_sim::{Material, RodModel};

/// Length of the test cantilevers, m.
pub const LENGTH: f64 = 0.1;

/// `n` points along +x from the origin, total length [`LENGTH`].
pub fn straight(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| [LENGTH * i as f64 / (n - 1) as f64, 0.0, 0.0])
        .collect()
}

/// The gravity (m/s²) that gives load parameter `beta = q L³ / EI` to a strand of the default
/// material and length [`LENGTH`].
pub fn gravity_for(beta: f64) -> f64 {
    Material::default().gravity_for_load_parameter(LENGTH, beta)
}

/// A strand problem in metres, loaded by `beta` along -y, clamped by its own first segment.
pub fn problem<'a>(rest: &'a [[f64; 3]], beta: f64, pins: &'a [Pin]) -> StrandProblem<'a> {
    StrandProblem {
        strand: 0,
        rest,
        radii: None,
        units_per_meter: 1.0,
        load: Load::gravity_down([0.0, 1.0, 0.0], gravity_for(beta)),
        clamp: Clamp::of_polyline(rest).expect("valid polyline"),
        pins,
    }
}

/// Largest vertex distance between two settled states, m.
pub fn max_difference(a: &StrandSettled, b: &StrandSettled) -> f64 {
    a.state
        .positions
        .iter()
        .zip(&b.state.positions)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Path of a vendored third-party file under `fixtures/` (`grooms/...`); panics (fails the
/// test) if it is missing.
pub fn shared(path: &str) -> PathBuf {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures"));
    assert!(
        dir.is_dir(),
        "fixtures folder {} is missing: these tests need the real grooms and meshes",
        dir.display()
    );
    dir.join(path)
}

/// Path of a collider fixture.
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/colliders"
    ))
    .join(name)
}

/// The Sintel hair, in centimetres (Blender units: the bust is about 50 tall).
pub fn sintel() -> Groom {
    let mut groom = preload_groom::read(&shared("grooms/sintel/sintel_hair.tfx")).expect("Sintel");
    groom.units_per_meter = 100.0;
    groom
}

/// The total energy `E_int − Σ m a·x` and its gradient of a settled state of a strand of
/// `problem` (rest and clamp in metres with the root at the origin, as in these tests), with
/// the state's positions replaced by `positions`; an independent re-evaluation through the
/// model interface.
pub fn total_energy<M: RodModel>(
    model: &M,
    problem: &StrandProblem<'_>,
    settled: &StrandSettled,
    positions: &[[f64; 3]],
) -> (f64, Vec<f64>) {
    assert_eq!(
        problem.rest[0], [0.0; 3],
        "the helper assumes the root at the origin, metres"
    );
    assert_eq!(problem.units_per_meter, 1.0);
    let clamp = preload_sim::ClampSi {
        root: problem.clamp.root,
        tangent: problem.clamp.tangent,
    };
    let rest = model.prepare(problem.rest, &clamp, None).unwrap();
    let mut q = model.rest_dofs(&rest);
    let n = model.vertex_count(&rest);
    let mut is_position = vec![false; q.len()];
    for (i, p) in positions.iter().enumerate().take(n) {
        let k = model.vertex_dof(i);
        q[k..k + 3].copy_from_slice(p);
        is_position[k..k + 3].iter_mut().for_each(|v| *v = true);
    }
    let internal: Vec<usize> = (0..q.len()).filter(|&d| !is_position[d]).collect();
    for (&d, &v) in internal.iter().zip(&settled.state.internal) {
        q[d] = v;
    }
    let frames = model.initial_frames(&rest, &q);
    let mut grad = vec![0.0; q.len()];
    let mut e = model.gradient(&rest, &frames, &q, &mut grad);
    let a = problem.load.acceleration();
    for (i, m) in model.vertex_masses(&rest).iter().enumerate() {
        let k = model.vertex_dof(i);
        for c in 0..3 {
            e -= m * a[c] * q[k + c];
            grad[k + c] -= m * a[c];
        }
    }
    (e, grad)
}

/// The strand's weight under its load, N.
pub fn weight<M: RodModel>(model: &M, problem: &StrandProblem<'_>) -> f64 {
    let clamp = preload_sim::ClampSi {
        root: problem.clamp.root,
        tangent: problem.clamp.tangent,
    };
    let rest = model.prepare(problem.rest, &clamp, None).unwrap();
    let a = problem.load.acceleration();
    let g = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    model.vertex_masses(&rest).iter().sum::<f64>() * g
}

/// A deterministic xorshift generator, uniform in [-1, 1).
pub struct Rng(pub u64);

impl Rng {
    /// The next number.
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

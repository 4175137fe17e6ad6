//! Helpers shared by the cross-crate tests (and by `cargo xtask compare` and the baseline tests):
//! single-strand fixtures with a chosen load parameter.

use preload_groom::{GenerateParams, Groom, Style, generate};
use preload_optimizer::{PreloadResult, PreloadSettings, preload};
use preload_settle::{Load, Settle};
use preload_sim::Material;

/// A one-strand groom of `style` (`Cantilever` along +X or `Column` along +Y) with `points`
/// points and `length` metres, without widths (the material radius applies).
pub fn single_strand(style: Style, points: usize, length: f64) -> Groom {
    let params = GenerateParams {
        points,
        length,
        ..GenerateParams::for_style(style)
    };
    let mut groom = generate(&params).expect("valid generator parameters");
    groom.widths = None;
    groom
}

/// The gravity magnitude (m/s²) that gives a strand of `length` metres of `material` (at its
/// material radius) the self-weight load parameter `beta` = qL³/EI, `q` the weight per length.
///
/// The one place tests, benches and `cargo xtask compare` turn a load parameter into gravity, so
/// that their cases mean the same β bit for bit.
pub fn gravity_for_load_parameter(material: &Material, length: f64, beta: f64) -> f64 {
    material.gravity_for_load_parameter(length, beta)
}

/// The largest distance between corresponding points of two point lists, over `length`.
pub fn max_distance_over(a: &[[f64; 3]], b: &[[f64; 3]], length: f64) -> f64 {
    preload_math::vec3::largest_distance(a, b) / length
}

/// The load (gravity along -Y, full factor) that gives a strand of `length` metres the
/// self-weight load parameter `beta` = qL³/EI with `material`
/// (see [`gravity_for_load_parameter`]).
pub fn gravity_for(material: &Material, length: f64, beta: f64) -> Load {
    Load {
        gravity: [
            0.0,
            -gravity_for_load_parameter(material, length, beta),
            0.0,
        ],
        factor: 1.0,
    }
}

/// The optimizer on `goal` under `load` with `settings`, without an artist map or progress
/// output; panics on an error (bad input is a test bug here).
pub fn preload_with(
    goal: &Groom,
    backend: &dyn Settle,
    load: Load,
    settings: &PreloadSettings,
) -> PreloadResult {
    preload(goal, backend, load, settings, None, &|_| {}).expect("the optimizer runs")
}

//! What the criterion benches (in `benches/benches`) share.

use preload_groom::{GenerateParams, Groom, Style, generate};

/// The 10k-vertex wavy groom the performance figures use (400 strands × 25 points, 0.1 m,
/// seed 11), without widths: the material's radius for every fibre.
pub fn wavy_10k() -> Groom {
    let mut groom = generate(&GenerateParams {
        strands: 400,
        points: 25,
        length: 0.1,
        seed: 11,
        ..GenerateParams::for_style(Style::Wavy)
    })
    .expect("valid generator parameters");
    groom.widths = None;
    groom
}

//! The SI frame of one strand: metres, with the origin on the clamp root.

/// Groom units to SI and back for one strand: positions `(x − root) / units_per_meter`.
///
/// Why the root as origin: the rounding error of the coordinates is then relative to the
/// strand, not to the groom's origin (a strand 1 m from the origin would otherwise lose three
/// digits of every force).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiFrame {
    /// The clamp root, groom units: the SI origin.
    pub root: [f64; 3],
    /// Groom units per metre (validated finite and positive).
    pub units_per_meter: f64,
}

impl SiFrame {
    /// A position in groom units, in metres from the root.
    pub fn to_si(&self, p: &[f64; 3]) -> [f64; 3] {
        let (r, u) = (self.root, self.units_per_meter);
        [(p[0] - r[0]) / u, (p[1] - r[1]) / u, (p[2] - r[2]) / u]
    }

    /// A position in metres from the root, in groom units.
    pub fn to_groom(&self, p: &[f64]) -> [f64; 3] {
        let (r, u) = (self.root, self.units_per_meter);
        [p[0] * u + r[0], p[1] * u + r[1], p[2] * u + r[2]]
    }
}

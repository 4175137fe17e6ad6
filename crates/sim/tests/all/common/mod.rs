//! Helpers shared by the integration tests of preload-sim.
#![allow(dead_code)]

use std::path::PathBuf;

use preload_settle::{Clamp, Load, Pin, StrandProblem};

/// A deterministic xorshift generator (tests need no statistical quality, only variety).
pub struct Rng(u64);

impl Rng {
    /// A generator from a nonzero seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `n` points from `origin` along the unit vector `dir`, total length `length`.
pub fn straight(n: usize, length: f64, origin: [f64; 3], dir: [f64; 3]) -> Vec<[f64; 3]> {
    let h = length / (n - 1) as f64;
    (0..n)
        .map(|i| {
            let s = h * i as f64;
            [
                origin[0] + s * dir[0],
                origin[1] + s * dir[1],
                origin[2] + s * dir[2],
            ]
        })
        .collect()
}

/// A helix of `n` points starting at the origin along +z-ish, with radius `r`, pitch per turn
/// `p` and `turns` turns, plus a small random perturbation of relative size `noise`.
pub fn curly(n: usize, r: f64, p: f64, turns: f64, noise: f64, rng: &mut Rng) -> Vec<[f64; 3]> {
    let mut pts = Vec::with_capacity(n);
    for i in 0..n {
        let t = turns * std::f64::consts::TAU * i as f64 / (n - 1) as f64;
        let base = [
            r * (t.cos() - 1.0),
            r * t.sin(),
            p * t / std::f64::consts::TAU,
        ];
        let seg = r * 0.3;
        pts.push([
            base[0] + noise * seg * rng.uniform(),
            base[1] + noise * seg * rng.uniform(),
            base[2] + noise * seg * rng.uniform(),
        ]);
    }
    pts
}

/// Assert that `value` is within the relative tolerance `rel` of `expected`, naming `what`.
pub fn assert_relative(value: f64, expected: f64, rel: f64, what: &str) {
    assert!(
        (value - expected).abs() < rel * expected.abs(),
        "{what}: {value} vs {expected}"
    );
}

/// A strand problem in metres with the clamp from the polyline itself.
pub fn problem<'a>(rest: &'a [[f64; 3]], load: Load, pins: &'a [Pin]) -> StrandProblem<'a> {
    StrandProblem {
        strand: 0,
        rest,
        radii: None,
        units_per_meter: 1.0,
        load,
        clamp: Clamp::of_polyline(rest).expect("valid polyline"),
        pins,
    }
}

/// Path of a file of `fixtures/reference`; panics (fails the test) if the folder is missing.
pub fn reference(name: &str) -> PathBuf {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/reference"
    ));
    assert!(
        dir.is_dir(),
        "reference folder {} is missing: the statics tests need it",
        dir.display()
    );
    dir.join(name)
}

/// A CSV table: header and rows of strings.
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Read a reference table.
    pub fn read(name: &str) -> Table {
        let path = reference(name);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines
            .next()
            .expect("header")
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|s| s.trim().to_string()).collect())
            .collect();
        Table { header, rows }
    }

    /// Index of a column.
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// A numeric cell.
    pub fn num(&self, row: usize, name: &str) -> f64 {
        let c = self.col(name);
        self.rows[row][c]
            .parse()
            .unwrap_or_else(|e| panic!("bad number {:?}: {e}", self.rows[row][c]))
    }
}

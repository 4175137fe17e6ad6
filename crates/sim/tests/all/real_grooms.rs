//! The three real grooms of `fixtures/grooms` settle under full gravity.
//!
//! Units: Sintel is in Blender units of about a centimetre (a bust some 50 tall), Ratboy in
//! metres, the Curly-Cue swatch (strands 61-100 long, 24 coil turns) taken as millimetres.

use std::path::PathBuf;

use preload_groom::{Groom, ReadOptions, read_with};
use preload_settle::{Load, Pins, Settled};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};

const GROOMS: [(&str, f64); 3] = [
    ("sintel/sintel_hair.tfx", 100.0),
    ("ratboy/ratboy_mohawk.tfx", 1.0),
    ("curlycue/swatch_frame00.obj", 1000.0),
];

fn load_groom(rel: &str, units_per_meter: f64) -> Groom {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/grooms"
    ));
    assert!(dir.is_dir(), "grooms folder {} is missing", dir.display());
    // Ratboy has 9 stub strands shorter than 1 mm: the reader drops (and reports) them.
    let options = ReadOptions {
        drop_degenerate: true,
        ..ReadOptions::default()
    };
    let (mut groom, _) = read_with(&dir.join(rel), &options).unwrap();
    groom.units_per_meter = units_per_meter;
    groom
}

fn settle(groom: &Groom, kind: ModelKind, settings: NewtonSettings) -> Settled {
    let backend = settle_backend(kind, Material::default(), settings);
    let load = Load::gravity_down(groom.up_axis.vector(), 9.81);
    backend
        .settle(groom, &load, &Pins::none(groom.strand_count()), None)
        .unwrap()
}

fn summary(name: &str, kind: ModelKind, out: &Settled) -> String {
    let t = out.totals();
    let max = out
        .strands
        .iter()
        .map(|s| s.report.solver_iterations)
        .max()
        .unwrap_or(0);
    format!(
        "{name} {}: {} / {} converged, Newton iterations mean {:.1} max {max}",
        kind.label(),
        t.converged,
        t.strands,
        t.solver_iterations as f64 / t.strands as f64
    )
}

/// Settle every real groom with `kind` at the default settings: every strand must converge.
fn every_strand_converges(kind: ModelKind) {
    for (file, upm) in GROOMS {
        let groom = load_groom(file, upm);
        let out = settle(&groom, kind, NewtonSettings::default());
        let line = summary(file, kind, &out);
        println!("{line}");
        assert_eq!(out.totals().converged, groom.strand_count(), "{line}");
    }
}

#[test]
fn real_grooms_settle_with_der() {
    every_strand_converges(ModelKind::Der);
}

/// The mass-spring model at the default 200-iteration cap. Measured (directional bending
/// elements): Sintel 228/228, Ratboy 2,219/2,219, Curly-Cue 98/98, Newton iterations mean
/// 4.4 / 5.2 / 2.0 (max 6 / 54 / 2): every strand must converge, as with DER. (The former
/// magnitude-only bending, with no stiffness about straight runs, converged 97/228, 365/2,219
/// and 94/98 here and needed 2,000 iterations for 95 %.)
#[test]
fn real_grooms_settle_with_mass_spring() {
    every_strand_converges(ModelKind::MassSpring);
}

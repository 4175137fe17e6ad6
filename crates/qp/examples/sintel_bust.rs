//! Measure the QP backend on Sintel with its bust against the Newton backend.
//!
//! `cargo run --release -p preload-qp --example sintel_bust [repeats] [quick]`
//! (`quick`: the default QP settings only, e.g. for a profiler)
//!
//! Prints, for the DER model under full gravity: the cost of a settle from the rest shape by the
//! Newton backend, by the QP backend without colliders and with the bust (default settings, then
//! with clarabel on every constrained step, then without setup reuse), the strands touching the
//! bust, iterations, clarabel setups and in-place updates, and the deepest penetration.

use std::path::PathBuf;
use std::time::Instant;

use preload_qp::{QpSettings, QpSettle, Scene};
use preload_settle::{Load, Pins, Settle, Settled};
use preload_sim::{Der, Material, NewtonSettings, NewtonSettle};

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let mut groom = preload_groom::read(&root.join("fixtures/grooms/sintel/sintel_hair.tfx"))
        .expect("the Sintel groom in fixtures/grooms");
    // Blender units: the bust is about 50 tall, so about centimetres.
    groom.units_per_meter = 100.0;
    let scene = Scene::load(&root.join("fixtures/colliders/sintel_bust.toml")).expect("bust scene");
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let pins = Pins::from_groom_flags(&groom);
    let model = Der::new(Material::default());

    let time = |settle: &dyn Settle| -> (Settled, f64) {
        let mut best = f64::INFINITY;
        let mut out = None;
        for _ in 0..repeats {
            let t = Instant::now();
            let s = settle.settle(&groom, &load, &pins, None).expect("settle");
            best = best.min(t.elapsed().as_secs_f64());
            out = Some(s);
        }
        (out.expect("at least one repeat"), best)
    };
    let describe = |name: &str, s: &Settled, seconds: f64| {
        let t = s.totals();
        let touching = s.strands.iter().filter(|x| x.report.contacts > 0).count();
        let contacts: u32 = s.strands.iter().map(|x| x.report.contacts).sum();
        let mut deepest: f64 = 0.0;
        for (i, x) in s.strands.iter().enumerate() {
            let length = groom.strand_length(i);
            for p in x.state.positions.iter().skip(1) {
                for c in &scene.colliders {
                    deepest = deepest.max(-c.signed_distance(*p).distance / length);
                }
            }
        }
        for (i, x) in s.strands.iter().enumerate() {
            if !x.report.status.is_converged() {
                println!("    strand {i}: {:?}", x.report);
            }
        }
        println!(
            "{name:<34} {:>8.1} ms  converged {}/{}  iterations {:>5}  factorizations {:>6}  \
             touching {touching:>3}  contacts {contacts:>4}  deepest inside {deepest:.1e} L",
            seconds * 1e3,
            t.converged,
            t.strands,
            t.solver_iterations,
            t.factorizations,
        );
    };

    println!(
        "Sintel: {} strands, {} vertices; best of {repeats}",
        groom.strand_count(),
        groom.vertex_count()
    );
    let newton = NewtonSettle::new(model, NewtonSettings::default());
    let (s, t) = time(&newton);
    describe("newton/der", &s, t);
    let qp = QpSettle::new(model, QpSettings::default(), Scene::empty());
    let (s, t) = time(&qp);
    describe("qp/der, no colliders", &s, t);
    let quick = std::env::args().nth(2).is_some_and(|a| a == "quick");
    let variants = if quick { 1 } else { 3 };
    for (name, settings) in [
        ("qp/der + bust", QpSettings::default()),
        (
            "qp/der + bust, clarabel every step",
            QpSettings {
                warm_active_set: false,
                ..QpSettings::default()
            },
        ),
        (
            "  ... and no setup reuse",
            QpSettings {
                warm_active_set: false,
                reuse_setup: false,
                ..QpSettings::default()
            },
        ),
    ]
    .into_iter()
    .take(variants)
    {
        let qp = QpSettle::new(model, settings, scene.clone());
        let (s, t) = time(&qp);
        describe(name, &s, t);
        println!(
            "{:<34} clarabel setups {}, in-place updates {}, warm active-set solves {} (all repeats)",
            "",
            qp.qp_setups(),
            qp.qp_updates(),
            qp.qp_warm_solves()
        );
    }
}

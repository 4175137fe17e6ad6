//! Preload Sintel on the QP backend with its bust, then verify, against the Newton backend.
//!
//! `cargo run --release -p preload-qp --example sintel_preload [newton]`
//!
//! Runs the fast closed-box optimizer (`preload_optimizer::preload`, `Method::Fast`) with the
//! DER model under full gravity on the QP backend with `fixtures/colliders/sintel_bust.toml`
//! (and, with `newton`, on the Newton backend without colliders for comparison), then
//! `verify` at the project tolerance, and prints the cost per settle, the strands touching the
//! bust, the fail-safe pins and the verify residuals (worst over strands without pins, and
//! over all strands).

use std::path::PathBuf;
use std::time::Instant;

use preload_optimizer::{PreloadSettings, VERIFY_TOLERANCE, preload, verify};
use preload_qp::{QpSettings, QpSettle, Scene};
use preload_settle::{Load, Pins, Settle, Settled, StrandSettled, StrandState};
use preload_sim::{Der, Material, NewtonSettings, NewtonSettle};

fn main() {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let mut goal = preload_groom::read(&root.join("fixtures/grooms/sintel/sintel_hair.tfx"))
        .expect("the Sintel groom in fixtures/grooms");
    // Blender units: the bust is about 50 tall, so about centimetres.
    goal.units_per_meter = 100.0;
    // The goal's own pinned flags (TressFX marks the roots) are not preload pins.
    goal.pinned = None;
    let scene = Scene::load(&root.join("fixtures/colliders/sintel_bust.toml")).expect("bust scene");
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let model = Der::new(Material::default());

    let mut backends: Vec<(&str, Box<dyn Settle + Send + Sync>)> = vec![(
        "qp/der + bust",
        Box::new(QpSettle::new(model, QpSettings::default(), scene.clone())),
    )];
    if std::env::args().nth(1).is_some_and(|a| a == "newton") {
        backends.push((
            "newton/der",
            Box::new(NewtonSettle::new(model, NewtonSettings::default())),
        ));
    }
    for (name, backend) in &backends {
        let t = Instant::now();
        let result = preload(
            &goal,
            backend.as_ref(),
            load,
            &PreloadSettings::fast(),
            None,
            &|_| {},
        )
        .expect("preload");
        let seconds = t.elapsed().as_secs_f64();
        let totals = &result.report.totals;
        println!(
            "{name}: preload {seconds:.2} s, {} settles ({:.3} ms per settle), {} Newton/SQP \
             iterations, converged {}/{} ({} with fail-safe pins, {} pins), failed {}, worst \
             residual {:.2e} L",
            totals.settle_calls,
            seconds * 1e3 / totals.settle_calls.max(1) as f64,
            totals.solver_iterations,
            totals.converged,
            totals.strands,
            totals.converged_with_pins,
            totals.failsafe_pins,
            totals.failed,
            totals.max_residual,
        );
        let rested = result.to_groom(&goal);
        if let Ok(path) = std::env::var("SAVE_RESTED") {
            preload_groom::write(&rested, std::path::Path::new(&path)).expect("write");
        }
        let t = Instant::now();
        let check = verify(&rested, backend.as_ref(), load, VERIFY_TOLERANCE).expect("verify");
        let unpinned: Vec<_> = check.strands.iter().filter(|s| s.pinned == 0).collect();
        let worst_unpinned = unpinned.iter().map(|s| s.residual).fold(0.0, f64::max);
        let worst = check.strands.iter().map(|s| s.residual).fold(0.0, f64::max);
        let failed = check.strands.iter().filter(|s| !s.passed).count();
        println!(
            "{name}: verify {:.2} s: passed {} ({failed} strands failed); worst residual {:.2e} L \
             on the {} strands without pins, {:.2e} L over all",
            t.elapsed().as_secs_f64(),
            check.passed,
            worst_unpinned,
            unpinned.len(),
            worst,
        );
        for sv in check.strands.iter().filter(|s| !s.passed) {
            let range = rested.strand_range(sv.strand);
            let rest = &rested.rest_points.as_ref().expect("rest points")[range.clone()];
            let deepest_rest = rest
                .iter()
                .skip(1)
                .filter_map(|p| scene.closest(*p))
                .map(|(_, d)| -d.distance)
                .fold(0.0, f64::max);
            let deepest_goal = rested.points[range]
                .iter()
                .skip(1)
                .filter_map(|p| scene.closest(*p))
                .map(|(_, d)| -d.distance)
                .fold(0.0, f64::max);
            println!(
                "    strand {}: residual {:.2e} L, {} pins, {:?}; rest shape inside the bust by up to {:.3} (goal {:.3}), strand length {:.2}",
                sv.strand, sv.residual, sv.pinned, sv.status, deepest_rest, deepest_goal, sv.length
            );
        }
        // With colliders the settle has several equilibria and a cold start from a rest shape
        // that dips into the bust may reach another one: verify again warm-started from the
        // goal (the equilibrium the optimizer converged to), as a constrained backend needs.
        let pins = Pins::from_groom_flags(&rested);
        let warm = Settled {
            strands: rested
                .strand_ranges()
                .into_iter()
                .map(|r| StrandSettled {
                    state: StrandState {
                        positions: rested.points[r].to_vec(),
                        internal: Vec::new(),
                    },
                    report: Default::default(),
                })
                .collect(),
        };
        let t = Instant::now();
        let settled = backend
            .settle(&rested, &load, &pins, Some(&warm))
            .expect("settle");
        let seconds = t.elapsed().as_secs_f64();
        let mut worst_unpinned: f64 = 0.0;
        let mut worst: f64 = 0.0;
        let mut failed = 0;
        for (s, strand) in settled.strands.iter().enumerate() {
            let goal = rested.strand_points(s);
            let length = rested.strand_length(s);
            let residual = goal
                .iter()
                .zip(&strand.state.positions)
                .map(|(a, b)| {
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max)
                / length;
            worst = worst.max(residual);
            if pins.per_strand[s].is_empty() {
                worst_unpinned = worst_unpinned.max(residual);
            }
            if !(strand.report.status.is_converged() && residual <= VERIFY_TOLERANCE) {
                failed += 1;
                println!(
                    "    strand {s}: residual {residual:.2e} L, {:?}",
                    strand.report
                );
            }
        }
        let touching = settled
            .strands
            .iter()
            .filter(|s| s.report.contacts > 0)
            .count();
        println!(
            "{name}: verify warm from the goal {seconds:.2} s: {failed} strands failed; worst \
             residual {worst_unpinned:.2e} L without pins, {worst:.2e} L over all; {touching} \
             strands touch the bust"
        );
    }
}

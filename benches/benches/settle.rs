//! Settle benches on a 10,000-vertex groom (400 straight strands × 25 points on a scalp
//! hemisphere, 15 cm long, full gravity), for both rod models:
//!
//! - `hessian/<model>`: exact Hessian assembly of all 400 strands at their settled state;
//! - `factor/<model>/per_strand`: faer sparse LDLᵀ (numeric) + solve of every strand with the
//!   shared symbolic analysis, sequential; `per_strand_rayon` the same over rayon;
//! - `factor/<model>/block_diagonal`: one faer LDLᵀ + solve of the block-diagonal matrix of all
//!   400 strands (symbolic analysis outside the timing, like the per-strand one);
//! - `settle/<model>`: one full-gravity settle of the groom from its rest shape
//!   (`Settle::settle`, strands in parallel with rayon).
//!
//! Before timing, the setup prints the Newton iterations per strand of the settle.
//! Run: `cargo bench -p preload-benches --bench settle -- --quick` (or `--sample-size 10`).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use preload_groom::{GenerateParams, Groom, Style, generate};
use preload_pipeline::BackendSpec;
use preload_settle::{Clamp, Load, Pins, Settled};
use preload_sim::linsolve::{LdltWorkspace, ReducedPattern};
use preload_sim::{Band, ClampSi, Der, MassSpring, Material, ModelKind, RodModel};
use rayon::prelude::*;

const STRANDS: usize = 400;
const POINTS: usize = 25;

fn groom() -> Groom {
    let params = GenerateParams {
        style: Style::Straight,
        strands: STRANDS,
        points: POINTS,
        length: 0.15,
        cap_angle: std::f64::consts::FRAC_PI_2,
        ..GenerateParams::default()
    };
    generate(&params).expect("valid generator settings")
}

/// One strand prepared for the model, at its settled DOF vector.
struct Prepared<M: RodModel> {
    rest: M::Rest,
    frames: M::Frames,
    q: Vec<f64>,
}

/// Prepare every strand (root-relative SI, as the Newton settle does) at its settled state.
fn prepare_all<M: RodModel>(model: &M, groom: &Groom, settled: &Settled) -> Vec<Prepared<M>> {
    let radii: Vec<f64> = groom
        .widths
        .as_ref()
        .map(|w| w.iter().map(|d| 0.5 * d / groom.units_per_meter).collect())
        .unwrap_or_default();
    groom
        .strand_ranges()
        .into_iter()
        .enumerate()
        .map(|(s, range)| {
            let pts = &groom.points[range.clone()];
            let x0 = pts[0];
            let rel = |p: &[f64; 3]| [p[0] - x0[0], p[1] - x0[1], p[2] - x0[2]];
            let rest_si: Vec<[f64; 3]> = pts.iter().map(rel).collect();
            let clamp = Clamp::of_polyline(pts).expect("valid strand");
            let clamp = ClampSi {
                root: [0.0; 3],
                tangent: clamp.tangent,
            };
            let r = if radii.is_empty() {
                None
            } else {
                Some(&radii[range.clone()])
            };
            let rest = model.prepare(&rest_si, &clamp, r).expect("valid strand");
            let mut q = model.rest_dofs(&rest);
            let state = &settled.strands[s].state;
            for (i, p) in state.positions.iter().enumerate() {
                let k = model.vertex_dof(i);
                q[k..k + 3].copy_from_slice(&rel(p));
            }
            let position: Vec<bool> = (0..q.len())
                .map(|d| {
                    (0..POINTS).any(|i| (model.vertex_dof(i)..model.vertex_dof(i) + 3).contains(&d))
                })
                .collect();
            for (d, v) in (0..q.len()).filter(|&d| !position[d]).zip(&state.internal) {
                q[d] = *v;
            }
            let frames = model.initial_frames(&rest, &q);
            Prepared { rest, frames, q }
        })
        .collect()
}

fn report(name: &str, settled: &Settled) {
    let t = settled.totals();
    let its: Vec<u32> = settled
        .strands
        .iter()
        .map(|s| s.report.solver_iterations)
        .collect();
    let max = its.iter().copied().max().unwrap_or(0);
    eprintln!(
        "{name}: {} strands, {} converged, Newton iterations per strand mean {:.2} max {max}, \
         factorizations {}, line-search steps {}, saddle escapes {}, max residual {:.1e}",
        t.strands,
        t.converged,
        t.solver_iterations as f64 / t.strands as f64,
        t.factorizations,
        t.line_search_steps,
        t.saddle_escapes,
        t.max_residual
    );
}

/// The block-diagonal matrix of all strands' free-DOF blocks, its symbolic factorisation, and
/// the numeric buffers.
struct BlockDiagonal {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    mem: MemBuffer,
}

impl BlockDiagonal {
    fn new(pattern: &ReducedPattern, blocks: &[Vec<f64>]) -> BlockDiagonal {
        let m = pattern.dim();
        let n = m * blocks.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(pattern.nnz() * blocks.len());
        let mut values = Vec::with_capacity(row_idx.capacity());
        col_ptr.push(0);
        for (b, block) in blocks.iter().enumerate() {
            let off = b * m;
            for j in 0..m {
                let (lo, hi) = (pattern.col_ptr()[j], pattern.col_ptr()[j + 1]);
                row_idx.extend(pattern.row_idx()[lo..hi].iter().map(|r| r + off));
                values.extend_from_slice(&block[lo..hi]);
                col_ptr.push(row_idx.len());
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Upper, SymmetricOrdering::Identity, params)
                .expect("symbolic analysis");
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let factor = vec![0.0; symbolic.len_val()];
        BlockDiagonal {
            n,
            col_ptr,
            row_idx,
            values,
            symbolic,
            factor,
            mem: MemBuffer::new(req),
        }
    }

    fn factor_and_solve(&mut self, rhs: &mut [f64]) {
        let sym = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let a = SparseColMatRef::new(sym, &self.values);
        self.symbolic
            .factorize_numeric_ldlt(
                &mut self.factor,
                a,
                Side::Upper,
                LdltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .expect("block-diagonal LDLT");
        let ldlt = LdltRef::<'_, usize, f64>::new(&self.symbolic, &self.factor);
        ldlt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, self.n, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
    }
}

/// The benches of one model: `kind` names the backend the pipeline builds (for the settles),
/// `model` is the same model for the Hessian and factorisation benches.
fn bench_model<M: RodModel>(c: &mut Criterion, kind: ModelKind, model: M) {
    let name = kind.label();
    let groom = groom();
    let load = Load::gravity_down(groom.up_axis.vector(), 9.81);
    let pins = Pins::none(groom.strand_count());
    let settle = BackendSpec::newton(kind, Material::default())
        .build()
        .expect("valid default backend");
    let settled = settle
        .settle(&groom, &load, &pins, None)
        .expect("valid groom");
    report(name, &settled);
    let strands = prepare_all(&model, &groom, &settled);
    let n_dofs = model.dof_count(&strands[0].rest);
    let bw = model.bandwidth();
    let mut band = Band::zeros(n_dofs, bw);

    c.bench_function(&format!("hessian/{name}"), |b| {
        b.iter(|| {
            for s in &strands {
                band.clear();
                model.hessian(&s.rest, &s.frames, &s.q, false, &mut band);
                black_box(band.raw()[0]);
            }
        })
    });

    // The bands of all strands, and the shared pattern (same length, same clamp).
    let bands: Vec<Band> = strands
        .iter()
        .map(|s| {
            let mut b = Band::zeros(n_dofs, bw);
            model.hessian(&s.rest, &s.frames, &s.q, false, &mut b);
            b
        })
        .collect();
    let pattern = ReducedPattern::new(n_dofs, bw, &model.clamped_dofs(&strands[0].rest))
        .expect("symbolic analysis");
    let m = pattern.dim();
    let rhs0 = vec![1e-6; m];
    let mut ws = LdltWorkspace::new(&pattern);
    let mut rhs = rhs0.clone();
    c.bench_function(&format!("factor/{name}/per_strand"), |b| {
        b.iter(|| {
            for band in &bands {
                ws.load(&pattern, band, 0.0);
                ws.factor(&pattern, 1e-11).expect("LDLT");
                rhs.copy_from_slice(&rhs0);
                ws.solve_in_place(&pattern, &mut rhs);
                black_box(rhs[0]);
            }
        })
    });
    c.bench_function(&format!("factor/{name}/per_strand_rayon"), |b| {
        b.iter(|| {
            bands.par_iter().for_each_init(
                || (LdltWorkspace::new(&pattern), rhs0.clone()),
                |(ws, rhs), band| {
                    ws.load(&pattern, band, 0.0);
                    ws.factor(&pattern, 1e-11).expect("LDLT");
                    rhs.copy_from_slice(&rhs0);
                    ws.solve_in_place(&pattern, rhs);
                    black_box(rhs[0]);
                },
            )
        })
    });
    let blocks: Vec<Vec<f64>> = bands
        .iter()
        .map(|band| {
            ws.load(&pattern, band, 0.0);
            ws.values().to_vec()
        })
        .collect();
    let mut big = BlockDiagonal::new(&pattern, &blocks);
    let big_rhs0 = vec![1e-6; big.n];
    let mut big_rhs = big_rhs0.clone();
    c.bench_function(&format!("factor/{name}/block_diagonal"), |b| {
        b.iter(|| {
            big_rhs.copy_from_slice(&big_rhs0);
            big.factor_and_solve(&mut big_rhs);
            black_box(big_rhs[0]);
        })
    });
    // The two must agree. Solve once more here: a name filter (`cargo bench -- mass-spring`)
    // skips the bench closures above, and `big_rhs` would still be the right-hand side.
    big_rhs.copy_from_slice(&big_rhs0);
    big.factor_and_solve(&mut big_rhs);
    let mut check = rhs0.clone();
    ws.load(&pattern, &bands[STRANDS - 1], 0.0);
    ws.factor(&pattern, 1e-11).expect("LDLT");
    ws.solve_in_place(&pattern, &mut check);
    let tail = &big_rhs[(STRANDS - 1) * m..];
    let diff = check
        .iter()
        .zip(tail)
        .map(|(a, b)| (a - b).abs() / a.abs().max(1e-300))
        .fold(0.0, f64::max);
    assert!(
        diff < 1e-8,
        "per-strand and block-diagonal solves differ by {diff}"
    );

    c.bench_function(&format!("settle/{name}"), |b| {
        b.iter(|| {
            let out = settle
                .settle(&groom, &load, &pins, None)
                .expect("valid groom");
            black_box(out.strands.len())
        })
    });
}

fn benches(c: &mut Criterion) {
    bench_model(c, ModelKind::Der, Der::new(Material::default()));
    bench_model(
        c,
        ModelKind::MassSpring,
        MassSpring::new(Material::default()),
    );
}

criterion_group! {
    name = settle;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(settle);

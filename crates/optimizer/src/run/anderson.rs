//! The accelerated attempt: a safeguarded type-II Anderson iteration of the fixed-point map
//! `G(X) = X + F⁻¹ (x_goal − S(X))` (or its form in intrinsic coordinates) at one ramp position.

use super::{Attempt, Context, Evaluation, Phase, StrandRun};
use crate::PreloadError;
use crate::deformation::BodyLoad;
use crate::report::FailureReason;
use preload_math::vec3::{Vec3, is_finite, sub};
use std::collections::VecDeque;

/// What an accelerated attempt is for (the measurements behind each rule are in
/// `docs/performance.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum AttemptKind {
    /// A polish of the pin search: it ends only by its rejections, its stall window or its
    /// cap. A rejected iterate is kept in the history as a secant of the map (relative to the
    /// best iterate), and the next iterate is the Anderson step from the best one.
    Full,
    /// A ramp step: as `Full`, and it also ends at its first settle that does not converge (a
    /// strand that falls over under the load makes Newton run to its cap settle after settle)
    /// or that is above `fast.topple_abandon_limit`: the pin search answers both, not a retry.
    Ramp,
    /// A ramp step of a ramp check (`fast.ramp_check_fraction`): as `Ramp`, and
    /// `fast.topple_abandon_limit` ends it at any settle, not only the first (near the load a
    /// strand stops standing at, an iterate that turned it over does not come back).
    Check,
    /// A test of the pin search: `fast.search_rejections` rejections end it, and so do a
    /// settle that does not converge and any settle above `fast.topple_limit`. A test only
    /// has to tell a pin count that converges from one that does not, so a rejection drops
    /// the history and halves the plain step, which ends a failing test sooner.
    Test,
}

/// Where an accelerated attempt resumes another one's iteration: the settle of its last
/// iterate (which the new attempt's first settle would repeat) and, where that attempt
/// iterated the map the new one will (the position update), its Anderson history and the
/// iterate before its last, so that the first step of the new attempt is already a
/// secant step.
pub(super) struct Resume {
    pub evaluation: Evaluation,
    pub memory: Option<AndersonMemory>,
}

/// An accelerated attempt's Anderson history and its last accepted iterate before the one
/// it ended at (`z`, `G(z) - z`).
pub(super) struct AndersonMemory {
    history: AndersonHistory,
    previous: (Vec<f64>, Vec<f64>),
}

impl StrandRun<'_> {
    /// The accelerated loop's fixed-point residual `G(X) - X` at the `free` vertices: the rest
    /// shape's change by the update in intrinsic coordinates
    /// ([`crate::deformation::intrinsic_update`], with the moment correction of the gravity
    /// `moment_gravity`) when `intrinsic`, else `F⁻¹ (x_goal - x)`.
    fn fast_corrections(
        &self,
        x: &[[f64; 3]],
        free: &[usize],
        intrinsic: bool,
        moment_gravity: Option<[f64; 3]>,
    ) -> Vec<Vec3> {
        if intrinsic {
            let mut is_free = vec![false; self.vertex_count()];
            for &j in free {
                is_free[j] = true;
            }
            if let Some(updated) = crate::deformation::intrinsic_update(
                &self.rest,
                x,
                self.goal,
                &is_free,
                self.clamp.tangent,
                moment_gravity.map(|acceleration| BodyLoad {
                    acceleration,
                    weights: &self.mass_shares,
                }),
            ) {
                return free
                    .iter()
                    .map(|&j| sub(updated[j], self.rest[j]))
                    .collect();
            }
        }
        self.corrections(x, free)
    }

    /// Anderson-accelerated (type II) inner loop at ramp position `t` on the fixed-point map
    /// `G(X) = X + F⁻¹ (x_goal - S(X))` or its form in intrinsic coordinates (see
    /// [`StrandRun::fast_corrections`]; chosen by the first settle), safeguarded: an iterate
    /// that does not lower the best residual (or whose settle fails) is rejected and the next
    /// iterate starts from the best one; consecutive rejections (`growth_limit`, a test's
    /// `fast.search_rejections`) fail the attempt, and so does a best residual that has not
    /// halved in `fast.stall_window` settles. With `resume`, the first settle is its
    /// evaluation instead of a new one (it must be the settle the current rest shape would
    /// get), and the Anderson history starts from its memory where the first settle picks the
    /// map that memory was built on (the position update). What else ends it, and how a
    /// rejection is followed, depends on `kind` (see [`AttemptKind`]). A test that converges
    /// leaves its memory in `test_memory`.
    pub(super) async fn anderson_attempt(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
        kind: AttemptKind,
        resume: Option<Resume>,
    ) -> Result<Attempt, PreloadError> {
        let s = ctx.settings;
        self.phase = match kind {
            AttemptKind::Full => Phase::Polish,
            AttemptKind::Ramp => Phase::Ramp,
            AttemptKind::Check => Phase::RampCheck,
            AttemptKind::Test => Phase::SearchTest,
        };
        let rejection_limit = match kind {
            AttemptKind::Test => s.fast.search_rejections.min(s.growth_limit),
            AttemptKind::Full | AttemptKind::Ramp | AttemptKind::Check => s.growth_limit,
        };
        let status_ends = kind != AttemptKind::Full;
        let beta = s.fast.mixing;
        let free = self.free_vertices(t);
        let mut z = pack(free.iter().map(|&j| &self.rest[j]));
        let mut history = AndersonHistory::new(s.fast.memory);
        let mut previous: Option<(Vec<f64>, Vec<f64>)> = None;
        let (mut reuse, memory) = match resume {
            Some(r) => (Some(r.evaluation), r.memory),
            None => (None, None),
        };
        if let Some(m) = memory {
            // The memory of the test at the same pin count and stop: the same free vertices.
            debug_assert_eq!(m.previous.0.len(), z.len());
            history = m.history;
            previous = Some(m.previous);
        }
        let mut best: Option<(Vec<f64>, Vec<f64>, f64)> = None;
        let mut rejected = 0;
        // The best residual after each settle of this attempt (for `fast.stall_window`).
        let mut best_after: Vec<f64> = Vec::new();
        // Which fixed-point map this attempt iterates (see `fast.intrinsic_above`; the
        // moment correction), decided by its first settle so that every secant in the
        // history is one of the same map.
        let mut intrinsic = false;
        let mut moment_corrected = false;
        for settle in 0..s.fast.max_iterations {
            unpack(&z, &free, &mut self.rest);
            let ev = match reuse.take() {
                Some(ev) => ev,
                None => self.evaluate(ctx, t, &free).await?,
            };
            if settle == 0 {
                self.toppled = self.fell(ev.residual, s.fast.topple_limit);
            }
            let fell = match kind {
                AttemptKind::Ramp if settle == 0 => {
                    self.fell(ev.residual, s.fast.topple_abandon_limit)
                }
                AttemptKind::Check => self.fell(ev.residual, s.fast.topple_abandon_limit),
                AttemptKind::Test => self.fell(ev.residual, s.fast.topple_limit),
                AttemptKind::Ramp | AttemptKind::Full => false,
            };
            if fell {
                return Ok(Attempt::Failed(FailureReason::Fell));
            }
            if settle == 0 {
                intrinsic = s
                    .fast
                    .intrinsic_above
                    .is_some_and(|above| ev.residual > above);
                if intrinsic {
                    // A resumed memory holds secants of the position update only.
                    history.clear();
                    previous = None;
                }
                // Not in the pin search's tests, nor after a topple: there the settled shape's
                // moment is that of a strand falling, not of one holding itself up.
                moment_corrected = intrinsic && kind != AttemptKind::Test && !self.toppled;
            }
            let usable = ev.settled.report.status.is_converged()
                && ev.residual.is_finite()
                && ev.settled.state.positions.iter().all(|p| is_finite(*p));
            if usable && ev.residual <= tolerance {
                if !free.is_empty() {
                    self.residual = ev.residual;
                }
                if kind == AttemptKind::Test {
                    self.test_memory = previous
                        .filter(|_| !intrinsic)
                        .map(|previous| AndersonMemory { history, previous });
                }
                self.warm = Some(ev.settled.state);
                return Ok(Attempt::Converged);
            }
            let improved = usable && best.as_ref().is_none_or(|b| ev.residual < b.2);
            let best_now = if improved {
                ev.residual
            } else {
                best.as_ref().map_or(f64::INFINITY, |b| b.2)
            };
            best_after.push(best_now);
            if let Some(window) = s.fast.stall_window
                && settle >= window
                && best_now > 0.5 * best_after[settle - window]
            {
                // Not halved in `window` settles: this load is not converging at the rate an
                // attempt that gets there does; a halved step or the pin search answers it
                // sooner than the attempt cap would.
                return Ok(Attempt::Failed(FailureReason::Stalled));
            }
            if improved {
                rejected = 0;
                self.residual = ev.residual;
                let g = pack(&self.fast_corrections(
                    &ev.settled.state.positions,
                    &free,
                    intrinsic,
                    moment_corrected.then_some(ctx.full_load.gravity),
                ));
                self.warm = Some(ev.settled.state);
                if let Some((pz, pg)) = &previous {
                    history.push(difference(&z, pz), difference(&g, pg));
                }
                let next = history.step(&z, &g, beta);
                previous = Some((z.clone(), g.clone()));
                best = Some((z, g, ev.residual));
                z = next;
            } else {
                rejected += 1;
                let failure = if usable {
                    FailureReason::Growing
                } else {
                    FailureReason::SettleStatus
                };
                // Without a best iterate (the very first settle failed) there is nothing to fall
                // back on.
                let give_up = rejected >= rejection_limit
                    || (status_ends && !ev.settled.report.status.is_converged());
                let Some((bz, bg, _)) = best.as_ref().filter(|_| !give_up) else {
                    return Ok(Attempt::Failed(failure));
                };
                previous = Some((bz.clone(), bg.clone()));
                if usable && kind != AttemptKind::Test {
                    // The rejected iterate is still a secant of the map: keep it (relative to
                    // the best iterate) and take the Anderson step from the best one.
                    let g = pack(&self.fast_corrections(
                        &ev.settled.state.positions,
                        &free,
                        intrinsic,
                        moment_corrected.then_some(ctx.full_load.gravity),
                    ));
                    history.push(difference(&z, bz), difference(&g, bg));
                    z = history.step(bz, bg, beta);
                } else {
                    history.clear();
                    let damping = beta * 0.5_f64.powi(rejected as i32);
                    z = bz.iter().zip(bg).map(|(a, b)| a + damping * b).collect();
                }
            }
        }
        Ok(Attempt::Failed(FailureReason::IterationCap))
    }
}

fn pack<'p>(points: impl IntoIterator<Item = &'p [f64; 3]>) -> Vec<f64> {
    points.into_iter().flat_map(|p| p.iter().copied()).collect()
}

/// Write `z` (as [`pack`] made it) back into `points` at `indices`.
fn unpack(z: &[f64], indices: &[usize], points: &mut [[f64; 3]]) {
    for (&j, c) in indices.iter().zip(z.chunks_exact(3)) {
        points[j] = [c[0], c[1], c[2]];
    }
}

fn difference(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// The differences of the last iterates and fixed-point residuals, oldest first.
struct AndersonHistory {
    memory: usize,
    dz: VecDeque<Vec<f64>>,
    dg: VecDeque<Vec<f64>>,
}

impl AndersonHistory {
    fn new(memory: usize) -> AndersonHistory {
        AndersonHistory {
            memory,
            dz: VecDeque::new(),
            dg: VecDeque::new(),
        }
    }

    fn clear(&mut self) {
        self.dz.clear();
        self.dg.clear();
    }

    fn push(&mut self, dz: Vec<f64>, dg: Vec<f64>) {
        if self.dz.len() == self.memory {
            self.dz.pop_front();
            self.dg.pop_front();
        }
        self.dz.push_back(dz);
        self.dg.push_back(dg);
    }

    /// Type-II Anderson step: `γ = argmin |g - ΔG γ|`, `z + β g - (ΔZ + β ΔG) γ`. The least-squares
    /// problem is solved by modified Gram-Schmidt QR; while it is ill-conditioned the oldest
    /// column is dropped.
    fn step(&mut self, z: &[f64], g: &[f64], beta: f64) -> Vec<f64> {
        loop {
            let m = self.dg.len();
            if m == 0 {
                return z.iter().zip(g).map(|(a, b)| a + beta * b).collect();
            }
            if let Some(gamma) = least_squares(&self.dg, g) {
                let mut out: Vec<f64> = z.iter().zip(g).map(|(a, b)| a + beta * b).collect();
                for (k, gk) in gamma.iter().enumerate() {
                    for (i, o) in out.iter_mut().enumerate() {
                        *o -= gk * (self.dz[k][i] + beta * self.dg[k][i]);
                    }
                }
                return out;
            }
            self.dz.pop_front();
            self.dg.pop_front();
        }
    }
}

/// Least squares `min |b - A γ|` for the columns `a` by modified Gram-Schmidt, or `None` when the
/// columns are nearly dependent (a diagonal of R below 1e-10 of the largest column norm).
fn least_squares(a: &VecDeque<Vec<f64>>, b: &[f64]) -> Option<Vec<f64>> {
    let m = a.len();
    let mut q: Vec<Vec<f64>> = a.iter().cloned().collect();
    let mut r = vec![vec![0.0; m]; m];
    let largest = a
        .iter()
        .map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    if !(largest > 0.0 && largest.is_finite()) {
        return None;
    }
    for k in 0..m {
        for i in 0..k {
            let d: f64 = q[i].iter().zip(&q[k]).map(|(x, y)| x * y).sum();
            r[i][k] = d;
            let (head, tail) = q.split_at_mut(k);
            for (y, x) in tail[0].iter_mut().zip(&head[i]) {
                *y -= d * x;
            }
        }
        let norm = q[k].iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm.is_nan() || norm <= 1e-10 * largest {
            return None;
        }
        r[k][k] = norm;
        for x in &mut q[k] {
            *x /= norm;
        }
    }
    let rhs: Vec<f64> = q
        .iter()
        .map(|c| c.iter().zip(b).map(|(x, y)| x * y).sum())
        .collect();
    let mut gamma = vec![0.0; m];
    for k in (0..m).rev() {
        let mut v = rhs[k];
        for i in k + 1..m {
            v -= r[k][i] * gamma[i];
        }
        gamma[k] = v / r[k][k];
    }
    gamma.iter().all(|x| x.is_finite()).then_some(gamma)
}

//! Backward-Euler stepping of one strand whose clamp moves with a rigid scalp.
//!
//! # Frame
//!
//! The strand problem is solved in the scalp's frame ("local": the groom's space carried by
//! the scalp's rigid transform `T(t)`), where the clamp and the pins are fixed, so the model's
//! clamp, pins and rest data are those of the static problem. Elastic energy is invariant
//! under a rigid motion; gravity is turned into the local frame (`Rᵀ g`) and the inertia
//! target is the world prediction pulled back, `y = T(t₁)⁻¹ (x₀ + h v₀ / (1 + α h))`. Since
//! `T(t₁)` preserves distances, `½ Σ m |x − y|² / h²` in local coordinates is exactly the world
//! inertia term, so the step is backward Euler in the world frame, with the fictitious forces
//! of the moving frame included exactly, not linearised. Positions and velocities are kept in
//! world coordinates (groom units).
//!
//! # Energy and momentum
//!
//! Without damping and with the scalp at rest, backward Euler dissipates: for a convex
//! potential `E_{n+1} + K_{n+1} + ½ |v_{n+1} − v_n|²_M ≤ E_n + K_n` (the step minimises the
//! incremental potential, see [`crate::strand::Inertia`]); the loss per step is of order
//! `(ω h)²` of a mode's energy, so stiff stretch modes (`ω h ≫ 1`) are damped out within a
//! step (unconditional stability) while the bending modes that carry the hair's motion
//! (`ω h ≪ 1` at fine steps) keep their energy longer. The clamp exerts the force and torque
//! that move the strand with the scalp, so linear and angular momentum are not conserved (they
//! are not meant to be). Internal DOFs (DER twists) carry no inertia and are solved
//! quasi-statically in every step.

use preload_settle::{SettleError, SettleStatus, StrandProblem, StrandReport};
use std::sync::Arc;

use super::StepStart;
use super::motion::{Motion, RigidTransform};
use crate::band::Band;
use crate::linsolve::ReducedPattern;
use crate::model::RodModel;
use crate::newton::{NewtonSettle, Strand};
use crate::settings_error::SettingsError;
use crate::strand::{Inertia, Iterate, StrandSystem};

/// Settings of the time stepper. Plain data; [`StepSettings::validate`] checks them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepSettings {
    /// Output frames per second, 1/s, in [1, 10000]. Default 24.
    pub fps: f64,
    /// Backward-Euler steps per frame (the step is `1 / (fps · substeps)` s), in [1, 10000].
    /// Default 1.
    pub substeps: u32,
    /// Mass-proportional Rayleigh damping `α`, 1/s: a damping force `−α m v` on every vertex
    /// (it also damps rigid motion relative to the world, like air drag). Default 0.
    pub mass_damping: f64,
    /// Stiffness-proportional Rayleigh damping `β`, s: a damping force `−β K v`, `K` the
    /// (per-element projected) stiffness at the start of each step; a mode of frequency `ω`
    /// gets the damping ratio `β ω / 2`. Default 0.
    pub stiffness_damping: f64,
    /// A step whose solve does not converge is retried as two half steps, and so on, at most
    /// this many halvings deep (up to `2^max_splits` steps in its place; 0: never). Default 3.
    pub max_splits: u32,
    /// Newton (or SQP) iteration cap of one step's solve (`preload simulate` uses it in place
    /// of `settle.max_iterations`). Default 500: a step from the groom whose rest shape does
    /// not hold it (an artist map, no preload) moves far in its first steps (measured on
    /// Sintel with a map 1 → 0.5: 11 first steps needed more than 100 iterations, none more
    /// than 500).
    pub max_iterations: u32,
}

impl Default for StepSettings {
    fn default() -> Self {
        StepSettings {
            fps: 24.0,
            substeps: 1,
            mass_damping: 0.0,
            stiffness_damping: 0.0,
            max_splits: 3,
            max_iterations: 500,
        }
    }
}

impl StepSettings {
    /// Check every field's range; the error names the field (`dynamics.fps`, ...).
    pub fn validate(&self) -> Result<(), SettingsError> {
        SettingsError::check_closed(
            "dynamics.fps",
            self.fps,
            1.0,
            1e4,
            "frames per second, from one to a high-speed camera's",
        )?;
        SettingsError::check_closed(
            "dynamics.substeps",
            f64::from(self.substeps),
            1.0,
            1e4,
            "steps per frame",
        )?;
        SettingsError::check_count("dynamics.max_iterations", self.max_iterations)?;
        SettingsError::check_non_negative("dynamics.mass_damping", self.mass_damping)?;
        SettingsError::check_non_negative("dynamics.stiffness_damping", self.stiffness_damping)?;
        SettingsError::check_closed(
            "dynamics.max_splits",
            f64::from(self.max_splits),
            0.0,
            16.0,
            "halvings: up to 2^16 steps in place of one",
        )?;
        Ok(())
    }

    /// The length of one step, s.
    pub fn step(&self) -> f64 {
        1.0 / (self.fps * f64::from(self.substeps))
    }
}

/// What solves one step's incremental potential: a backend holding the strand problem, which
/// the stepper sets the inertia term and the local gravity on before each solve.
pub trait StepSolver<'a, M: RodModel>: Send {
    /// The strand problem.
    fn system(&self) -> &StrandSystem<'a, M>;
    /// The strand problem, to set the inertia term and gravity on.
    fn system_mut(&mut self) -> &mut StrandSystem<'a, M>;
    /// Minimise the problem's total energy (inertia term included) from `it`.
    fn solve(&mut self, it: Iterate<M::Frames>) -> (Iterate<M::Frames>, StrandReport);
}

/// The Newton backend as a step solver.
pub struct NewtonStep<'a, M: RodModel> {
    newton: &'a NewtonSettle<M>,
    strand: Strand<'a, M>,
}

impl<'a, M: RodModel> NewtonStep<'a, M> {
    /// The step solver of `problem` on `newton`.
    pub fn new(
        newton: &'a NewtonSettle<M>,
        problem: &StrandProblem<'_>,
    ) -> Result<NewtonStep<'a, M>, SettleError> {
        newton.settings().validate()?;
        let sys = StrandSystem::new(newton.model(), problem, newton.settings().arc_length_steps)?;
        let pattern: Arc<ReducedPattern> = newton
            .pattern_for(newton.model().dof_count(&sys.rest), sys.fixed_list.clone())
            .ok_or_else(|| SettleError::Unsupported("sparse symbolic analysis failed".into()))?;
        Ok(NewtonStep {
            newton,
            strand: Strand {
                sys,
                settings: newton.settings(),
                pattern,
            },
        })
    }
}

impl<'a, M: RodModel> StepSolver<'a, M> for NewtonStep<'a, M> {
    fn system(&self) -> &StrandSystem<'a, M> {
        &self.strand.sys
    }
    fn system_mut(&mut self) -> &mut StrandSystem<'a, M> {
        &mut self.strand.sys
    }
    fn solve(&mut self, it: Iterate<M::Frames>) -> (Iterate<M::Frames>, StrandReport) {
        self.newton.iterate_from(&self.strand, it)
    }
}

/// The energies of a strand's state, J.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Energies {
    /// Kinetic energy `½ Σ m |v|²`.
    pub kinetic: f64,
    /// Elastic (internal) energy.
    pub elastic: f64,
    /// Gravitational potential `−Σ m g·x` (world positions, metres from the groom's origin).
    pub gravity: f64,
}

impl Energies {
    /// Their sum.
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity
    }
}

/// The largest stretch of a segment a step may end with, over the segment's length at the
/// start of the simulation: hair stretches by far less than this under any motion a head makes
/// (its stretch stiffness is thousands of times its weight), so a step beyond it was driven by
/// a motion no strand could follow (a translation of kilometres in a frame), and it fails.
pub const MAX_STEP_STRETCH: f64 = 0.1;

/// One step of one strand, possibly split into shorter ones (see [`StepSettings::max_splits`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The status of the solve that decided it: converged, or the first failed solve of the
    /// shortest steps tried.
    pub status: SettleStatus,
    /// Solver iterations of every solve, the failed ones before a split included.
    pub solver_iterations: u64,
    /// How many times a step was split in two.
    pub splits: u32,
    /// The largest force residual of the solves that made the step (relative to the weight).
    pub residual: f64,
    /// The largest stretch (or compression) of a segment at the end of the step, over its
    /// length at the start of the simulation (0 unstretched; see [`MAX_STEP_STRETCH`]).
    pub stretch: f64,
}

impl StepReport {
    /// Whether every solve that made the step converged and the strand is stretched by at most
    /// [`MAX_STEP_STRETCH`].
    pub fn is_converged(&self) -> bool {
        self.status.is_converged() && self.stretch <= MAX_STEP_STRETCH
    }
}

/// One strand stepped in time by backward Euler (see the module documentation).
pub struct StrandStepper<'a, M: RodModel, S: StepSolver<'a, M>> {
    solver: S,
    it: Iterate<M::Frames>,
    world: Vec<[f64; 3]>,
    velocity: Vec<[f64; 3]>,
    gravity: [f64; 3],
    settings: StepSettings,
    /// Segment lengths at the start, groom units (what [`StepReport::stretch`] is relative to).
    start_lengths: Vec<f64>,
    _model: std::marker::PhantomData<&'a M>,
}

impl<'a, M: RodModel, S: StepSolver<'a, M>> StrandStepper<'a, M, S> {
    /// A stepper at the state `start` (positions in groom units, in the scalp's frame: the
    /// groom as it is at rest on the scalp; internal DOFs in the shared state layout, empty for
    /// their rest values), at rest, with the scalp at `pose`.
    pub fn new(mut solver: S, at: &StepStart<'_>) -> Result<StrandStepper<'a, M, S>, SettleError> {
        let (start, pose, settings) = (at.start, at.pose, at.settings);
        settings.validate()?;
        let sys = solver.system();
        if start.positions.len() != sys.n_vertices {
            return Err(SettleError::InvalidInput {
                strand: sys.strand,
                vertex: None,
                message: format!(
                    "start state has {} vertices, the strand {}",
                    start.positions.len(),
                    sys.n_vertices
                ),
            });
        }
        // The start is the groom as given: never re-chained (`false`).
        let q = sys.start(Some(start), |_, _| false)?;
        let gravity = sys.acceleration;
        let world = (0..sys.n_vertices)
            .map(|i| pose.apply(&sys.groom_position(&q, i)))
            .collect();
        let velocity = vec![[0.0; 3]; sys.n_vertices];
        let start_lengths = segment_lengths(&start.positions);
        let sys = solver.system_mut();
        sys.set_acceleration(pose.rotate_inverse(&gravity));
        let it = sys.iterate_at(q);
        Ok(StrandStepper {
            solver,
            it,
            world,
            velocity,
            gravity,
            settings,
            start_lengths,
            _model: std::marker::PhantomData,
        })
    }

    /// The strand problem.
    pub fn system(&self) -> &StrandSystem<'a, M> {
        self.solver.system()
    }

    /// One step of `h` seconds from `t0` under `motion`: a backward-Euler step
    /// ([`StrandStepper::step`]), or where its solve does not converge two half steps, and so
    /// on ([`StepSettings::max_splits`]). A step whose shortest parts still fail advances with
    /// the solver's last iterate (reported in the status).
    pub fn advance(&mut self, motion: &Motion, t0: f64, h: f64) -> StepReport {
        self.advance_within(motion, t0, h, self.settings.max_splits)
    }

    fn advance_within(&mut self, motion: &Motion, t0: f64, h: f64, splits: u32) -> StepReport {
        let saved =
            (splits > 0).then(|| (self.it.clone(), self.world.clone(), self.velocity.clone()));
        let r = self.step(&motion.at(t0 + h), h);
        let first = StepReport {
            status: r.status,
            solver_iterations: u64::from(r.solver_iterations),
            splits: 0,
            residual: r.residual,
            stretch: self.stretch(),
        };
        let Some((it, world, velocity)) = saved.filter(|_| !first.is_converged()) else {
            return first;
        };
        self.it = it;
        self.world = world;
        self.velocity = velocity;
        let a = self.advance_within(motion, t0, 0.5 * h, splits - 1);
        let b = self.advance_within(motion, t0 + 0.5 * h, 0.5 * h, splits - 1);
        StepReport {
            status: if a.status.is_converged() {
                b.status
            } else {
                a.status
            },
            solver_iterations: first.solver_iterations + a.solver_iterations + b.solver_iterations,
            splits: 1 + a.splits + b.splits,
            residual: a.residual.max(b.residual),
            stretch: a.stretch.max(b.stretch),
        }
    }

    /// The largest stretch of a segment now, over its length at the start (see
    /// [`StepReport::stretch`]); infinite for a non-finite state.
    fn stretch(&self) -> f64 {
        let now = segment_lengths(&self.local_positions());
        now.iter()
            .zip(&self.start_lengths)
            .map(|(l, l0)| {
                // Shortened as much as lengthened: hair does not compress either.
                let s = (l / l0 - 1.0).abs();
                if s.is_finite() { s } else { f64::INFINITY }
            })
            .fold(0.0, f64::max)
    }

    /// One backward-Euler step of `h` seconds to the scalp pose `pose` (at the step's end).
    /// The state advances whatever the solver's status (a step that did not converge is
    /// reported, the caller decides), except to a non-finite iterate: then it stays where it
    /// was (carried by the scalp).
    pub fn step(&mut self, pose: &RigidTransform, h: f64) -> StrandReport {
        let alpha = self.settings.mass_damping;
        let beta = self.settings.stiffness_damping;
        let damp = 1.0 + alpha * h;
        let gravity = self.gravity;
        let sys = self.solver.system_mut();
        let model = sys.model;
        let n = self.it.q.len();
        let mut weight = vec![0.0; n];
        let mut target = self.it.q.clone();
        for i in 0..sys.n_vertices {
            let k = model.vertex_dof(i);
            let (x, v) = (self.world[i], self.velocity[i]);
            let predicted = [
                x[0] + h * v[0] / damp,
                x[1] + h * v[1] / damp,
                x[2] + h * v[2] / damp,
            ];
            let local = sys.frame.to_si(&pose.apply_inverse(&predicted));
            target[k..k + 3].copy_from_slice(&local);
            let w = sys.masses[i] * damp / (h * h);
            weight[k..k + 3].iter_mut().for_each(|x| *x = w);
        }
        let stiffness = (beta > 0.0).then(|| {
            let mut k = Band::zeros(n, model.bandwidth());
            model.hessian(&sys.rest, &self.it.frames, &self.it.q, true, &mut k);
            k.scale(beta / h);
            (k, self.it.q.clone())
        });
        sys.inertia = Some(Inertia {
            weight,
            target,
            stiffness,
        });
        sys.set_acceleration(pose.rotate_inverse(&gravity));
        // The current state on the new step's potential (frames kept).
        let mut it = Iterate {
            q: std::mem::take(&mut self.it.q),
            frames: self.it.frames.clone(),
            energy: 0.0,
            grad: std::mem::take(&mut self.it.grad),
        };
        it.energy = sys.gradient(&it.frames, &it.q, &mut it.grad);
        let backup = (it.q.clone(), it.frames.clone());
        let (mut it, report) = self.solver.solve(it);
        if !it.q.iter().all(|v| v.is_finite()) {
            it.q = backup.0;
            it.frames = backup.1;
        }
        self.it = it;
        let sys = self.solver.system();
        for i in 0..sys.n_vertices {
            let x = pose.apply(&sys.groom_position(&self.it.q, i));
            let old = self.world[i];
            self.velocity[i] = [
                (x[0] - old[0]) / h,
                (x[1] - old[1]) / h,
                (x[2] - old[2]) / h,
            ];
            self.world[i] = x;
        }
        report
    }

    /// World positions, groom units.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.world
    }

    /// Positions in the scalp's frame (where the groom is at rest), groom units.
    pub fn local_positions(&self) -> Vec<[f64; 3]> {
        let sys = self.solver.system();
        (0..sys.n_vertices)
            .map(|i| sys.groom_position(&self.it.q, i))
            .collect()
    }

    /// The energies of the current state.
    pub fn energies(&self) -> Energies {
        let sys = self.solver.system();
        let upm = sys.frame.units_per_meter;
        let g = self.gravity;
        let mut kinetic = 0.0;
        let mut potential = 0.0;
        for ((m, v), x) in sys.masses.iter().zip(&self.velocity).zip(&self.world) {
            kinetic += 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / (upm * upm);
            potential -= m * (g[0] * x[0] + g[1] * x[1] + g[2] * x[2]) / upm;
        }
        Energies {
            kinetic,
            elastic: sys.model.energy(&sys.rest, &self.it.frames, &self.it.q),
            gravity: potential,
        }
    }
}

/// The lengths of the segments of a polyline.
fn segment_lengths(points: &[[f64; 3]]) -> Vec<f64> {
    points
        .windows(2)
        .map(|w| {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .collect()
}

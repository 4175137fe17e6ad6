//! The one strand problem every settle backend builds on.
//!
//! A settle of one strand minimises the total energy `E(q) = E_int(q) − Σ_i m_i a·x_i` over
//! the DOF vector `q` (vertex positions and the model's internal DOFs) with the model's
//! clamped DOFs and the pinned vertices held. [`StrandSystem`] is that problem, built once per
//! strand from a [`StrandProblem`]: the [`SiFrame`] (metres, origin on the clamp root), the
//! validated rest data, load and pins, the external force and the strand's weight, the held
//! DOFs, the starting point (rest shape or warm start, re-chained where that helps, placed on
//! the pins), and the energy, gradient, residual and trial-point helpers on it.
//!
//! The Newton backend (`crate::newton`) and the constrained backend (`preload-qp`) both use it;
//! what is specific to a backend (a factorisation pattern, colliders) sits beside it in that
//! backend. A time stepper (`crate::dynamics`) sets its inertia term ([`Inertia`], from
//! [`StrandSystem::masses`]) in [`StrandSystem::inertia`], which [`StrandSystem::energy`],
//! [`StrandSystem::gradient`] and [`StrandSystem::hessian`] add; it does not copy them.
//!
//! Files: `frame` (units), `inertia` (a time step's inertia term), `rest` (validation of the
//! rest data), `pins` (pin
//! validation and the start that meets them), `warm` (warm starts), `energy` (energy and
//! residual), `trial` (iterates and the arc-length trial curve).

mod energy;
mod frame;
mod inertia;
mod pins;
mod rest;
mod trial;
mod warm;

pub use energy::ResidualCheck;
pub use frame::SiFrame;
pub use inertia::Inertia;
pub use rest::{invalid, prepare_strand_rest, vertex_masses};
pub use trial::Iterate;
pub use warm::{held_prefix, load_warm_start, rebuild_with_rest_lengths};

use preload_settle::{SettleError, StrandProblem, StrandState};

use crate::model::RodModel;

/// Standard gravity, m/s²: the force scale of an unloaded strand's residual.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Everything fixed during one strand's settle, in SI (see the module documentation).
pub struct StrandSystem<'a, M: RodModel> {
    /// The rod model.
    pub model: &'a M,
    /// The model's rest data (SI, root on the origin).
    pub rest: M::Rest,
    /// The strand's index in its groom (for error messages).
    pub strand: usize,
    /// Groom units to SI and back.
    pub frame: SiFrame,
    /// Body acceleration `factor · gravity`, m/s².
    pub acceleration: [f64; 3],
    /// Lumped mass of every vertex, kg.
    pub masses: Vec<f64>,
    /// External force on every DOF (zero on internal DOFs), N.
    pub force: Vec<f64>,
    /// Whether each DOF is a vertex coordinate.
    pub is_position: Vec<bool>,
    /// The DOFs the model's clamp holds (at their rest values), in the model's order.
    pub clamped: Vec<usize>,
    /// Every vertex's pin position, SI (`None`: not pinned).
    pub pins: Vec<Option<[f64; 3]>>,
    /// Whether each DOF is held (clamp or pin).
    pub fixed: Vec<bool>,
    /// The held DOFs, sorted.
    pub fixed_list: Vec<usize>,
    /// The free DOFs, sorted.
    pub free: Vec<usize>,
    /// Residual scale of each DOF: W for coordinates, W L for internal DOFs.
    pub scale: Vec<f64>,
    /// The strand's weight W (under standard gravity when unloaded), N.
    pub weight: f64,
    /// Rest length L, m.
    pub length: f64,
    /// Number of vertices.
    pub n_vertices: usize,
    /// When the pins hold exactly the vertices `1..=k`, `Some(k)` (see [`held_prefix`]).
    pub held_prefix: Option<usize>,
    /// Whether trial points follow the arc-length preserving curve (only with a held prefix,
    /// see [`StrandSystem::trial_point`]).
    pub arc_length: bool,
    /// The inertia term of an implicit time step ([`Inertia`]), added to the energy, gradient
    /// and Hessian when set; `None` (a static settle) from [`StrandSystem::new`].
    pub inertia: Option<Inertia>,
}

impl<'a, M: RodModel> StrandSystem<'a, M> {
    /// The strand problem of `problem` for `model`, validated (errors name the strand and
    /// vertex). `arc_length` asks for the arc-length trial curve where a held prefix allows it.
    ///
    /// A strand whose weight is not finite and positive is rejected by every backend (decided
    /// once): the residual is measured against it, so no tolerance would mean anything.
    pub fn new(
        model: &'a M,
        problem: &StrandProblem<'_>,
        arc_length: bool,
    ) -> Result<StrandSystem<'a, M>, SettleError> {
        let s = problem.strand;
        let load = problem.load;
        if !(load.gravity.iter().all(|v| v.is_finite()) && load.factor.is_finite()) {
            return Err(invalid(s, None, "non-finite load"));
        }
        let (rest, length) = prepare_strand_rest(model, problem)?;
        let n_vertices = model.vertex_count(&rest);
        let n_dofs = model.dof_count(&rest);
        let frame = SiFrame {
            root: problem.clamp.root,
            units_per_meter: problem.units_per_meter,
        };
        let mut is_position = vec![false; n_dofs];
        for i in 0..n_vertices {
            let k = model.vertex_dof(i);
            is_position[k..k + 3].iter_mut().for_each(|p| *p = true);
        }

        // Held DOFs: the clamp, and the coordinates of pinned vertices it does not hold.
        let clamped = model.clamped_dofs(&rest);
        let mut fixed = vec![false; n_dofs];
        for &d in &clamped {
            if d >= n_dofs {
                return Err(SettleError::Unsupported(format!(
                    "model clamps DOF {d} of {n_dofs}"
                )));
            }
            fixed[d] = true;
        }
        let pins = pins::pin_targets(problem, &frame, n_vertices)?;
        for (i, _) in pins.iter().enumerate().filter(|(_, p)| p.is_some()) {
            let k = model.vertex_dof(i);
            fixed[k..k + 3].iter_mut().for_each(|f| *f = true);
        }
        let fixed_list: Vec<usize> = (0..n_dofs).filter(|&d| fixed[d]).collect();
        let free: Vec<usize> = (0..n_dofs).filter(|&d| !fixed[d]).collect();

        let masses = model.vertex_masses(&rest);
        let a = load.acceleration();
        let a_norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let mut force = vec![0.0; n_dofs];
        for (i, m) in masses.iter().enumerate() {
            let k = model.vertex_dof(i);
            for c in 0..3 {
                force[k + c] = m * a[c];
            }
        }
        let total_mass: f64 = masses.iter().sum();
        let weight = total_mass
            * if a_norm > 0.0 {
                a_norm
            } else {
                STANDARD_GRAVITY
            };
        if !(weight > 0.0 && weight.is_finite() && length > 0.0) {
            return Err(invalid(
                s,
                None,
                format!(
                    "strand weight {weight:e} N and length {length:e} m must be positive and \
                     finite"
                ),
            ));
        }
        let scale = is_position
            .iter()
            .map(|&p| if p { weight } else { weight * length })
            .collect();
        let held_prefix = held_prefix(problem.pins);
        Ok(StrandSystem {
            model,
            rest,
            strand: s,
            frame,
            acceleration: a,
            masses,
            force,
            is_position,
            clamped,
            pins,
            fixed,
            fixed_list,
            free,
            scale,
            weight,
            length,
            n_vertices,
            held_prefix,
            arc_length: arc_length && held_prefix.is_some(),
            inertia: None,
        })
    }

    /// Set the body acceleration to `a` (m/s², e.g. gravity turned into a moving frame): the
    /// external force follows. The weight and the residual scales stay those of
    /// [`StrandSystem::new`] (a rotated gravity has the same magnitude).
    pub fn set_acceleration(&mut self, a: [f64; 3]) {
        self.acceleration = a;
        for (i, m) in self.masses.iter().enumerate() {
            let k = self.model.vertex_dof(i);
            for (f, ac) in self.force[k..k + 3].iter_mut().zip(a) {
                *f = m * ac;
            }
        }
    }

    /// The starting DOF vector: the rest configuration, or `warm` (positions in groom units,
    /// then the non-position DOFs in DOF order, see [`load_warm_start`]); with the clamp at its
    /// rest values and the pins met by moving the free vertices with them (`pins::place_pinned`).
    ///
    /// A warm start is also re-chained with the rest edge lengths
    /// ([`rebuild_with_rest_lengths`]) from the end of the pins' leading run `1..=k` (`k = 0`
    /// without one); the re-chained start is kept when its total energy is lower (a real
    /// equilibrium of the same rest shape stays untouched) and `keep_rebuilt(rebuilt, warm)`
    /// agrees (a backend's own condition, e.g. no deeper into a collider). With a held prefix
    /// the two candidates are compared as they are; with pins after a free vertex (a map that
    /// falls towards the tip holds a suffix) re-chaining moves those pinned vertices, so both
    /// candidates are first placed on the pins and compared placed. Why there too: the preload
    /// update changes the rest lengths by about 1 %, and a warm span held at both ends carries
    /// that strain into its start (measured on a clamped span pinned at the tip: a start
    /// residual of 1e5 times the weight, and 74 iterations on an indefinite Hessian before
    /// Newton's quadratic phase).
    pub fn start(
        &self,
        warm: Option<&StrandState>,
        keep_rebuilt: impl Fn(&[f64], &[f64]) -> bool,
    ) -> Result<Vec<f64>, SettleError> {
        let model = self.model;
        let rest_q = model.rest_dofs(&self.rest);
        let mut q = rest_q.clone();
        let Some(w) = warm else {
            self.meet_pins(&mut q, &rest_q);
            return Ok(q);
        };
        let to_si = |p: &[f64; 3]| self.frame.to_si(p);
        load_warm_start(model, self.strand, w, &to_si, &self.is_position, &mut q)?;
        if let Some(prefix) = self.held_prefix {
            let mut rebuilt = q.clone();
            rebuild_with_rest_lengths(model, &rest_q, &mut rebuilt, self.n_vertices, prefix);
            if self.start_energy(&rebuilt) < self.start_energy(&q) && keep_rebuilt(&rebuilt, &q) {
                q = rebuilt;
            }
            self.meet_pins(&mut q, &rest_q);
            return Ok(q);
        }
        let leading = (1..self.n_vertices)
            .take_while(|&i| self.pins[i].is_some())
            .count();
        let mut rebuilt = q.clone();
        rebuild_with_rest_lengths(model, &rest_q, &mut rebuilt, self.n_vertices, leading);
        self.meet_pins(&mut q, &rest_q);
        self.meet_pins(&mut rebuilt, &rest_q);
        if self.start_energy(&rebuilt) < self.start_energy(&q) && keep_rebuilt(&rebuilt, &q) {
            q = rebuilt;
        }
        Ok(q)
    }

    /// Put the clamped DOFs of `q` at their rest values and meet the pins by moving the free
    /// vertices with them (`pins::place_pinned`).
    fn meet_pins(&self, q: &mut [f64], rest_q: &[f64]) {
        let model = self.model;
        for &d in &self.clamped {
            q[d] = rest_q[d];
        }
        if self.pins.iter().any(Option::is_some) {
            let start: Vec<[f64; 3]> = (0..self.n_vertices)
                .map(|i| {
                    let k = model.vertex_dof(i);
                    [q[k], q[k + 1], q[k + 2]]
                })
                .collect();
            let placed = pins::place_pinned(&start, &self.pins, self.acceleration);
            for (i, p) in placed.iter().enumerate() {
                let k = model.vertex_dof(i);
                q[k..k + 3].copy_from_slice(p);
            }
            // A clamped DOF stays at the clamp, even on a pinned vertex.
            for (i, _) in self.pins.iter().enumerate().filter(|(_, p)| p.is_some()) {
                let k = model.vertex_dof(i);
                for d in k..k + 3 {
                    if self.clamped.contains(&d) {
                        q[d] = rest_q[d];
                    }
                }
            }
        }
    }

    /// Total energy of a candidate start, with model frames built from scratch.
    fn start_energy(&self, q: &[f64]) -> f64 {
        let model = self.model;
        let a = self.acceleration;
        let frames = model.initial_frames(&self.rest, q);
        let external: f64 = (0..self.n_vertices)
            .map(|i| {
                let k = model.vertex_dof(i);
                self.masses[i] * (a[0] * q[k] + a[1] * q[k + 1] + a[2] * q[k + 2])
            })
            .sum();
        model.energy(&self.rest, &frames, q) - external
    }

    /// Vertex `i` of `q` in the groom's units.
    pub fn groom_position(&self, q: &[f64], i: usize) -> [f64; 3] {
        let k = self.model.vertex_dof(i);
        self.frame.to_groom(&q[k..k + 3])
    }

    /// The state of `q`: positions in groom units, then the internal DOFs in DOF order.
    pub fn state(&self, q: &[f64]) -> StrandState {
        StrandState {
            positions: (0..self.n_vertices)
                .map(|i| self.groom_position(q, i))
                .collect(),
            internal: (0..q.len())
                .filter(|&d| !self.is_position[d])
                .map(|d| q[d])
                .collect(),
        }
    }
}

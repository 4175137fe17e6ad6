//! `preload simulate`: the groom in time under a rigid scalp motion, from a configuration.
//!
//! [`load_motion`] turns `--motion` (a preset name or a TOML file) into a
//! [`preload_sim::dynamics::Motion`]; [`DynamicsContext`] is config + groom → time-stepping
//! backend (`newton`, or `qp` with the colliders acting in every step) and gravity;
//! [`DynamicsContext::simulate`] steps every strand frame by frame (strands in parallel) and
//! measures each frame ([`FrameReport`]) and each strand ([`StrandSummary`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use preload_groom::Groom;
use preload_math::vec3::largest_distance;
use preload_settle::{Clamp, Load, Pins, SettleError, StrandProblem, StrandState};
use preload_sim::dynamics::{Dynamics, Keyframe, Motion, PRESETS, StepStart, StrandDynamics};
use rayon::prelude::*;

use crate::config::{BackendKind, Config};
use crate::error::PipelineError;

/// A motion error naming `origin` (file or `--motion` value).
fn motion_error(origin: &str, message: impl Into<String>) -> PipelineError {
    PipelineError::Motion {
        origin: origin.to_string(),
        message: message.into(),
    }
}

/// The centroid of the groom's roots: the default pivot of a motion (groom units).
fn root_centroid(groom: &Groom) -> [f64; 3] {
    let ranges = groom.strand_ranges();
    let mut c = [0.0; 3];
    for r in &ranges {
        let p = groom.points[r.start];
        (0..3).for_each(|k| c[k] += p[k]);
    }
    let n = ranges.len().max(1) as f64;
    c.map(|v| v / n)
}

/// The motion `spec` names for `groom`: a preset (`still`, `turn`, `nod`, `shake`, see
/// [`Motion::preset`]) about the centroid of the groom's roots, or a TOML motion file (see
/// [`parse_motion`]); keys without an axis turn about the groom's up axis, a file without a
/// pivot turns about the root centroid.
pub fn load_motion(spec: &str, groom: &Groom) -> Result<Motion, PipelineError> {
    let pivot = root_centroid(groom);
    let up = groom.up_axis.vector();
    if let Some(m) = Motion::preset(spec, pivot, up) {
        return Ok(m);
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(motion_error(
            spec,
            format!(
                "--motion is neither a preset ({}) nor an existing file",
                PRESETS.join(", ")
            ),
        ));
    }
    let text = preload_groom::read_regular_text(path)
        .map_err(|e| motion_error(&path.display().to_string(), format!("cannot read: {e}")))?;
    Ok(parse_motion(&text, path)?.with_default_pivot(pivot, up))
}

/// A number at `key` of a motion table.
fn number(origin: &str, key: &str, v: &toml::Value) -> Result<f64, PipelineError> {
    match v {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(motion_error(
            origin,
            format!("{key}: expected a number, got {}", other.type_str()),
        )),
    }
}

/// A vector `[x, y, z]` at `key`.
fn vector(origin: &str, key: &str, v: &toml::Value) -> Result<[f64; 3], PipelineError> {
    let toml::Value::Array(a) = v else {
        return Err(motion_error(
            origin,
            format!("{key}: expected [x, y, z], got {}", v.type_str()),
        ));
    };
    if a.len() != 3 {
        return Err(motion_error(
            origin,
            format!("{key}: expected 3 numbers [x, y, z], got {}", a.len()),
        ));
    }
    let mut out = [0.0; 3];
    for (i, x) in a.iter().enumerate() {
        out[i] = number(origin, &format!("{key}[{i}]"), x)?;
    }
    Ok(out)
}

/// Parse a motion file (TOML; `path` is what errors name). Every error names the key:
///
/// ```toml
/// pivot = [0.0, 160.0, 0.0]   # optional, groom units; default: the centroid of the roots
/// [[key]]
/// time = 0.0                  # s, strictly increasing
/// [[key]]
/// time = 0.5
/// translation = [0.0, 0.0, 2.0]  # groom units, default [0, 0, 0]
/// axis = [0.0, 1.0, 0.0]         # default: the groom's up axis
/// angle = 45.0                   # degrees about `axis` through `pivot`, default 0
/// ```
pub fn parse_motion(text: &str, path: &Path) -> Result<Motion, PipelineError> {
    let origin = path.display().to_string();
    let table: toml::Table =
        toml::from_str(text).map_err(|e| motion_error(&origin, format!("invalid TOML: {e}")))?;
    let mut pivot = None;
    let mut keys = None;
    for (name, value) in &table {
        match name.as_str() {
            "pivot" => pivot = Some(vector(&origin, "pivot", value)?),
            "key" => keys = Some(value),
            other => {
                return Err(motion_error(
                    &origin,
                    format!("{other}: unknown key (expected pivot, [[key]])"),
                ));
            }
        }
    }
    let Some(keys) = keys else {
        return Err(motion_error(
            &origin,
            "key: at least one [[key]] table is required",
        ));
    };
    let toml::Value::Array(keys) = keys else {
        return Err(motion_error(
            &origin,
            "key: expected [[key]] tables (an array of tables)",
        ));
    };
    let mut frames = Vec::with_capacity(keys.len());
    for (i, k) in keys.iter().enumerate() {
        let toml::Value::Table(k) = k else {
            return Err(motion_error(
                &origin,
                format!("key[{i}]: expected a table, got {}", k.type_str()),
            ));
        };
        let mut key = Keyframe {
            time: f64::NAN,
            translation: [0.0; 3],
            axis: None,
            angle: 0.0,
        };
        let mut has_time = false;
        for (name, value) in k {
            let at = format!("key[{i}].{name}");
            match name.as_str() {
                "time" => {
                    key.time = number(&origin, &at, value)?;
                    has_time = true;
                }
                "translation" => key.translation = vector(&origin, &at, value)?,
                "axis" => key.axis = Some(vector(&origin, &at, value)?),
                "angle" => key.angle = number(&origin, &at, value)?,
                _ => {
                    return Err(motion_error(
                        &origin,
                        format!("{at}: unknown key (expected time, translation, axis, angle)"),
                    ));
                }
            }
        }
        if !has_time {
            return Err(motion_error(
                &origin,
                format!("key[{i}].time: required (seconds)"),
            ));
        }
        frames.push(key);
    }
    let motion = Motion {
        pivot,
        keys: frames,
    };
    motion
        .validate()
        .map_err(|e| motion_error(&origin, e.to_string()))?;
    Ok(motion)
}

/// What a simulation needs: the effective configuration, the time-stepping backend and gravity.
pub struct DynamicsContext {
    /// The effective configuration (`[dynamics]` holds the step settings).
    pub config: Config,
    /// The time-stepping backend.
    pub dynamics: Box<dyn Dynamics>,
    /// Full gravity for the groom the context was made for.
    pub load: Load,
    /// What the configuration silently does to this groom (see [`Config::check_physical`]).
    pub warnings: Vec<String>,
    /// The mesh files the collider scene read: inputs a caller must not overwrite.
    pub collider_meshes: Vec<PathBuf>,
}

/// One frame of a simulation, measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FrameReport {
    /// Frame number, from 1 (frame 1 is the start state at t = 0).
    pub frame: usize,
    /// Time, s.
    pub time: f64,
    /// Wall time of the frame's steps, s.
    pub wall_seconds: f64,
    /// Newton (or SQP) iterations of the frame's steps, summed over strands.
    pub solver_iterations: u64,
    /// Strand steps of the frame whose solve did not converge (after splitting).
    pub failed_steps: usize,
    /// Strand steps of the frame split in two because a solve did not converge (see
    /// `dynamics.max_splits`), counted once per split.
    pub splits: usize,
    /// Largest vertex displacement from the groom (on the moving scalp) over strand length,
    /// over every strand.
    pub max_sag: f64,
    /// Median over strands of each strand's largest displacement over its length.
    pub median_sag: f64,
    /// Kinetic energy of the groom, J.
    pub kinetic_energy: f64,
}

/// One strand over a whole simulation.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StrandSummary {
    /// The strand.
    pub strand: usize,
    /// Its largest displacement from the groom over its length, over every frame.
    pub max_sag: f64,
    /// Its displacement over its length at the last frame.
    pub final_sag: f64,
    /// Steps whose solve did not converge (after splitting).
    pub failed_steps: usize,
    /// Step splits (see [`FrameReport::splits`]).
    pub splits: usize,
    /// Why its first failed step failed, if one did: the solver's status label
    /// (`iteration_cap`, ...) or `overstretched` (see [`StrandSummary::max_stretch`]).
    pub first_failure: Option<String>,
    /// The largest stretch of a segment over the simulation, over its length at the start
    /// (a step that ends above `preload_sim::dynamics::MAX_STEP_STRETCH` fails).
    pub max_stretch: f64,
}

/// The result of [`DynamicsContext::simulate`].
#[derive(Debug, Clone)]
pub struct Simulation {
    /// World positions of every vertex per frame, groom units (frame 1 first).
    pub frames: Vec<Vec<[f64; 3]>>,
    /// Per frame: the measurements.
    pub reports: Vec<FrameReport>,
    /// Per frame, per strand: the largest displacement from the groom over strand length.
    pub sag: Vec<Vec<f64>>,
    /// Per strand: the summary.
    pub strands: Vec<StrandSummary>,
}

impl Simulation {
    /// Total Newton (or SQP) iterations.
    pub fn solver_iterations(&self) -> u64 {
        self.reports.iter().map(|r| r.solver_iterations).sum()
    }

    /// Total step splits.
    pub fn splits(&self) -> usize {
        self.reports.iter().map(|r| r.splits).sum()
    }

    /// Total failed strand steps.
    pub fn failed_steps(&self) -> usize {
        self.reports.iter().map(|r| r.failed_steps).sum()
    }

    /// The strands whose displacement at the last frame is above `tolerance` strand lengths
    /// (those that did not come back to the groom's basin), with that displacement.
    pub fn off_groom(&self, tolerance: f64) -> Vec<(usize, f64)> {
        self.strands
            .iter()
            .filter(|s| s.final_sag > tolerance || s.final_sag.is_nan())
            .map(|s| (s.strand, s.final_sag))
            .collect()
    }
}

/// The median of `values` (0 when empty).
fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The largest distance between corresponding points over `length`.
fn sag_of(a: &[[f64; 3]], b: &[[f64; 3]], length: f64) -> f64 {
    largest_distance(a, b) / length
}

impl DynamicsContext {
    /// The context for `groom`: applies `scene.units_per_meter`, checks the physical quantities
    /// ([`Config::check_physical`]), reads the collider scene (`qp` only: `newton` with
    /// colliders is an error) and builds the time-stepping backend (`settle.tolerance`, and
    /// `dynamics.max_iterations` as the iteration cap of each step).
    pub fn new(
        config: Config,
        colliders: Option<&Path>,
        groom: &mut Groom,
    ) -> Result<DynamicsContext, PipelineError> {
        if config.settle.backend == BackendKind::External {
            return Err(PipelineError::BackendSettings(
                "time stepping runs on the newton or qp backend: an external settle server \
                 answers static settles only (the settle protocol has no time step)"
                    .into(),
            ));
        }
        config.apply_units(groom);
        let warnings = config.check_physical(groom)?;
        let scene = crate::collider_scene(config.settle.backend, colliders)?;
        crate::check_roots_outside(&scene, groom)?;
        let collider_meshes = scene.mesh_files.clone();
        let invalid = |e: &dyn std::fmt::Display| PipelineError::BackendSettings(e.to_string());
        let material = config.material.material();
        material.validate().map_err(|e| invalid(&e))?;
        let settle = &config.settle;
        let dynamics = match settle.backend {
            // `External` was refused above.
            BackendKind::Newton | BackendKind::External => {
                let settings = preload_sim::NewtonSettings {
                    tolerance: settle.tolerance,
                    max_iterations: config.dynamics.max_iterations,
                    ..Default::default()
                };
                settings.validate().map_err(|e| invalid(&e))?;
                preload_sim::dynamics::newton_dynamics(config.material.model, material, settings)
            }
            BackendKind::Qp => {
                let settings = preload_qp::QpSettings {
                    residual_tolerance: settle.tolerance,
                    max_iterations: config.dynamics.max_iterations,
                    ..Default::default()
                };
                settings.validate().map_err(|e| invalid(&e))?;
                preload_qp::qp_dynamics(config.material.model, material, settings, scene)
            }
        };
        let load = config.load_for(groom.up_axis.vector());
        Ok(DynamicsContext {
            config,
            dynamics,
            load,
            warnings,
            collider_meshes,
        })
    }

    /// Simulate `groom` for `frames` frames (frame 1 the start, at t = 0) under `motion` with
    /// the `[dynamics]` settings (see [`DynamicsContext::start`]). `progress(frame, frames)` is
    /// called after every frame.
    pub fn simulate(
        &self,
        groom: &Groom,
        motion: &Motion,
        frames: usize,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Simulation, PipelineError> {
        let mut run = self.start(groom, motion)?;
        let mut out = Simulation {
            frames: Vec::with_capacity(frames),
            reports: Vec::with_capacity(frames),
            sag: Vec::with_capacity(frames),
            strands: Vec::new(),
        };
        for frame in 1..=frames {
            let (report, positions, sag) = run.frame();
            out.frames.push(positions);
            out.reports.push(report);
            out.sag.push(sag);
            progress(frame, frames);
        }
        out.strands = run.strands;
        Ok(out)
    }

    /// The simulation of `groom` under `motion` at its start: the rest shape is the groom's rest
    /// points (else its points), the pins its `pinned` flags, the start its points at rest.
    /// Bad input is an error; steps that do not converge are counted in the reports (the state
    /// goes on from the solver's last iterate, or stays where it was when that is not finite).
    pub fn start<'c>(&'c self, groom: &Groom, motion: &Motion) -> Result<Run<'c>, PipelineError> {
        let settings = self.config.dynamics;
        let physical = self.config.physical_view(groom);
        let ranges = physical.strand_ranges();
        let rest = physical.rest_or_points();
        let radii: Option<Vec<f64>> = physical
            .widths
            .as_ref()
            .map(|w| w.iter().map(|d| 0.5 * d).collect());
        let pins = Pins::from_groom_flags(&physical);
        let start_pose = motion.at(0.0);
        let dynamics = self.dynamics.as_ref();
        let steppers: Vec<Box<dyn StrandDynamics + 'c>> = ranges
            .par_iter()
            .enumerate()
            .map(|(s, range)| {
                let goal = &physical.points[range.clone()];
                let clamp = Clamp::of_polyline(goal).ok_or_else(|| SettleError::InvalidInput {
                    strand: s,
                    vertex: Some(0),
                    message: "first segment has zero length or the strand has under 2 points"
                        .into(),
                })?;
                let problem = StrandProblem {
                    strand: s,
                    rest: &rest[range.clone()],
                    radii: radii.as_ref().map(|r| &r[range.clone()]),
                    units_per_meter: physical.units_per_meter,
                    load: self.load,
                    clamp,
                    pins: &pins.per_strand[s],
                };
                let start = StrandState {
                    positions: goal.to_vec(),
                    internal: Vec::new(),
                };
                dynamics.strand(&StepStart {
                    problem: &problem,
                    start: &start,
                    pose: &start_pose,
                    settings,
                })
            })
            .collect::<Result<_, SettleError>>()?;
        let lengths: Vec<f64> = ranges
            .iter()
            .map(|r| preload_groom::polyline_length(&physical.points[r.clone()]))
            .collect();
        Ok(Run {
            strands: (0..ranges.len())
                .map(|strand| StrandSummary {
                    strand,
                    max_sag: 0.0,
                    final_sag: 0.0,
                    failed_steps: 0,
                    splits: 0,
                    first_failure: None,
                    max_stretch: 0.0,
                })
                .collect(),
            steppers,
            motion: motion.clone(),
            settings,
            step: 0,
            frame: 0,
            goal: physical.points,
            ranges,
            lengths,
        })
    }
}

/// A simulation under way (see [`DynamicsContext::start`]): [`Run::frame`] advances it.
pub struct Run<'c> {
    /// Per strand: the summary so far.
    pub strands: Vec<StrandSummary>,
    steppers: Vec<Box<dyn StrandDynamics + 'c>>,
    motion: Motion,
    settings: preload_sim::dynamics::StepSettings,
    step: u64,
    frame: usize,
    goal: Vec<[f64; 3]>,
    ranges: Vec<std::ops::Range<usize>>,
    lengths: Vec<f64>,
}

impl Run<'_> {
    /// The next frame (the first call: frame 1, the start; every later one steps
    /// `dynamics.substeps` steps, strands in parallel): its measurements, the world positions
    /// of every vertex (groom units), and each strand's displacement over length.
    pub fn frame(&mut self) -> (FrameReport, Vec<[f64; 3]>, Vec<f64>) {
        self.frame += 1;
        let h = self.settings.step();
        let started = Instant::now();
        let mut iterations = 0u64;
        let mut failed = 0usize;
        let mut splits = 0usize;
        if self.frame > 1 {
            for _ in 0..self.settings.substeps {
                let t0 = self.step as f64 * h;
                self.step += 1;
                let motion = &self.motion;
                let reports: Vec<_> = self
                    .steppers
                    .par_iter_mut()
                    .map(|s| s.advance(motion, t0, h))
                    .collect();
                for (summary, r) in self.strands.iter_mut().zip(&reports) {
                    iterations += r.solver_iterations;
                    splits += r.splits as usize;
                    summary.splits += r.splits as usize;
                    summary.max_stretch = summary.max_stretch.max(r.stretch);
                    if !r.is_converged() {
                        failed += 1;
                        summary.failed_steps += 1;
                        summary.first_failure.get_or_insert_with(|| {
                            if r.status.is_converged() {
                                "overstretched".to_string()
                            } else {
                                r.status.label().to_string()
                            }
                        });
                    }
                }
            }
        }
        let wall_seconds = started.elapsed().as_secs_f64();
        let mut positions = Vec::with_capacity(self.goal.len());
        let mut sag = Vec::with_capacity(self.steppers.len());
        let mut kinetic = 0.0;
        for ((s, range), length) in self.steppers.iter().zip(&self.ranges).zip(&self.lengths) {
            positions.extend_from_slice(s.positions());
            let local = s.local_positions();
            sag.push(sag_of(&local, &self.goal[range.clone()], *length));
            kinetic += s.energies().kinetic;
        }
        for (summary, v) in self.strands.iter_mut().zip(&sag) {
            summary.max_sag = summary.max_sag.max(*v);
            summary.final_sag = *v;
        }
        let report = FrameReport {
            frame: self.frame,
            time: (self.frame - 1) as f64 / self.settings.fps,
            wall_seconds,
            solver_iterations: iterations,
            failed_steps: failed,
            splits,
            max_sag: sag.iter().copied().fold(0.0, f64::max),
            median_sag: median(&sag),
            kinetic_energy: kinetic,
        };
        (report, positions, sag)
    }
}

//! The one place that maps (rod model, backend, material, colliders) to a closed box, and the
//! simulation context every simulating command starts from.

use crate::config::{BackendKind, Config};
use crate::error::PipelineError;
use preload_groom::Groom;
use preload_optimizer::{PreloadResult, PreloadSettings, Progress, VerifyReport, VerifySettings};
use preload_qp::{QpSettings, Scene};
use preload_settle::{Load, Settle};
use preload_sim::{Material, ModelKind, NewtonSettings};
use std::path::{Path, PathBuf};

/// The closed box as the pipeline hands it out: shareable between threads, behind one pointer.
pub type Backend = Box<dyn Settle + Send + Sync>;

/// Which solver answers `S(X, f)`, with its settings.
#[derive(Debug, Clone)]
pub enum Solver {
    /// Unconstrained Newton on faer's sparse LDLᵀ (`preload-sim`); no colliders.
    Newton(NewtonSettings),
    /// Sequential QP through clarabel (`preload-qp`), with the scene's colliders as constraints.
    Qp {
        /// The SQP settings.
        settings: QpSettings,
        /// The colliders (an empty scene: none).
        scene: Scene,
    },
    /// A settle server in another process (`preload-external`).
    External(preload_external::ExternalSettings),
}

/// Everything that decides a backend: rod model, material and solver.
#[derive(Debug, Clone)]
pub struct BackendSpec {
    /// Rod model: DER or mass-spring.
    pub model: ModelKind,
    /// The fibre's physical parameters (SI).
    pub material: Material,
    /// The solver and its settings.
    pub solver: Solver,
}

impl BackendSpec {
    /// The Newton backend with default Newton settings (what the studies and benches use).
    pub fn newton(model: ModelKind, material: Material) -> BackendSpec {
        BackendSpec {
            model,
            material,
            solver: Solver::Newton(NewtonSettings::default()),
        }
    }

    /// The backend a configuration asks for; `scene` holds the colliders of the `qp` backend
    /// (ignored by `newton`, see [`SimContext::new`] for the check).
    pub fn from_config(config: &Config, scene: Scene) -> BackendSpec {
        let settle = &config.settle;
        let solver = match settle.backend {
            BackendKind::Newton => Solver::Newton(NewtonSettings {
                tolerance: settle.tolerance,
                max_iterations: settle.max_iterations,
                ..Default::default()
            }),
            BackendKind::Qp => Solver::Qp {
                settings: QpSettings {
                    residual_tolerance: settle.tolerance,
                    max_iterations: settle.max_iterations,
                    ..Default::default()
                },
                scene,
            },
            BackendKind::External => Solver::External(settle.external()),
        };
        BackendSpec {
            model: config.material.model,
            material: config.material.material(),
            solver,
        }
    }

    /// Validate the material and the solver settings, and build the backend.
    pub fn build(self) -> Result<Backend, PipelineError> {
        // `to_string`: the settings' messages name their keys (`newton.tolerance`, ...).
        let invalid = |e: &dyn std::fmt::Display| PipelineError::BackendSettings(e.to_string());
        self.material.validate().map_err(|e| invalid(&e))?;
        Ok(match self.solver {
            Solver::Newton(settings) => {
                settings.validate().map_err(|e| invalid(&e))?;
                preload_sim::settle_backend(self.model, self.material, settings)
            }
            Solver::Qp { settings, scene } => {
                settings.validate().map_err(|e| invalid(&e))?;
                preload_qp::qp_backend(self.model, self.material, settings, scene)
            }
            Solver::External(settings) => Box::new(
                preload_external::ExternalSettle::start(settings)
                    .map_err(|e| PipelineError::ServerStart(e.to_string()))?,
            ),
        })
    }
}

/// What every simulating command needs: the effective configuration, the backend and the full
/// load.
pub struct SimContext {
    /// The effective configuration.
    pub config: Config,
    /// The closed box.
    pub backend: Backend,
    /// Full gravity for the groom the context was made for.
    pub load: Load,
    /// What the configuration silently does to this groom, for the user to read (see
    /// [`Config::check_physical`]).
    pub warnings: Vec<String>,
    /// The mesh files the collider scene read: inputs a caller must not overwrite.
    pub collider_meshes: Vec<PathBuf>,
}

impl SimContext {
    /// The context for `groom`: applies `scene.units_per_meter` to it, reads the collider scene
    /// (`qp` only: `newton` with colliders is an error), checks the physical quantities the
    /// settle derives ([`Config::check_physical`]), builds the backend and the full load.
    pub fn new(
        config: Config,
        colliders: Option<&Path>,
        groom: &mut Groom,
    ) -> Result<SimContext, PipelineError> {
        config.apply_units(groom);
        let warnings = config.check_physical(groom)?;
        let scene = collider_scene(config.settle.backend, colliders)?;
        check_roots_outside(&scene, groom)?;
        let collider_meshes = scene.mesh_files.clone();
        let backend = BackendSpec::from_config(&config, scene).build()?;
        let load = config.load_for(groom.up_axis.vector());
        Ok(SimContext {
            config,
            backend,
            load,
            warnings,
            collider_meshes,
        })
    }

    /// The context for `groom` with a backend the caller built (a settle implemented outside
    /// this workspace, e.g. a Python function): applies `scene.units_per_meter` to the groom
    /// and builds the full load. `[material]` and `settle.backend` are not used (the backend is
    /// its own material), so no physical range is checked and there are no colliders.
    pub fn with_backend(config: Config, backend: Backend, groom: &mut Groom) -> SimContext {
        config.apply_units(groom);
        let load = config.load_for(groom.up_axis.vector());
        SimContext {
            config,
            backend,
            load,
            warnings: Vec::new(),
            collider_meshes: Vec::new(),
        }
    }

    /// The groom the backend sees (see [`Config::physical_view`]).
    pub fn physical_view(&self, groom: &Groom) -> Groom {
        self.config.physical_view(groom)
    }

    /// Preload `groom` with `settings` and the artist map primvar `map` (if any); `progress` is
    /// called from worker threads (see [`preload_optimizer::preload`]).
    pub fn preload(
        &self,
        groom: &Groom,
        settings: &PreloadSettings,
        map: Option<&str>,
        progress: &(dyn Fn(&Progress) + Sync),
    ) -> Result<PreloadResult, PipelineError> {
        let map_values = match map {
            Some(name) => Some(primvar(groom, name)?),
            None => None,
        };
        let (physical, backend) = (self.physical_view(groom), self.backend.as_ref());
        let result = preload_optimizer::preload(
            &physical, backend, self.load, settings, map_values, progress,
        );
        Ok(result?)
    }

    /// Settle the rest shape of `groom` under full gravity with its pins and measure the residual
    /// (see [`preload_optimizer::verify_with`]).
    pub fn verify(
        &self,
        groom: &Groom,
        settings: &VerifySettings,
    ) -> Result<VerifyReport, PipelineError> {
        let (physical, backend) = (self.physical_view(groom), self.backend.as_ref());
        Ok(preload_optimizer::verify_with(
            &physical, backend, self.load, settings,
        )?)
    }
}

/// The collider scene of `backend`: read from `colliders` for `qp`, empty without colliders;
/// colliders with another backend are an error (only `qp` has contacts).
pub fn collider_scene(
    backend: BackendKind,
    colliders: Option<&Path>,
) -> Result<Scene, PipelineError> {
    match (backend, colliders) {
        (BackendKind::Qp, Some(path)) => Ok(Scene::load(path)?),
        (BackendKind::Newton | BackendKind::External, Some(path)) => {
            Err(PipelineError::CollidersNeedQp {
                path: path.to_path_buf(),
            })
        }
        (_, None) => Ok(Scene::default()),
    }
}

/// How deep a strand's root may lie inside a collider, relative to the strand's length: roots
/// sit on the scalp, and a collider modelled on the head (a sphere, a mesh of the bust) leaves
/// some a little inside it (Sintel's bust: 5 of 228 roots, at most 0.47 % of their length).
pub const ROOT_DEPTH_TOLERANCE: f64 = 0.01;

/// Refuse a groom whose roots lie deeper inside a collider than [`ROOT_DEPTH_TOLERANCE`]. A
/// root is held (it gets no collider constraint), so such a strand starts inside the body: its
/// goal cannot be settled onto, and what the methods make of it (pins, an unusable rest shape)
/// says nothing useful. Both methods and every command refuse it the same way, up front.
pub fn check_roots_outside(scene: &Scene, groom: &Groom) -> Result<(), PipelineError> {
    if scene.is_empty() {
        return Ok(());
    }
    for (strand, range) in groom.strand_ranges().into_iter().enumerate() {
        let root = groom.points[range.start];
        let length = preload_groom::polyline_length(&groom.points[range]);
        if let Some((collider, d)) = scene.closest(root)
            && d.distance < -ROOT_DEPTH_TOLERANCE * length
        {
            return Err(PipelineError::RootInsideCollider {
                strand,
                depth: -d.distance,
                length,
                collider,
                kind: scene.colliders[collider].kind(),
            });
        }
    }
    Ok(())
}

/// The per-vertex primvar `name` of `groom` (an artist map, `preload:compensation`, ...); the
/// error lists the primvars it has.
pub fn primvar<'g>(groom: &'g Groom, name: &str) -> Result<&'g [f64], PipelineError> {
    groom.primvars.get(name).map(Vec::as_slice).ok_or_else(|| {
        let known: Vec<&str> = groom.primvars.keys().map(String::as_str).collect();
        PipelineError::NoSuchPrimvar {
            name: name.into(),
            known: if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            },
        }
    })
}

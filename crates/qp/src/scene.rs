//! The collider scene file (TOML), in the groom's units.
//!
//! ```toml
//! [[collider]]
//! kind = "sphere"
//! center = [0.0, 1.6, 0.0]
//! radius = 0.1
//! offset = 0.002          # optional skin thickness, default 0
//!
//! [[collider]]
//! kind = "capsule"
//! a = [0.0, 1.2, 0.0]
//! b = [0.0, 1.45, 0.0]
//! radius = 0.06
//!
//! [[collider]]
//! kind = "plane"
//! point = [0.0, 0.0, 0.0]
//! normal = [0.0, 1.0, 0.0]   # outward: the free side; need not be unit
//!
//! [[collider]]
//! kind = "mesh"
//! path = "bust.obj"          # relative to this file
//! orientation = "auto"       # optional: "auto" (default), "as-given", "reversed"
//! ```
//!
//! Unknown keys are errors, and every error names the file, the table (`[[collider]] #k`,
//! counted from 1) and the key.

use std::path::{Path, PathBuf};

use crate::collider::{Collider, ColliderError, MeshOrientation, SignedDistance};
use crate::obj::{ObjError, TriangleMesh, read_obj_triangles};

/// A set of colliders in the groom's units.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// The colliders, in file order.
    pub colliders: Vec<Collider>,
    /// The file the scene was read from, if any (for reports).
    pub source: Option<PathBuf>,
    /// The mesh files the scene read (resolved against its folder), in collider order: inputs
    /// a command must not overwrite.
    pub mesh_files: Vec<PathBuf>,
}

/// What went wrong reading a collider scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The scene file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML or its top level is not `[[collider]]` tables.
    #[error("{path}: {message}")]
    Syntax {
        /// The scene file.
        path: PathBuf,
        /// What is wrong (with line and column for TOML syntax errors).
        message: String,
    },
    /// A `[[collider]]` table is malformed or has an out-of-range value.
    #[error("{path}: [[collider]] #{}{}: {message}", .index + 1, .key.as_ref().map(|k| format!(", key `{k}`")).unwrap_or_default())]
    Collider {
        /// The scene file.
        path: PathBuf,
        /// 0-based index of the table among the `[[collider]]` tables.
        index: usize,
        /// The key concerned, where one is known.
        key: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A mesh collider's OBJ file could not be read or used.
    #[error("{path}: [[collider]] #{}, key `path`: {message}", .index + 1)]
    Mesh {
        /// The scene file.
        path: PathBuf,
        /// 0-based index of the table among the `[[collider]]` tables.
        index: usize,
        /// The mesh file, resolved against the scene file's folder.
        mesh: PathBuf,
        /// What is wrong, starting with the mesh file's path.
        message: String,
        /// The underlying OBJ error, if reading failed.
        #[source]
        source: Option<Box<ObjError>>,
    },
}

/// The file: `[[collider]]` tables only.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    collider: Vec<ColliderTable>,
}

/// The kinds of collider.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
enum Kind {
    Sphere,
    Capsule,
    Plane,
    Mesh,
}

impl Kind {
    fn label(self) -> &'static str {
        match self {
            Kind::Sphere => "sphere",
            Kind::Capsule => "capsule",
            Kind::Plane => "plane",
            Kind::Mesh => "mesh",
        }
    }

    /// The kind's required and optional keys (besides `kind` and `offset`).
    fn keys(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            Kind::Sphere => (&["center", "radius"], &[]),
            Kind::Capsule => (&["a", "b", "radius"], &[]),
            Kind::Plane => (&["point", "normal"], &[]),
            Kind::Mesh => (&["path"], &["orientation"]),
        }
    }
}

/// One `[[collider]]` table as written: every key of every kind, checked against its kind in
/// [`ColliderTable::spec`] (a flat table keeps toml's line-and-key error locations, which an
/// internally tagged enum loses).
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ColliderTable {
    kind: Kind,
    center: Option<[f64; 3]>,
    radius: Option<f64>,
    a: Option<[f64; 3]>,
    b: Option<[f64; 3]>,
    point: Option<[f64; 3]>,
    normal: Option<[f64; 3]>,
    path: Option<PathBuf>,
    orientation: Option<MeshOrientation>,
    #[serde(default)]
    offset: f64,
}

impl ColliderTable {
    /// The collider this table describes, or the key that is missing or foreign to its kind.
    fn spec(self) -> Result<ColliderSpec, (&'static str, String)> {
        let kind = self.kind;
        let present = [
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("a", self.a.is_some()),
            ("b", self.b.is_some()),
            ("point", self.point.is_some()),
            ("normal", self.normal.is_some()),
            ("path", self.path.is_some()),
            ("orientation", self.orientation.is_some()),
        ];
        let (required, optional) = kind.keys();
        let known = || {
            required
                .iter()
                .chain(optional)
                .chain(&["offset"])
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        for (key, is_present) in present {
            if is_present && !required.contains(&key) && !optional.contains(&key) {
                return Err((
                    key,
                    format!(
                        "not a key of kind = \"{}\" (its keys: {})",
                        kind.label(),
                        known()
                    ),
                ));
            }
            if !is_present && required.contains(&key) {
                let list = |keys: &[&str]| {
                    keys.iter()
                        .map(|k| format!("`{k}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let mut optional_keys = optional.to_vec();
                optional_keys.push("offset");
                return Err((
                    key,
                    format!(
                        "missing: kind = \"{}\" needs {} (optional: {})",
                        kind.label(),
                        list(required),
                        list(&optional_keys)
                    ),
                ));
            }
        }
        let offset = self.offset;
        let v3 = |v: Option<[f64; 3]>| v.unwrap_or_default();
        Ok(match kind {
            Kind::Sphere => ColliderSpec::Sphere {
                center: v3(self.center),
                radius: self.radius.unwrap_or_default(),
                offset,
            },
            Kind::Capsule => ColliderSpec::Capsule {
                a: v3(self.a),
                b: v3(self.b),
                radius: self.radius.unwrap_or_default(),
                offset,
            },
            Kind::Plane => ColliderSpec::Plane {
                point: v3(self.point),
                normal: v3(self.normal),
                offset,
            },
            Kind::Mesh => ColliderSpec::Mesh {
                path: self.path.unwrap_or_default(),
                orientation: self.orientation.unwrap_or_default(),
                offset,
            },
        })
    }
}

/// The 0-based index of the `[[collider]]` table holding byte `offset` of `text`, if any.
fn collider_table_at(text: &str, offset: usize) -> Option<usize> {
    let mut tables: usize = 0;
    let mut position = 0;
    for line in text.split_inclusive('\n') {
        if position > offset {
            break;
        }
        let trimmed = line.trim_start();
        if trimmed.starts_with("[[") && trimmed[2..].trim_start().starts_with("collider") {
            tables += 1;
        } else if trimmed.starts_with('[') {
            // Some other table: nothing after it belongs to a collider.
            tables = 0;
        }
        position += line.len();
    }
    tables.checked_sub(1)
}

/// One collider as described by a valid table.
#[derive(Debug, Clone)]
enum ColliderSpec {
    Sphere {
        center: [f64; 3],
        radius: f64,
        offset: f64,
    },
    Capsule {
        a: [f64; 3],
        b: [f64; 3],
        radius: f64,
        offset: f64,
    },
    Plane {
        point: [f64; 3],
        normal: [f64; 3],
        offset: f64,
    },
    Mesh {
        path: PathBuf,
        orientation: MeshOrientation,
        offset: f64,
    },
}

impl Scene {
    /// A scene without colliders.
    pub fn empty() -> Scene {
        Scene::default()
    }

    /// A scene of the given colliders.
    pub fn new(colliders: Vec<Collider>) -> Scene {
        Scene {
            colliders,
            source: None,
            mesh_files: Vec::new(),
        }
    }

    /// Whether the scene has no collider.
    pub fn is_empty(&self) -> bool {
        self.colliders.is_empty()
    }

    /// The collider `x` is deepest in (or nearest to): the smallest signed distance over the
    /// colliders, with the collider's index; `None` for an empty scene. A negative distance
    /// means `x` is inside by that much (what `verify` needs to check a settled groom).
    pub fn closest(&self, x: [f64; 3]) -> Option<(usize, SignedDistance)> {
        self.colliders
            .iter()
            .map(|c| c.signed_distance(x))
            .enumerate()
            .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
    }

    /// Read a scene file; mesh paths are resolved against the file's folder.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = preload_groom::read_regular_text(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new(""));
        let mut scene = Scene::from_toml_str(&text, base, path)?;
        scene.source = Some(path.to_path_buf());
        Ok(scene)
    }

    /// Parse scene TOML; relative mesh paths are resolved against `base`, and `path` names the
    /// source in error messages.
    pub fn from_toml_str(text: &str, base: &Path, path: &Path) -> Result<Scene, SceneError> {
        Scene::from_toml_str_with(text, base, path, &mut read_obj_triangles)
    }

    /// [`Scene::from_toml_str`] with the mesh colliders' triangles supplied by `read_mesh`
    /// (called with each mesh path resolved against `base`) instead of read from disk: for
    /// tests and the `scene` fuzz target, which must not open files the input names.
    pub fn from_toml_str_with(
        text: &str,
        base: &Path,
        path: &Path,
        read_mesh: &mut dyn FnMut(&Path) -> Result<TriangleMesh, ObjError>,
    ) -> Result<Scene, SceneError> {
        let file: SceneFile = toml::from_str(text).map_err(|e| {
            // toml's message shows the line and the offending key; the table is the last
            // `[[collider]]` header before it.
            let message = e.to_string().trim_end().to_string();
            match e
                .span()
                .and_then(|span| collider_table_at(text, span.start))
            {
                Some(index) => SceneError::Collider {
                    path: path.to_path_buf(),
                    index,
                    key: None,
                    message,
                },
                None => SceneError::Syntax {
                    path: path.to_path_buf(),
                    message,
                },
            }
        })?;
        let entries = file.collider;
        let mut colliders = Vec::with_capacity(entries.len());
        let mut mesh_files = Vec::new();
        for (index, entry) in entries.into_iter().enumerate() {
            let collider_error = |key: Option<String>, message: String| SceneError::Collider {
                path: path.to_path_buf(),
                index,
                key,
                message,
            };
            let spec = entry
                .spec()
                .map_err(|(key, message)| collider_error(Some(key.to_string()), message))?;
            let invalid = |e: ColliderError| match e {
                ColliderError::InvalidParameter { key, message } => {
                    collider_error(Some(key.to_string()), message)
                }
                ColliderError::Mesh(message) => collider_error(Some("path".into()), message),
            };
            let (collider, offset) = match spec {
                ColliderSpec::Sphere {
                    center,
                    radius,
                    offset,
                } => (Collider::sphere(center, radius), offset),
                ColliderSpec::Capsule {
                    a,
                    b,
                    radius,
                    offset,
                } => (Collider::capsule(a, b, radius), offset),
                ColliderSpec::Plane {
                    point,
                    normal,
                    offset,
                } => (Collider::plane(point, normal), offset),
                ColliderSpec::Mesh {
                    path: mesh_path,
                    orientation,
                    offset,
                } => {
                    let resolved = base.join(&mesh_path);
                    let mesh_error =
                        |message: String, source: Option<Box<ObjError>>| SceneError::Mesh {
                            path: path.to_path_buf(),
                            index,
                            mesh: resolved.clone(),
                            message,
                            source,
                        };
                    let triangles = read_mesh(&resolved)
                        .map_err(|e| mesh_error(e.to_string(), Some(Box::new(e))))?;
                    mesh_files.push(resolved.clone());
                    let collider = Collider::mesh(&triangles, orientation)
                        .map_err(|e| mesh_error(format!("{}: {e}", resolved.display()), None))?;
                    (Ok(collider), offset)
                }
            };
            let collider = collider
                .and_then(|c| c.with_offset(offset))
                .map_err(invalid)?;
            colliders.push(collider);
        }
        Ok(Scene {
            colliders,
            source: None,
            mesh_files,
        })
    }
}

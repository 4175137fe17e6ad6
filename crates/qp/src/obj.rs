//! A small reader for triangle meshes in Wavefront OBJ: `v` and `f` lines only.
//!
//! Polygons are fan-triangulated from their first corner. Face corners may be written `i`,
//! `i/t`, `i//n` or `i/t/n`; only the position index `i` is used (1-based, or negative for
//! "relative to the last vertex so far"). Every other statement (`vn`, `vt`, `o`, `g`, `s`,
//! `usemtl`, `mtllib`, `l`, comments) is ignored: this reader is for collider geometry, not
//! for the groom's polylines.

use std::path::{Path, PathBuf};

/// A triangle soup: vertex positions and index triples into them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriangleMesh {
    /// Vertex positions, in the file's units.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as 0-based indices into `vertices`, in the file's winding order.
    pub triangles: Vec<[u32; 3]>,
}

/// What went wrong reading an OBJ triangle mesh.
#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A `v` or `f` line could not be parsed, or refers to a vertex that does not exist.
    #[error("{path}:{line}: {message}")]
    Syntax {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The file parses but holds no triangles (e.g. a point cloud or polylines only).
    #[error("{path}: {message}")]
    Empty {
        /// The file concerned.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
}

/// Read the triangles of an OBJ file.
pub fn read_obj_triangles(path: &Path) -> Result<TriangleMesh, ObjError> {
    let text = preload_groom::read_regular_text(path).map_err(|source| ObjError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_obj_triangles(&text, path)
}

/// Parse OBJ text; `path` only names the source in error messages.
pub fn parse_obj_triangles(text: &str, path: &Path) -> Result<TriangleMesh, ObjError> {
    let mut mesh = TriangleMesh::default();
    let syntax = |line: usize, message: String| ObjError::Syntax {
        path: path.to_path_buf(),
        line,
        message,
    };
    for (line_index, raw) in text.lines().enumerate() {
        let line_number = line_index + 1;
        // Comments may follow a statement on the same line.
        let content = raw.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        match words.next() {
            Some("v") => {
                let mut p = [0.0; 3];
                for (axis, slot) in p.iter_mut().enumerate() {
                    let word = words.next().ok_or_else(|| {
                        syntax(
                            line_number,
                            format!("vertex has {axis} coordinates, needs 3"),
                        )
                    })?;
                    let value: f64 = word.parse().map_err(|_| {
                        syntax(
                            line_number,
                            format!("vertex coordinate `{word}` is not a number"),
                        )
                    })?;
                    if !value.is_finite() {
                        return Err(syntax(
                            line_number,
                            format!("vertex coordinate `{word}` is not finite"),
                        ));
                    }
                    *slot = value;
                }
                mesh.vertices.push(p);
            }
            Some("f") => {
                let mut corners = Vec::with_capacity(4);
                for word in words {
                    let index_text = word.split('/').next().unwrap_or("");
                    let index: i64 = index_text.parse().map_err(|_| {
                        syntax(
                            line_number,
                            format!("face corner `{word}` has no vertex index"),
                        )
                    })?;
                    let count = mesh.vertices.len() as i64;
                    let resolved = if index > 0 {
                        index - 1
                    } else if index < 0 {
                        count + index
                    } else {
                        return Err(syntax(
                            line_number,
                            "vertex index 0 (OBJ is 1-based)".into(),
                        ));
                    };
                    if resolved < 0 || resolved >= count {
                        return Err(syntax(
                            line_number,
                            format!(
                                "face corner `{word}` refers to vertex {index}, but only {count} \
                                 vertices are defined so far"
                            ),
                        ));
                    }
                    let resolved = u32::try_from(resolved).map_err(|_| {
                        syntax(line_number, "vertex index does not fit in 32 bits".into())
                    })?;
                    corners.push(resolved);
                }
                if corners.len() < 3 {
                    return Err(syntax(
                        line_number,
                        format!("face has {} corners, needs at least 3", corners.len()),
                    ));
                }
                for k in 1..corners.len() - 1 {
                    mesh.triangles
                        .push([corners[0], corners[k], corners[k + 1]]);
                }
            }
            _ => {}
        }
    }
    if mesh.triangles.is_empty() {
        return Err(ObjError::Empty {
            path: path.to_path_buf(),
            message: format!(
                "no faces (`f` lines) among {} vertices: a collider mesh needs triangles",
                mesh.vertices.len()
            ),
        });
    }
    Ok(mesh)
}

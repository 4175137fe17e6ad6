//! One registry of every path a command reads or writes. A command lists its inputs (groom,
//! configuration, collider scene and meshes, motion file, shard parts) and outputs (groom,
//! report, figure, shard) here once; the checks that protect a user's files follow from the
//! list, before any work: no two paths name the same file (an output would overwrite an input
//! or another output), every input is a regular file (a device or a pipe would eat memory or
//! hang), and every output can be written in the format its name asks for.

use crate::SimArgs;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// How a command uses a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Access {
    /// The command reads it.
    Read,
    /// The command writes it, as this kind of output.
    Write(Output),
}

/// One path of a command, with its role in messages ("input", "report", "collider mesh").
#[derive(Debug, Clone)]
struct Entry {
    role: String,
    path: PathBuf,
    access: Access,
}

/// Every path a command reads or writes, checked together (see the module doc).
#[derive(Debug, Clone, Default)]
pub(crate) struct Files {
    entries: Vec<Entry>,
}

impl Files {
    /// An empty registry.
    pub fn new() -> Files {
        Files::default()
    }

    /// Register an input, when given.
    pub fn read(&mut self, role: &str, path: Option<&Path>) -> &mut Files {
        if let Some(path) = path {
            self.entries.push(Entry {
                role: role.to_string(),
                path: path.to_path_buf(),
                access: Access::Read,
            });
        }
        self
    }

    /// Register an output of `kind`, when given.
    pub fn write(&mut self, role: &str, path: Option<&Path>, kind: Output) -> &mut Files {
        if let Some(path) = path {
            self.entries.push(Entry {
                role: role.to_string(),
                path: path.to_path_buf(),
                access: Access::Write(kind),
            });
        }
        self
    }

    /// The input groom's path as messages name it (empty when none is registered).
    pub fn input_name(&self) -> String {
        self.entries
            .iter()
            .find(|e| e.role == "input")
            .map_or_else(String::new, |e| e.path.display().to_string())
    }

    /// Register what every simulating command's shared arguments name: the configuration
    /// file and the collider scene (read) and the JSON report (written).
    pub fn sim(&mut self, sim: &SimArgs) -> &mut Files {
        self.read("configuration", sim.config.as_deref())
            .read("collider scene", sim.colliders.as_deref())
            .write("report", sim.report.as_deref(), Output::Report)
    }

    /// Register the `--motion` argument of `simulate` and `figure` when it names a file
    /// rather than a preset.
    pub fn motion(&mut self, spec: &str) -> &mut Files {
        if preload_pipeline::MOTION_PRESETS.contains(&spec) {
            return self;
        }
        self.read("motion file", Some(Path::new(spec)))
    }

    /// Register the meshes a collider scene read (known once the scene is read) and check
    /// again.
    pub fn add_collider_meshes(&mut self, meshes: &[PathBuf]) -> Result<()> {
        for mesh in meshes {
            self.read("collider mesh", Some(mesh));
        }
        self.check()
    }

    /// Every check of the module doc, before any work.
    pub fn check(&self) -> Result<()> {
        self.refuse_same_files()?;
        for entry in &self.entries {
            match entry.access {
                Access::Read => refuse_irregular_input(&entry.role, &entry.path)?,
                Access::Write(kind) => check_output(&entry.role, &entry.path, kind)?,
            }
        }
        Ok(())
    }

    /// Refuse two registered paths that name the same file.
    fn refuse_same_files(&self) -> Result<()> {
        let keys: Vec<FileKey> = self.entries.iter().map(|e| file_key(&e.path)).collect();
        for (i, a) in self.entries.iter().enumerate() {
            for (j, b) in self.entries.iter().enumerate().skip(i + 1) {
                // Reading one file twice is harmless; writing over it is not.
                if a.access == Access::Read && b.access == Access::Read {
                    continue;
                }
                if keys[i] == keys[j] {
                    bail!(
                        "the {} {} and the {} {} are the same file: refusing to overwrite it",
                        a.role,
                        a.path.display(),
                        b.role,
                        b.path.display()
                    );
                }
            }
        }
        Ok(())
    }
}

/// Refuse an input that exists but is not a regular file (a folder, device, pipe or socket):
/// reading `/dev/zero` never ends and a pipe may never answer. A missing input is left to
/// the reader, whose message says what it expected.
fn refuse_irregular_input(role: &str, path: &Path) -> Result<()> {
    if let Ok(meta) = std::fs::metadata(path)
        && !meta.is_file()
    {
        bail!(
            "{}: the {role} is not a regular file (a folder, device, pipe or socket)",
            path.display()
        );
    }
    Ok(())
}

/// Check one output before any work: the extension names a format that can hold what will be
/// written, and the folder exists and takes new files. A long run must not end in "cannot
/// write" (or write one output and then fail on the next).
fn check_output(role: &str, path: &Path, kind: Output) -> Result<()> {
    match kind {
        Output::Groom { holds_preload } => {
            let format = preload_groom::Format::from_path(path)?;
            if !format.can_write() {
                bail!(
                    "{}: the {role} cannot be written as {format}; write {}",
                    path.display(),
                    if holds_preload {
                        ".usdc, .usda, .usd, .usdz or .json"
                    } else {
                        ".usdc, .usda, .usd, .usdz, .json, .hair or .obj"
                    }
                );
            }
            if holds_preload && !format.holds_preload() {
                bail!(
                    "{}: .{} cannot hold the {role}'s rest points, fail-safe pins and \
                     compensation; write .usdc, .usda, .usd, .usdz or .json (and `preload \
                     convert` it later)",
                    path.display(),
                    format.extension()
                );
            }
        }
        Output::Image => require_extension(role, path, "PNG", "png")?,
        Output::Json => require_extension(role, path, "JSON", "json")?,
        Output::Report => {}
    }
    preload_groom::check_output_path(path).with_context(|| format!("the {role} cannot be written"))
}

/// What identifies the file `path` names, or would name once written: an existing file by
/// its device and inode (so hard links, symlinks and the same folder reached through two
/// mounts compare equal), a file not yet written by its folder's identity and its name, and
/// elsewhere than Unix by the canonical path.
#[derive(Debug, PartialEq, Eq)]
enum FileKey {
    /// An existing file: (device, inode).
    Existing(u64, u64),
    /// A file to be written: its folder's (device, inode) and its name.
    New(u64, u64, std::ffi::OsString),
    /// The canonical path, where the above cannot be had.
    Path(PathBuf),
}

fn file_key(path: &Path) -> FileKey {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let Ok(m) = std::fs::metadata(path) {
            return FileKey::Existing(m.dev(), m.ino());
        }
        let folder = match path.parent() {
            Some(f) if !f.as_os_str().is_empty() => f,
            _ => Path::new("."),
        };
        if let (Ok(m), Some(name)) = (std::fs::metadata(folder), path.file_name()) {
            return FileKey::New(m.dev(), m.ino(), name.to_os_string());
        }
    }
    FileKey::Path(resolved(path))
}

/// Where `path` is or would be: its canonical form, or for a file that does not exist yet its
/// folder's canonical form joined with its name (so `o.json` and `./o.json` compare equal).
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let folder = match path.parent() {
        Some(f) if !f.as_os_str().is_empty() => f,
        _ => Path::new("."),
    };
    match (folder.canonicalize(), path.file_name()) {
        (Ok(f), Some(name)) => f.join(name),
        _ => path.to_path_buf(),
    }
}

/// What a command writes at an output path, so that the path is checked before any work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Output {
    /// A groom; `holds_preload`: the result has rest points, pins or compensation, so the
    /// format must hold them.
    Groom { holds_preload: bool },
    /// A JSON report.
    Report,
    /// A PNG image.
    Image,
    /// A farm shard or merged verify report (JSON).
    Json,
}

/// Refuse `path` unless its extension is `extension` (any case): the `role` is written as
/// `format` whatever its name says.
fn require_extension(role: &str, path: &Path, format: &str, extension: &str) -> Result<()> {
    let matches = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(extension));
    if !matches {
        bail!(
            "{}: the {role} is written as {format}: name it .{extension}",
            path.display()
        );
    }
    Ok(())
}

/// The largest move of a point by f32 rounding, over its strand's length, that a command
/// writing its result to a format storing f32 points accepts: a tenth of the verify
/// tolerance, so that the goal written is the goal the result was computed for.
pub(crate) const F32_ROUNDING_LIMIT: f64 = 0.1 * preload_optimizer::VERIFY_TOLERANCE;

/// Refuse, before any work, an output at `path` whose format stores points as f32 when
/// `groom`'s points cannot be written so: outside the f32 range, two points rounding onto
/// one, or a point moved by rounding by more than [`F32_ROUNDING_LIMIT`] of its strand's
/// length (a groom far from the origin).
pub(crate) fn check_f32_output(
    groom: &preload_groom::Groom,
    role: &str,
    path: &Path,
) -> Result<()> {
    let Ok(format) = preload_groom::Format::from_path(path) else {
        return Ok(());
    };
    if !format.points_are_f32() {
        return Ok(());
    }
    preload_groom::check_f32_writable(groom).with_context(|| {
        format!(
            "{}: the {role} cannot be written as .{}",
            path.display(),
            format.extension()
        )
    })?;
    if let Some((strand, vertex, moved)) = preload_groom::f32_rounding(groom)
        && moved > F32_ROUNDING_LIMIT
    {
        bail!(
            "{}: .{} stores points as f32, which moves strand {strand} vertex {vertex} by \
             {moved:.1e} of the strand's length (more than {F32_ROUNDING_LIMIT:e}, a tenth of \
             the verify tolerance): the {role} would not hold the points it was computed for \
             (a preload written so fails its own verify); write .json (f64), or move the groom \
             nearer the origin",
            path.display(),
            format.extension()
        );
    }
    Ok(())
}

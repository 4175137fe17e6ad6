//! Format dispatch, the read pipeline (parse, degenerate-strand policy, validation) and atomic
//! writes.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{GroomError, Result};
use crate::model::{Groom, UpAxis};
use crate::usda::UsdNames;
use crate::validate::{Degeneracy, DegenerateStrand};
use crate::{alembic, hair, json, obj, tfx, usda, usdc, usdz};

/// A groom file format, chosen from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Format {
    /// USD text (`.usda`): linear `BasisCurves` prims. Read and write.
    Usda,
    /// Cem Yuksel's `.hair` binary. Read and write.
    Hair,
    /// AMD TressFX 4.0 binary (`.tfx`). Read only.
    Tfx,
    /// Wavefront OBJ polylines (`.obj`: `v` and `l` lines). Read and write.
    Obj,
    /// The `preload-groom` JSON schema (`.json`, see [`crate::json`]). Read and write.
    Json,
    /// Binary USD crate file (`.usdc`, see [`crate::usdc`]): the same data as `.usda`. Read
    /// and write.
    Usdc,
    /// USD (`.usd`): a crate file or text, told apart by the header when read; written as a
    /// crate file (USD's own default for `.usd`). Read and write.
    Usd,
    /// USDZ package (`.usdz`, see [`crate::usdz`]): its root layer, crate or text. Read and
    /// write (one crate layer).
    Usdz,
    /// Alembic (`.abc`, Ogawa; see [`crate::alembic`]): linear `ICurves` objects. Read only.
    Abc,
}

impl Format {
    /// Every format, in the order of the crate documentation.
    pub const ALL: [Format; 9] = [
        Format::Usda,
        Format::Usdc,
        Format::Usd,
        Format::Usdz,
        Format::Abc,
        Format::Hair,
        Format::Tfx,
        Format::Obj,
        Format::Json,
    ];

    /// Whether a written file of this format keeps a preload result: rest points at full
    /// precision, per-vertex pinned flags and primvars (the USD formats and `.json`).
    pub fn holds_preload(self) -> bool {
        matches!(
            self,
            Format::Usda | Format::Usdc | Format::Usd | Format::Usdz | Format::Json
        )
    }

    /// The format of a file extension without the dot, case-insensitive (`"USDA"` is `Usda`).
    pub fn from_extension(extension: &str) -> Option<Format> {
        let e = extension.to_ascii_lowercase();
        Format::ALL.into_iter().find(|f| f.extension() == e)
    }

    /// The format of a path, from its extension (case-insensitive). Errors name the file and list
    /// the supported extensions.
    pub fn from_path(path: &Path) -> Result<Format> {
        path.extension()
            .and_then(|e| e.to_str())
            .and_then(Format::from_extension)
            .ok_or_else(|| GroomError::UnsupportedFormat {
                path: path.to_path_buf(),
                message: {
                    let list = |formats: Vec<Format>| {
                        formats
                            .iter()
                            .map(|f| format!(".{}", f.extension()))
                            .collect::<Vec<_>>()
                            .join(", ")
                    };
                    let (writable, read_only): (Vec<Format>, Vec<Format>) =
                        Format::ALL.into_iter().partition(|f| f.can_write());
                    format!(
                        "unknown groom format (extension {}); read and written: {}; read only: {}",
                        path.extension().map_or("missing".to_string(), |e| format!(
                            "'.{}'",
                            e.to_string_lossy()
                        )),
                        list(writable),
                        list(read_only)
                    )
                },
            })
    }

    /// The canonical extension, lower case, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Usda => "usda",
            Format::Hair => "hair",
            Format::Tfx => "tfx",
            Format::Obj => "obj",
            Format::Json => "json",
            Format::Usdc => "usdc",
            Format::Usd => "usd",
            Format::Usdz => "usdz",
            Format::Abc => "abc",
        }
    }

    /// Whether this crate reads the format (all formats).
    pub fn can_read(self) -> bool {
        true
    }

    /// Whether the format stores points as f32 (`.usda`, `.usdc`, `.usd`, `.usdz`, `.hair`;
    /// rest points stay f64 in the USD formats).
    pub fn points_are_f32(self) -> bool {
        matches!(
            self,
            Format::Usda | Format::Usdc | Format::Usd | Format::Usdz | Format::Hair
        )
    }

    /// Whether this crate writes the format (all but TressFX and Alembic).
    pub fn can_write(self) -> bool {
        !matches!(self, Format::Tfx | Format::Abc)
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Format::Usda => "USD text (.usda)",
            Format::Hair => "Cem Yuksel .hair",
            Format::Tfx => "TressFX .tfx",
            Format::Obj => "OBJ polylines (.obj)",
            Format::Json => "preload-groom JSON (.json)",
            Format::Usdc => "binary USD (.usdc)",
            Format::Usd => "USD (.usd)",
            Format::Usdz => "USDZ package (.usdz)",
            Format::Abc => "Alembic (.abc)",
        })
    }
}

/// How readers treat degenerate strands.
///
/// A strand is degenerate when it has fewer than 3 points, two coincident consecutive points
/// (a zero-length segment), or a polyline length below `min_strand_length`. Such strands cannot
/// be settled meaningfully (a zero-length segment has no tangent; a strand of near-zero length
/// gives stiffnesses that divide by its segment length). Real data has them: the Ratboy mohawk
/// (`ratboy_mohawk.tfx`) has 9 of its 2,228 strands between 7.5e-6 and 9.8e-4 long (metres),
/// tiny stubs of 31 distinct, evenly spaced points with segments of 1.3e-7 to 3.7e-5 — not
/// coincident points. By default reading fails on the first degenerate strand and says how many
/// there are; with `drop_degenerate` they are removed and listed in the [`ReadReport`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// Remove degenerate strands (and report them) instead of failing. Default `false`.
    pub drop_degenerate: bool,
    /// Strands with a polyline length below this are degenerate. Absolute, in the file's own
    /// length units (not metres: `.tfx`, `.hair` and `.obj` carry no units). Default `1e-3`,
    /// which is 1 mm for metre files (Ratboy: catches exactly its 9 stubs) and far below any
    /// real strand in centimetre or Blender-unit files. `0` disables the length test;
    /// coincident points and fewer than 3 points stay degenerate.
    pub min_strand_length: f64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            drop_degenerate: false,
            min_strand_length: 1e-3,
        }
    }
}

impl ReadOptions {
    /// Check the options: `min_strand_length` finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        if !(self.min_strand_length.is_finite() && self.min_strand_length >= 0.0) {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "ReadOptions: min_strand_length must be finite and non-negative, got {}",
                    self.min_strand_length
                ),
            ));
        }
        Ok(())
    }
}

/// What a read did besides returning the groom.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReadReport {
    /// The format that was read.
    pub format: Format,
    /// The degenerate strands that were dropped (indices into the file's strands, ascending),
    /// with the reason. Empty unless [`ReadOptions::drop_degenerate`] was set.
    pub dropped: Vec<DegenerateStrand>,
    /// What the file holds that the groom does not, and so no output written from it holds
    /// (USD: prims other than linear `BasisCurves` and their grouping prims, primvars that are
    /// not float, constant and uniform primvars read one value per vertex); empty for the other
    /// formats, whose readers read everything.
    pub not_read: Vec<String>,
}

impl ReadReport {
    /// The indices (into the file's strands) of the dropped strands.
    pub fn dropped_strands(&self) -> Vec<usize> {
        self.dropped.iter().map(|d| d.strand).collect()
    }
}

/// The bytes of the regular file `path`. A folder, device, pipe or socket is refused with
/// `InvalidInput` instead of read: `/dev/zero` would be read until memory runs out, a pipe
/// would block. Used for every input file of the workspace (grooms, configurations, collider
/// scenes and meshes).
pub fn read_regular_file(path: &Path) -> std::io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file (a folder, device, pipe or socket)",
        ));
    }
    std::fs::read(path)
}

/// [`read_regular_file`] as UTF-8 text.
pub fn read_regular_text(path: &Path) -> std::io::Result<String> {
    String::from_utf8(read_regular_file(path)?)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

/// Read a groom with the default [`ReadOptions`] (degenerate strands are an error).
pub fn read(path: &Path) -> Result<Groom> {
    read_with(path, &ReadOptions::default()).map(|(groom, _)| groom)
}

/// Read a groom: format from the extension, parse, apply the degenerate-strand policy, validate.
/// Every error names the file.
pub fn read_with(path: &Path, options: &ReadOptions) -> Result<(Groom, ReadReport)> {
    let format = Format::from_path(path)?;
    options.validate()?;
    let bytes = read_regular_file(path).map_err(|source| GroomError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_bytes(format, &bytes, options).map_err(|e| e.in_file(path))
}

/// Read a groom of the given format from memory: parse, apply the degenerate-strand policy,
/// validate. Errors carry no file name.
pub fn read_bytes(
    format: Format,
    bytes: &[u8],
    options: &ReadOptions,
) -> Result<(Groom, ReadReport)> {
    options.validate()?;
    let none = |groom| (groom, Vec::new());
    let (groom, not_read) = match format {
        Format::Usda => usda::decode(utf8(bytes)?)?,
        Format::Hair => none(hair::decode(bytes)?),
        Format::Tfx => none(tfx::decode(bytes)?),
        Format::Obj => none(obj::decode(utf8(bytes)?)?),
        Format::Json => none(json::decode(utf8(bytes)?)?),
        Format::Usdc => usdc::decode(bytes)?,
        Format::Usd if usdc::is_crate(bytes) => usdc::decode(bytes)?,
        Format::Usd => usda::decode(utf8(bytes)?)?,
        Format::Usdz => usdz::decode(bytes)?,
        Format::Abc => none(alembic::decode(bytes)?),
    };
    let (groom, mut report) = finish_read(groom, format, options)?;
    report.not_read = not_read;
    Ok((groom, report))
}

fn utf8(bytes: &[u8]) -> Result<&str> {
    std::str::from_utf8(bytes).map_err(|e| GroomError::Malformed {
        path: PathBuf::new(),
        message: format!("not UTF-8 text (byte offset {})", e.valid_up_to()),
    })
}

/// The part of every read after parsing: structure, degenerate strands, values.
pub(crate) fn finish_read(
    mut groom: Groom,
    format: Format,
    options: &ReadOptions,
) -> Result<(Groom, ReadReport)> {
    groom.validate_structure()?;
    if groom.strand_count() == 0 {
        return Err(GroomError::invalid(None, None, "contains no strands"));
    }
    let degenerate = groom.degenerate_strands(options.min_strand_length);
    if let Some(first) = degenerate.first() {
        if !options.drop_degenerate {
            let listed: Vec<String> = degenerate
                .iter()
                .take(10)
                .map(|d| d.strand.to_string())
                .collect();
            let (vertex, threshold) = match first.reason {
                Degeneracy::ZeroLengthSegment { vertex } => (Some(vertex), String::new()),
                Degeneracy::TooShort { .. } => (
                    None,
                    format!(
                        ", below min_strand_length {} (file units)",
                        options.min_strand_length
                    ),
                ),
                Degeneracy::TooFewPoints { .. } => (None, String::new()),
            };
            return Err(GroomError::invalid(
                Some(first.strand),
                vertex,
                format!(
                    "degenerate strand ({}{threshold}); {} of {} strands are degenerate \
                     (strands {}{}); give --drop-degenerate to drop them",
                    first.reason,
                    degenerate.len(),
                    groom.strand_count(),
                    listed.join(", "),
                    if degenerate.len() > listed.len() {
                        ", ..."
                    } else {
                        ""
                    }
                ),
            ));
        }
        if degenerate.len() == groom.strand_count() {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "all {} strands are degenerate (first: strand {}: {})",
                    degenerate.len(),
                    first.strand,
                    first.reason
                ),
            ));
        }
        let indices: Vec<usize> = degenerate.iter().map(|d| d.strand).collect();
        groom.remove_strands(&indices);
    }
    groom.validate()?;
    Ok((
        groom,
        ReadReport {
            format,
            dropped: degenerate,
            not_read: Vec::new(),
        },
    ))
}

/// Encode a groom in the given format, in memory. Validates first (an invalid or empty groom is
/// never encoded).
pub fn write_bytes(format: Format, groom: &Groom) -> Result<Vec<u8>> {
    write_bytes_with_names(format, groom, &UsdNames::default())
}

/// [`write_bytes`], with the USD property names of the rest points and pinned flags
/// ([`UsdNames`]; the other formats have fixed names).
pub fn write_bytes_with_names(format: Format, groom: &Groom, names: &UsdNames) -> Result<Vec<u8>> {
    check_writable(groom)?;
    names.validate()?;
    match format {
        Format::Usda => usda::encode(groom, names).map(String::into_bytes),
        Format::Hair => hair::encode(groom),
        Format::Obj => Ok(obj::encode(groom).into_bytes()),
        Format::Json => Ok(json::encode(groom).into_bytes()),
        Format::Usdc | Format::Usd => usdc::encode(groom, names),
        Format::Usdz => usdz::encode(groom, names),
        Format::Tfx | Format::Abc => Err(GroomError::UnsupportedFormat {
            path: PathBuf::new(),
            message: format!(
                "{format} is read-only; write .usdc, .usda, .usd, .usdz, .hair, .obj or .json"
            ),
        }),
    }
}

/// The validation every writer does before encoding.
pub(crate) fn check_writable(groom: &Groom) -> Result<()> {
    groom.validate()?;
    if groom.strand_count() == 0 {
        return Err(GroomError::invalid(
            None,
            None,
            "the groom has no strands: nothing to write",
        ));
    }
    Ok(())
}

/// Write a groom; the format comes from the extension. The groom is validated and encoded in
/// memory, then written to a temporary file in the target's directory, flushed to disk and
/// renamed over the target: a failure at any point leaves no partial file and no new file (an
/// existing target is untouched). Every error names the file.
pub fn write(groom: &Groom, path: &Path) -> Result<()> {
    write_with_names(groom, path, &UsdNames::default())
}

/// [`write`], with the USD property names of the rest points and pinned flags ([`UsdNames`]).
pub fn write_with_names(groom: &Groom, path: &Path, names: &UsdNames) -> Result<()> {
    write_atomically(path, &encode_for_path(groom, path, names)?)
}

/// The bytes [`write_with_names`] would write to `path` (its format from the extension), for a
/// caller that writes them together with other files ([`write_all_atomically`]).
pub fn encode_for_path(groom: &Groom, path: &Path, names: &UsdNames) -> Result<Vec<u8>> {
    let format = Format::from_path(path)?;
    if !format.can_write() {
        return Err(GroomError::UnsupportedFormat {
            path: path.to_path_buf(),
            message: format!(
                "{format} cannot be written; write one of: {}",
                Format::ALL
                    .iter()
                    .filter(|f| f.can_write())
                    .map(|f| format!(".{}", f.extension()))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }
    write_bytes_with_names(format, groom, names).map_err(|e| e.in_file(path))
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// failure never leaves a partial file; the result gets the usual permissions of a new file.
/// Used for every output of the workspace (grooms, reports, images).
///
/// The temporary file is `.NAME.PID.HOST.XXXXXX.tmp` beside the target. While it exists it is listed
/// for [`remove_temporary_files`] (a signal handler's cleanup), and before it is created the
/// temporary files of the same target left behind by processes that no longer run (killed
/// with SIGKILL, a power cut) are removed: see [`remove_stale_temporary_files`].
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_all_atomically(&[(path, bytes)])
}

/// Write several files as [`write_atomically`] writes one, together: every temporary file is
/// written and synced before the first is renamed into place, so a full disk or a write error
/// leaves none of the outputs (a groom and its report) rather than one without the other.
pub fn write_all_atomically(files: &[(&Path, &[u8])]) -> Result<()> {
    let mut prepared = Vec::with_capacity(files.len());
    for &(path, bytes) in files {
        prepared.push((path, prepare_temporary(path, bytes)?));
    }
    for (path, (tmp, _listed)) in prepared {
        tmp.persist(path).map_err(|e| GroomError::Io {
            path: path.to_path_buf(),
            source: e.error,
        })?;
    }
    Ok(())
}

/// The temporary file of a write of `bytes` to `path`, written and synced, and its listing for
/// the signal handler's cleanup (see [`write_atomically`]). Dropped, it is deleted.
fn prepare_temporary(path: &Path, bytes: &[u8]) -> Result<(tempfile::NamedTempFile, InFlight)> {
    let io_error = |source| GroomError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = output_folder(path);
    let name = path
        .file_name()
        .map_or("groom".into(), |n| n.to_string_lossy().into_owned());
    remove_stale_temporary_files(dir, &name);
    let mut builder = tempfile::Builder::new();
    let prefix = temporary_file_prefix(&name);
    builder.prefix(&prefix).suffix(".tmp");
    // Temporary files are private (0600) by default; the output should get the usual
    // permissions of a new file (0666 less the umask).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    // On any error below the temporary file is dropped, which deletes it.
    let mut tmp = builder.tempfile_in(dir).map_err(io_error)?;
    let listed = InFlight::list(tmp.path());
    tmp.write_all(bytes).map_err(io_error)?;
    tmp.as_file().sync_all().map_err(io_error)?;
    Ok((tmp, listed))
}

/// The folder an output path is written in (`.` for a bare file name).
fn output_folder(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Check, before any work, that `path` can be written: it names a file (no trailing `/`) that
/// is absent or a regular, writable file (not a folder, device, pipe or socket, and not a
/// symbolic link, which the rename would replace by a file), in a folder that exists and takes
/// new files — tested by creating and removing a temporary file named as [`write_atomically`]
/// names its own, which also catches names too long for the file system. The error names the
/// path and says what is wrong, so a command can refuse a bad output path before a long
/// computation instead of after it.
pub fn check_output_path(path: &Path) -> Result<()> {
    let invalid = |message: String| GroomError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, message),
    };
    let text = path.as_os_str().to_string_lossy();
    if text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) {
        return Err(invalid(
            "names a folder (it ends with a separator), not a file".into(),
        ));
    }
    let Some(name) = path.file_name() else {
        return Err(invalid("not a file name".into()));
    };
    if let Ok(link) = std::fs::symlink_metadata(path) {
        if link.file_type().is_symlink() {
            return Err(invalid(
                "is a symbolic link, which writing would replace by a file: give its target".into(),
            ));
        }
        if link.is_dir() {
            return Err(invalid("is a folder, not a file".into()));
        }
        if !link.is_file() {
            return Err(invalid(
                "is not a regular file (a device, pipe or socket): write to a regular file".into(),
            ));
        }
        if link.permissions().readonly() {
            return Err(invalid("is read-only: refusing to replace it".into()));
        }
    }
    let dir = output_folder(path);
    if !dir.is_dir() {
        return Err(invalid(format!(
            "folder {} does not exist{}",
            dir.display(),
            if dir.exists() { " (it is a file)" } else { "" }
        )));
    }
    tempfile::Builder::new()
        .prefix(&temporary_file_prefix(&name.to_string_lossy()))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| {
            invalid(format!(
                "cannot create files in folder {}: {e}",
                dir.display()
            ))
        })?;
    Ok(())
}

/// The temporary files [`write_atomically`] has open, for [`remove_temporary_files`].
static IN_FLIGHT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// A temporary file's entry in [`IN_FLIGHT`], removed when the write ends (either way).
struct InFlight(PathBuf);

impl InFlight {
    fn list(path: &Path) -> InFlight {
        let mut list = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
        list.push(path.to_path_buf());
        InFlight(path.to_path_buf())
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        let mut list = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = list.iter().position(|p| *p == self.0) {
            list.swap_remove(i);
        }
    }
}

/// Delete the temporary files of every [`write_atomically`] still in progress and return how
/// many were deleted. For a signal handler that is about to end the process (which runs no
/// destructors): without it an interrupted write of a large groom leaves its temporary file
/// behind. The interrupted writes then fail, so no target is replaced.
pub fn remove_temporary_files() -> usize {
    let list = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
    list.iter()
        .filter(|p| std::fs::remove_file(p).is_ok())
        .count()
}

/// The start of the temporary file names of target `name`: `.NAME.PID.HOST.` — the process id
/// and a tag of the host and PID namespace it belongs to (see [`host_tag`]), then six random
/// characters and `.tmp` follow.
pub fn temporary_file_prefix(name: &str) -> String {
    format!(".{name}.{}.{}.", std::process::id(), host_tag())
}

/// Eight hex digits naming this machine and PID namespace (FNV-1a of the host name and the
/// namespace's identity): a process id means something only there, so a temporary file of a
/// writer on another host or in another container sharing the folder is never judged by it.
fn host_tag() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let namespace = std::fs::read_link("/proc/self/ns/pid")
        .map(|p| p.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in host.trim().bytes().chain([0]).chain(namespace.bytes()) {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{:08x}", (hash >> 32) ^ (hash & 0xffff_ffff))
}

/// Delete the temporary files `.NAME.PID.HOST.XXXXXX.tmp` of target `name` in `dir` left by
/// writers that no longer run (killed before they could clean up); returns how many. A file of
/// this host and PID namespace is stale when its process `PID` no longer runs (a running
/// writer keeps its file, so two writers of one target never delete each other's work); a file
/// of another host or namespace (a shared folder), or where liveness cannot be told (no
/// `/proc`), only when untouched for a day. Errors (a folder that cannot be listed, a file
/// already gone) are ignored: this is cleanup.
pub fn remove_stale_temporary_files(dir: &Path, name: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let prefix = format!(".{name}.");
    let own = std::process::id();
    let here = host_tag();
    let have_proc = Path::new("/proc/self").exists();
    let mut removed = 0;
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(file_name) = file_name.to_str() else {
            continue;
        };
        let Some(middle) = file_name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(".tmp"))
        else {
            continue;
        };
        // `PID.HOST.XXXXXX`, the PID as this crate writes it (no sign, no leading zero):
        // anything else is not one of ours.
        let fields: Vec<&str> = middle.split('.').collect();
        let [pid, host, random] = fields[..] else {
            continue;
        };
        let Some(pid) = pid.parse::<u32>().ok().filter(|p| p.to_string() == pid) else {
            continue;
        };
        if random.len() != 6 || host.len() != 8 || !host.bytes().all(|b| b.is_ascii_hexdigit()) {
            continue;
        }
        let old = || {
            entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > std::time::Duration::from_secs(24 * 3600))
        };
        let stale = if host != here || !have_proc {
            old()
        } else {
            pid != own && !Path::new("/proc").join(pid.to_string()).exists()
        };
        if stale && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// What of `groom` the format cannot store, one short phrase each (empty: nothing is lost).
/// Writers silently leave such data out; a CLI can print these as warnings.
pub fn unstorable_data(format: Format, groom: &Groom) -> Vec<String> {
    let mut lost = Vec::new();
    let not_f32 = |pts: &[[f64; 3]]| {
        pts.iter()
            .flatten()
            .any(|&x| f64::from(x as f32) != x && x.is_finite())
    };
    // Widths and primvars are f32 in USD and .hair.
    let lose_scalar_precision = |lost: &mut Vec<String>, stored: &dyn Fn(&str) -> bool| {
        let f32_lossy = |v: &[f64]| v.iter().any(|&x| f64::from(x as f32) != x);
        if groom.widths.as_deref().is_some_and(f32_lossy) {
            lost.push("width precision beyond f32".into());
        }
        for (name, values) in &groom.primvars {
            if stored(name) && f32_lossy(values) {
                lost.push(format!("precision beyond f32 of primvar '{name}'"));
            }
        }
    };
    let lose_metadata = |lost: &mut Vec<String>| {
        if groom.up_axis != UpAxis::Y {
            lost.push(format!("up axis {:?} (reads back as Y)", groom.up_axis));
        }
        if groom.units_per_meter != 1.0 {
            lost.push(format!(
                "units_per_meter {} (reads back as 1)",
                groom.units_per_meter
            ));
        }
        if groom.groups.len() > 1 {
            lost.push(format!("{} curve groups", groom.groups.len()));
        }
    };
    // Formats without rest points, pins or metadata, storing only the primvars `stored` admits.
    let lose_unstored = |lost: &mut Vec<String>, stored: &dyn Fn(&str) -> bool| {
        for name in groom.primvars.keys() {
            if !stored(name) {
                lost.push(format!("primvar '{name}'"));
            }
        }
        if groom.rest_points.is_some() {
            lost.push("rest_points".into());
        }
        if groom.pinned.is_some() {
            lost.push("pinned".into());
        }
        lose_metadata(lost);
    };
    match format {
        Format::Json => {}
        Format::Usda | Format::Usdc | Format::Usd | Format::Usdz => {
            if not_f32(&groom.points) {
                lost.push("point precision beyond f32 (USD points are point3f)".into());
            }
            lose_scalar_precision(&mut lost, &|_| true);
        }
        Format::Abc => {
            lost.push("everything: Alembic is read-only".into());
            return lost;
        }
        Format::Obj => {
            if groom.widths.is_some() {
                lost.push("widths".into());
            }
            lose_unstored(&mut lost, &|_| false);
        }
        Format::Hair | Format::Tfx => {
            if not_f32(&groom.points) {
                lost.push("point precision beyond f32".into());
            }
            if format == Format::Tfx {
                lost.push("everything: TressFX is read-only".into());
                return lost;
            }
            lose_scalar_precision(&mut lost, &|name| hair::stores_primvar(groom, name));
            lose_unstored(&mut lost, &|name| hair::stores_primvar(groom, name));
        }
    }
    lost
}

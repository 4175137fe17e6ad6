//! Farm shards: `run` and `verify` of a range of strands (`--strands A..B`) write a *shard*,
//! and `preload merge` joins the shards of one groom into the whole result. Strands are
//! independent, so the joined result equals a whole run's bit for bit.
//!
//! A shard is a JSON document (`"format": "preload-shard"`) holding what the merge needs to
//! check that its parts belong together — a digest of the input file's bytes, the effective
//! configuration, the map or verify options, the digests of the collider scene and of every
//! mesh it read, the strand range and the groom's strand count — and the part's result (the
//! preload result or the verify report, strands numbered in the whole groom). A digest of the
//! whole document is its last field: a shard edited by hand (or cut short) is refused, and its
//! result is validated as any input is.

use crate::Config;
use preload_groom::Groom;
use std::borrow::Cow;
use std::hash::Hasher;
use std::path::{Path, PathBuf};

/// Why a shard cannot be made, read or used; the message names the file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ShardError(pub String);

impl From<serde_json::Error> for ShardError {
    fn from(e: serde_json::Error) -> Self {
        ShardError(format!("shard JSON: {e}"))
    }
}

type Result<T> = std::result::Result<T, ShardError>;

/// `return Err(ShardError(format!(...)))`.
macro_rules! fail {
    ($($arg:tt)*) => {
        return Err(ShardError(format!($($arg)*)))
    };
}

/// The value of a shard's `format` key.
const SHARD_FORMAT: &str = "preload-shard";
/// The shard schema version this build reads and writes.
const SHARD_VERSION: u32 = 3;

/// A range of strand indices, `A..B`: from strand A (0-based) up to, not including, B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StrandRange {
    /// First strand.
    pub start: usize,
    /// One past the last strand.
    pub end: usize,
}

impl std::str::FromStr for StrandRange {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let (a, b) = s.split_once("..").ok_or_else(|| {
            format!("expected A..B (strands A up to, not including, B), got {s:?}")
        })?;
        let number = |t: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| format!("{t:?} is not a strand index in {s:?}"))
        };
        let (start, end) = (number(a)?, number(b)?);
        if start >= end {
            return Err(format!("{s}: the range is empty (A must be below B)"));
        }
        Ok(StrandRange { start, end })
    }
}

impl std::fmt::Display for StrandRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

impl StrandRange {
    /// Check the range against a groom of `strands` strands.
    pub fn check(self, strands: usize) -> Result<std::ops::Range<usize>> {
        if self.end > strands {
            fail!("--strands {self}: the groom has {strands} strands (0..{strands})");
        }
        Ok(self.start..self.end)
    }
}

/// The strands a command works on: the whole groom (borrowed, not copied), or with
/// `--strands` that part of it as a groom of its own (checked against the strand count).
pub fn select(groom: &Groom, strands: Option<StrandRange>) -> Result<Cow<'_, Groom>> {
    Ok(match strands {
        Some(range) => Cow::Owned(groom.strand_subset(range.check(groom.strand_count())?)),
        None => Cow::Borrowed(groom),
    })
}

/// What a shard holds the result of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShardKind {
    /// A preload (`preload run --strands`).
    Run,
    /// A verify (`preload verify --strands`).
    Verify,
}

/// The options of `verify` a shard was made with (all parts must agree).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VerifyOptions {
    /// `--tolerance`.
    pub tolerance: f64,
    /// `--from-rest`.
    pub from_rest: bool,
    /// `--hold-map`.
    pub hold_map: bool,
}

/// A file and a digest of its bytes (FNV-1a, 64 bit, with the length): enough to tell that two
/// shards read the same file, not a security measure.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FileDigest {
    /// The path, absolute (so that a merge run from another folder finds it).
    pub path: String,
    /// `fnv1a64:<hex>:<bytes>`.
    pub digest: String,
}

impl FileDigest {
    /// Read `path` and digest it.
    pub fn of(path: &Path) -> Result<FileDigest> {
        let bytes = preload_groom::read_regular_file(path)
            .map_err(|e| ShardError(format!("{}: cannot read: {e}", path.display())))?;
        let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        Ok(FileDigest {
            path: absolute.display().to_string(),
            digest: digest(&bytes),
        })
    }
}

fn digest(bytes: &[u8]) -> String {
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    format!("fnv1a64:{:016x}:{}", h.finish(), bytes.len())
}

/// One part of a groom's result.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// Always [`SHARD_FORMAT`].
    pub format: String,
    /// [`SHARD_VERSION`].
    pub version: u32,
    /// What was run.
    pub kind: ShardKind,
    /// The input groom.
    pub input: FileDigest,
    /// Whether degenerate strands were dropped on reading (they change strand numbering).
    pub drop_degenerate: bool,
    /// The effective configuration.
    pub config: Config,
    /// The collider scene, if any.
    pub colliders: Option<FileDigest>,
    /// The mesh files the collider scene read, in its order.
    pub collider_meshes: Vec<FileDigest>,
    /// `run`: the artist map primvar.
    pub map: Option<String>,
    /// `verify`: its options.
    pub verify: Option<VerifyOptions>,
    /// The strands of this part.
    pub strands: StrandRange,
    /// The groom's strand count (after the degenerate-strand policy).
    pub total_strands: usize,
    /// `run`: the result of the part's strands (numbered in the whole groom).
    pub preload: Option<preload_optimizer::PreloadResult>,
    /// `verify`: the report of the part's strands (numbered in the whole groom).
    pub verify_report: Option<preload_optimizer::VerifyReport>,
    /// The digest of the document's bytes with this value written empty (see
    /// [`Shard::encode`]); the last field, so that it is written last.
    pub digest: String,
}

/// The files a shard's result depends on, and how its groom was read.
#[derive(Debug, Clone, Copy)]
pub struct ShardSource<'a> {
    /// The input groom.
    pub input: &'a Path,
    /// Whether degenerate strands were dropped on reading.
    pub drop_degenerate: bool,
    /// The collider scene, if any.
    pub colliders: Option<&'a Path>,
    /// The mesh files the collider scene read.
    pub meshes: &'a [PathBuf],
}

impl Shard {
    /// A shard of `kind` for the files of `source`, simulated with `config`, holding
    /// `strands` of a groom of `total_strands`; the caller sets the result.
    pub fn new(
        kind: ShardKind,
        source: &ShardSource<'_>,
        config: &Config,
        strands: StrandRange,
        total_strands: usize,
    ) -> Result<Shard> {
        Ok(Shard {
            format: SHARD_FORMAT.into(),
            version: SHARD_VERSION,
            kind,
            input: FileDigest::of(source.input)?,
            drop_degenerate: source.drop_degenerate,
            config: config.clone(),
            colliders: source.colliders.map(FileDigest::of).transpose()?,
            collider_meshes: source
                .meshes
                .iter()
                .map(|m| FileDigest::of(m))
                .collect::<Result<_>>()?,
            map: None,
            verify: None,
            strands,
            total_strands,
            preload: None,
            verify_report: None,
            digest: String::new(),
        })
    }

    /// The shard's JSON bytes, its digest set: the digest of the bytes as written with an
    /// empty digest, which is then written in. A digest of the bytes, not of a re-serialised
    /// value, so that a build whose shard structure gained a field still checks old shards.
    pub fn encode(&mut self) -> Result<Vec<u8>> {
        self.digest.clear();
        let unsigned = serde_json::to_string_pretty(self)?;
        let empty = "\"digest\": \"\"";
        let at = unsigned
            .rfind(empty)
            .ok_or_else(|| ShardError("shard JSON without its digest field".into()))?;
        self.digest = digest(unsigned.as_bytes());
        let signed = format!(
            "{}\"digest\": \"{}\"{}",
            &unsigned[..at],
            self.digest,
            &unsigned[at + empty.len()..]
        );
        Ok(signed.into_bytes())
    }

    /// Whether `text`, with its digest value (the last occurrence of `recorded` in quotes)
    /// written empty, has the digest `recorded`.
    fn digest_matches(text: &str, recorded: &str) -> bool {
        let quoted = format!("\"{recorded}\"");
        let Some(at) = text.rfind(&quoted) else {
            return false;
        };
        let unsigned = format!("{}\"\"{}", &text[..at], &text[at + quoted.len()..]);
        !recorded.is_empty() && digest(unsigned.as_bytes()) == recorded
    }

    /// Read the shard at `path` (a regular file), as [`Shard::from_text`] checks it.
    pub fn read(path: &Path) -> Result<Shard> {
        let text = preload_groom::read_regular_text(path)
            .map_err(|e| ShardError(format!("{}: cannot read the shard: {e}", path.display())))?;
        Shard::from_text(&text, &path.display().to_string())
    }

    /// Parse a shard's JSON `text` (`origin` names it in errors) and check it: its format and
    /// version, its digest (a shard edited by hand or damaged is refused), and its result as
    /// any input is checked.
    pub fn from_text(text: &str, origin: &str) -> Result<Shard> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| ShardError(format!("{origin}: not JSON: {e}")))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(SHARD_FORMAT) {
            fail!(
                "{}: not a shard (write shards with `run --strands A..B -o PART.json` or \
                 `verify --strands A..B -o PART.json`)",
                origin
            );
        }
        if value.get("version").and_then(|v| v.as_u64()) != Some(u64::from(SHARD_VERSION)) {
            fail!(
                "{}: shard version {} is not {SHARD_VERSION}, which this build reads",
                origin,
                value.get("version").unwrap_or(&serde_json::Value::Null)
            );
        }
        let shard: Shard = serde_json::from_value(value)
            .map_err(|e| ShardError(format!("{origin}: invalid shard: {e}")))?;
        let has_result = match shard.kind {
            ShardKind::Run => shard.preload.is_some(),
            ShardKind::Verify => shard.verify_report.is_some(),
        };
        if !has_result {
            fail!("{}: the shard holds no result", origin);
        }
        if !Shard::digest_matches(text, &shard.digest) {
            fail!(
                "{}: the shard's contents do not match its digest (it was edited or damaged \
                 after it was written): compute the part again",
                origin
            );
        }
        shard
            .validate()
            .map_err(|e| ShardError(format!("{origin}: invalid shard: {e}")))?;
        Ok(shard)
    }

    /// Check the result as any input is checked: one entry per strand of the range and per
    /// vertex, finite positions, compensations in [0, 1], residuals finite and non-negative,
    /// and a strand reported converged within the tolerance it was held to.
    fn validate(&self) -> Result<()> {
        let count = self.strands.end - self.strands.start;
        if self.strands.start >= self.strands.end || self.strands.end > self.total_strands {
            fail!(
                "strands {} do not lie in the groom's {} strands",
                self.strands,
                self.total_strands
            );
        }
        let check_strand_numbers = |numbers: Vec<usize>| -> Result<()> {
            if numbers.len() != count {
                fail!(
                    "it reports {} strands for the range {}",
                    numbers.len(),
                    self.strands
                );
            }
            for (i, n) in numbers.into_iter().enumerate() {
                if n != self.strands.start + i {
                    fail!(
                        "its strand report {i} is of strand {n}, not {}",
                        self.strands.start + i
                    );
                }
            }
            Ok(())
        };
        let check_residual = |strand: usize, residual: f64| -> Result<()> {
            if !(residual.is_finite() && residual >= 0.0) {
                fail!("strand {strand}: residual {residual} is not a residual");
            }
            Ok(())
        };
        if let Some(result) = &self.preload {
            let report = &result.report;
            check_strand_numbers(report.strands.iter().map(|s| s.strand).collect())?;
            let vertices = result.rest_points.len();
            if result.pinned.len() != vertices
                || result.pin_kinds.len() != vertices
                || result.compensation.len() != vertices
            {
                fail!(
                    "its per-vertex arrays differ in length ({vertices} rest points, {} pinned \
                     flags, {} pin kinds, {} compensations)",
                    result.pinned.len(),
                    result.pin_kinds.len(),
                    result.compensation.len()
                );
            }
            if let Some(i) = result
                .rest_points
                .iter()
                .position(|p| !p.iter().all(|x| x.is_finite() && x.abs() <= 1e30))
            {
                fail!(
                    "rest point {i} {:?} is not a finite position",
                    result.rest_points[i]
                );
            }
            if let Some(i) = result
                .compensation
                .iter()
                .position(|c| !(0.0..=1.0).contains(c))
            {
                fail!(
                    "compensation {i} is {}, outside [0, 1]",
                    result.compensation[i]
                );
            }
            let tolerance = self.config.preload.tolerance;
            for s in &report.strands {
                check_residual(s.strand, s.residual)?;
                if s.converged && s.residual > tolerance {
                    fail!(
                        "strand {}: reported converged with residual {} above the tolerance {}",
                        s.strand,
                        s.residual,
                        tolerance
                    );
                }
                // Outcome, flag, failure and certificate tell one story.
                let failed = s.outcome == preload_optimizer::StrandOutcome::Failed;
                if s.converged == failed || s.failure.is_some() != failed {
                    fail!(
                        "strand {}: outcome {:?}, converged {} and failure {:?} disagree",
                        s.strand,
                        s.outcome,
                        s.converged,
                        s.failure
                    );
                }
                if !failed && !s.consistency.is_some_and(|c| c <= tolerance) {
                    fail!(
                        "strand {}: reported certified with a second-start difference of {:?} \
                         (tolerance {})",
                        s.strand,
                        s.consistency,
                        tolerance
                    );
                }
            }
        }
        if let Some(report) = &self.verify_report {
            check_strand_numbers(report.strands.iter().map(|s| s.strand).collect())?;
            let tolerance = self.verify.as_ref().map_or(0.0, |v| v.tolerance);
            for s in &report.strands {
                check_residual(s.strand, s.residual)?;
                if s.passed && s.residual > tolerance && s.free_residual.is_none() {
                    fail!(
                        "strand {}: reported passed with residual {} above the tolerance {}",
                        s.strand,
                        s.residual,
                        tolerance
                    );
                }
            }
        }
        Ok(())
    }

    /// What must agree between the parts of one result, with a name for the message.
    pub fn agrees_with(&self, other: &Shard) -> Option<&'static str> {
        if self.kind != other.kind {
            Some("kind (run or verify)")
        } else if self.input.digest != other.input.digest {
            Some("input groom (its bytes differ)")
        } else if self.drop_degenerate != other.drop_degenerate {
            Some("--drop-degenerate")
        } else if self.config != other.config {
            Some("configuration")
        } else if self.colliders.as_ref().map(|c| &c.digest)
            != other.colliders.as_ref().map(|c| &c.digest)
        {
            Some("collider scene")
        } else if self
            .collider_meshes
            .iter()
            .map(|c| &c.digest)
            .ne(other.collider_meshes.iter().map(|c| &c.digest))
        {
            Some("collider meshes")
        } else if self.map != other.map {
            Some("--map")
        } else if self.verify != other.verify {
            Some("verify options")
        } else if self.total_strands != other.total_strands {
            Some("strand count")
        } else {
            None
        }
    }
}

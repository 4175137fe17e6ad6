//! USD text (`.usda`): linear `BasisCurves` prims, read and written with the `openusd` crate.
//!
//! # Reading
//! The file is parsed as one layer (`openusd::usda`); its prims are walked depth-first in file
//! order and every active `def BasisCurves` prim becomes one [`CurveGroup`] (name = prim path)
//! of the groom, in that order. Per prim:
//! - `type` must be `"linear"` (it must be authored: USD's fallback is `"cubic"`), `wrap`
//!   `"nonperiodic"` (the fallback) or `"pinned"`;
//! - `curveVertexCounts` and `points` (point3f[], or any 3-vector array) are required;
//! - `widths` (or `primvars:widths`, which USD gives precedence) → `widths`;
//! - `primvars:preload:restPoints` (any 3-vector array: point3d[], point3f[], float3[], ...)
//!   → `rest_points`; `primvars:preload:pinned` (bool[] or int[], nonzero = pinned) → `pinned`;
//! - every other `primvars:NAME` of a float type (float, double, half, scalar or array) → the
//!   primvar `NAME`. Other primvars (colours, `st`, normals, ...) are not read.
//!
//! Arrays are expanded to one value per vertex by their `interpolation` metadata: `constant`
//! (1 value), `uniform` (one per curve), `vertex`, `varying` or `faceVarying` (one per vertex:
//! identical for linear curves). Without the metadata the length decides among these (1, one
//! per curve, one per vertex). Indexed primvars (`primvars:NAME:indices`) are expanded;
//! `elementSize` other than 1 is an error. An attribute with only time samples gives its
//! earliest sample. Several prims must carry the same optional data (all or none of widths,
//! rest points, pinned, each primvar).
//!
//! Stage metadata: `upAxis` (`"Y"` or `"Z"`; absent: `"Y"`, USD's fallback) and
//! `metersPerUnit` (absent: 0.01, USD's fallback, i.e. centimetres, so `units_per_meter` 100;
//! a Houdini or Blender export authors it explicitly).
//!
//! # Writing
//! One `BasisCurves` prim per group, in order, at the group's path, with `def Xform` ancestors
//! (a groom without groups is written as `/Groom/Hair`, and a file with the single prim
//! `/Groom/Hair` reads back without groups, so both directions round-trip). Each prim gets
//! `type = "linear"`, `curveVertexCounts`, `points` (point3f[]), `widths` (float[], vertex),
//! every primvar as float[] (vertex), `primvars:preload:restPoints` as **point3d[]** (vertex: the
//! preload result keeps its full f64 precision) and `primvars:preload:pinned` as bool[]
//! (vertex), plus `extent`. Stage metadata `upAxis`, `metersPerUnit` (the reciprocal of
//! `units_per_meter`, chosen so that it reads back to the same value) and `defaultPrim`.
//!
//! To keep the rest of a production file (meshes, other primvars, metadata), write with
//! [`update_string`] / [`update_file`] instead: they re-author only what changed in the file the
//! groom was read from.
//!
//! # Limits, and what `openusd` 0.6.0 could not do
//! - The schema types `points` as point3f[] and `widths` as float[]: f64 points and widths are
//!   stored at f32 precision (a USD rule, not a crate limitation). USD round trips of f32 data
//!   are exact, except that the crate's text writer prints `-0.0` as `0.0`.
//! - The crate's text writer prints f32 values as the decimal of the widened f64
//!   (`0.10000000149011612`, not `0.1`): exact, but files are about twice as large as USD's
//!   own; and it does not keep comments or formatting of a file it rewrites.
//! - Composition is not followed: this reader works on the one layer through the crate's
//!   layer API (which parses from memory and needs no asset resolution), not on a composed
//!   `Stage`, so `subLayers` are an error, and so are references, payloads, inherits, specializes and variant sets on a
//!   `BasisCurves` prim (flatten with `usdcat --flatten` first). Prims' own transforms
//!   (`xformOp`s) are not applied: points are read and written in prim space.
//! - Only `.usda` text: binary `.usdc`/`.usd` and `.usdz` are not read or written here.
//! - `nan` and `inf` parse; validation then rejects them, naming strand and vertex.
//! - Nesting deeper than [`MAX_NESTING`] (200) levels of `{`, `(` and `[` is an error naming the
//!   line, found by a scan before parsing: the crate's parser recurses per level and a deeper
//!   file would overflow the stack.

use std::collections::BTreeMap;
use std::collections::btree_map::Entry;
use std::panic::{AssertUnwindSafe, catch_unwind};

use openusd::gf;
use openusd::sdf::{self, AbstractData, Path, SpecType, Specifier, Value, Variability};
use openusd::tf::Token;

use crate::binary::{check_f32_range, malformed};
use crate::error::{GroomError, Result};
use crate::io::{Format, ReadOptions, check_writable, finish_read};
use crate::model::{CurveGroup, Groom, UpAxis};

/// Prim path of a groom written without groups (and read back without groups).
pub const DEFAULT_PRIM_PATH: &str = "/Groom/Hair";
/// Primvar (without `primvars:`) holding the rest positions.
pub const REST_POINTS_PRIMVAR: &str = "preload:restPoints";
/// Primvar (without `primvars:`) holding the pinned flags.
pub const PINNED_PRIMVAR: &str = "preload:pinned";

/// The deepest nesting of `{`, `(` and `[` (counted together) a `.usda` file may have; deeper
/// files are refused before parsing with an error naming the line. The USD text parser recurses
/// once per level (prims, dictionaries, metadata, arrays), so 10,000 nested prims overflowed the
/// stack and aborted the process; a real groom needs about 6 levels
/// (`def Xform` ancestors, the curves prim, its points array of tuples).
pub const MAX_NESTING: usize = 200;

/// The most elements a group name (prim path) may have for the writer: each element nests one
/// prim (`def Xform "Groom" { ... }`), and a curves prim nests at most 3 levels more (an
/// attribute's metadata, an array, a tuple), so every file the writer makes stays within
/// [`MAX_NESTING`] and reads back. Without it a 20 KB JSON groom whose group was named
/// `/a/a/.../a` (10,000 elements) was written as a 600 MB `.usda` (every prim repeats its full
/// path) that no reader could read.
pub const MAX_PRIM_DEPTH: usize = MAX_NESTING - 10;

/// USD's fallback `metersPerUnit` when a layer does not author it (centimetres).
const FALLBACK_METERS_PER_UNIT: f64 = 0.01;

/// Read a groom from `.usda` text with the default [`ReadOptions`] (parse and validate).
pub fn read_str(text: &str) -> Result<Groom> {
    finish_read(decode(text)?.0, Format::Usda, &ReadOptions::default()).map(|(g, _)| g)
}

/// Encode a groom as `.usda` text (validates first).
pub fn write_string(groom: &Groom) -> Result<String> {
    check_writable(groom)?;
    encode(groom, &UsdNames::default())
}

/// An animation of a groom's points: one position per point per frame, and its timing.
#[derive(Debug, Clone, Copy)]
pub struct Animation<'a> {
    /// Per frame every vertex position, groom units (the layout of `Groom::points`).
    pub frames: &'a [Vec<[f64; 3]>],
    /// Frames per second (`timeCodesPerSecond` and `framesPerSecond`).
    pub fps: f64,
    /// The time code of the first frame (`startTimeCode`); frame `i` is at `start + i`.
    pub start: f64,
}

/// Encode a groom as `.usda` text with time-sampled `points` (validates first): the layer sets
/// `timeCodesPerSecond`, `framesPerSecond`, `startTimeCode` and `endTimeCode`, and each
/// curves prim's `points` keeps the groom's points as its default and gets one time sample
/// (`point3f[]`) per frame. Every frame must have one finite position per point.
pub fn write_string_animated(groom: &Groom, animation: &Animation<'_>) -> Result<String> {
    check_animation(groom, animation)?;
    encode_text(groom, &UsdNames::default(), Some(animation))
}

/// Check a groom and its animation before it is encoded (`.usda` or `.usdc`).
pub(crate) fn check_animation(groom: &Groom, animation: &Animation<'_>) -> Result<()> {
    check_writable(groom)?;
    if !(animation.fps.is_finite() && animation.fps > 0.0 && animation.start.is_finite()) {
        return Err(GroomError::invalid(
            None,
            None,
            format!(
                "animation timing must be finite with positive fps, got {} fps from {}",
                animation.fps, animation.start
            ),
        ));
    }
    crate::validate::check_frames(groom, animation.frames)?;
    Ok(())
}

fn invalid_at(prim: &str, message: impl std::fmt::Display) -> GroomError {
    GroomError::invalid(None, None, format!("prim {prim}: {message}"))
}

/// Check that every primvar of `groom` can be written under its own name: a valid USD
/// property name, and none this writer uses itself.
fn check_primvar_names(groom: &Groom, names: &UsdNames) -> Result<()> {
    names.validate()?;
    let taken = names.primvars();
    for name in groom.primvars.keys() {
        if name == REST_POINTS_PRIMVAR
            || name == PINNED_PRIMVAR
            || name == "widths"
            || taken.contains(&name.as_str())
        {
            return Err(GroomError::invalid(
                None,
                None,
                format!("primvar '{name}' collides with a name this writer uses itself"),
            ));
        }
        if !is_namespaced_identifier(name) {
            return Err(GroomError::invalid(
                None,
                None,
                format!("primvar '{name}' is not a valid USD property name"),
            ));
        }
    }
    Ok(())
}

/// Check that the per-point primvar `property` of `prim` has one value (of `len`) per point.
fn one_per_point(prim: &str, property: &str, len: usize, vertices: usize) -> Result<()> {
    if len == vertices {
        return Ok(());
    }
    Err(invalid_at(
        prim,
        format!("{property} has {len} values but there are {vertices} points"),
    ))
}

/// Parse without validation of values (the read pipeline validates).
pub(crate) fn decode(text: &str) -> Result<(Groom, Vec<String>)> {
    if text.trim().is_empty() {
        return Err(malformed("empty file: no USD layer"));
    }
    check_nesting(text)?;
    // The tokenizer takes ASCII identifiers only; usd-core writes UTF-8 ones (`crème`). They
    // are read through an ASCII spelling and given back their own afterwards.
    let escaped = escape_utf8_identifiers(text);
    let text = escaped.as_deref().unwrap_or(text);
    let parsed = catch_unwind(AssertUnwindSafe(|| {
        let mut parser = openusd::usda::parser::Parser::new(text);
        match parser.parse() {
            Ok(specs) => Ok(specs),
            Err(e) => Err(match parser.last_error_highlight() {
                Some(h) => format!("line {}, column {}: {e:#}", h.line, h.column),
                None => format!("{e:#}"),
            }),
        }
    }));
    let specs = match parsed {
        Ok(Ok(specs)) => specs,
        Ok(Err(message)) => return Err(malformed(format!("USD text parse error at {message}"))),
        Err(_) => return Err(malformed("the USD text parser failed (openusd panicked)")),
    };
    let (mut groom, mut notes) = decode_data(&sdf::Data::from_specs(specs))?;
    if escaped.is_some() {
        for note in &mut notes {
            *note = unescape_utf8_identifiers(note);
        }
        groom.primvars = std::mem::take(&mut groom.primvars)
            .into_iter()
            .map(|(name, values)| (unescape_utf8_identifiers(&name), values))
            .collect();
        for group in &mut groom.groups {
            group.name = unescape_utf8_identifiers(&group.name);
        }
    }
    Ok((groom, notes))
}

/// How a non-ASCII character of an identifier is spelt for the tokenizer: `__utf8x` and its
/// code point in hex, then `__`.
const UTF8_ESCAPE: &str = "__utf8x";

/// `text` with every non-ASCII character outside strings, asset paths and comments spelt as
/// [`UTF8_ESCAPE`] says, or `None` when there is none (or the text already holds the escape,
/// which could not then be told apart).
fn escape_utf8_identifiers(text: &str) -> Option<String> {
    if text.is_ascii() || text.contains(UTF8_ESCAPE) {
        return None;
    }
    let mut out = String::with_capacity(text.len() + 64);
    let mut escaped = false;
    let mut rest = text;
    // Regions copied as they are: (opening, closing, backslash escapes inside).
    const VERBATIM: [(&str, &str, bool); 8] = [
        ("\"\"\"", "\"\"\"", false),
        ("'''", "'''", false),
        ("\"", "\"", true),
        ("'", "'", true),
        ("@@@", "@@@", false),
        ("@", "@", false),
        ("#", "\n", false),
        ("/*", "*/", false),
    ];
    'scan: while let Some(c) = rest.chars().next() {
        for (open, close, backslash) in VERBATIM {
            if let Some(after) = rest.strip_prefix(open) {
                let mut end = 0;
                let bytes = after.as_bytes();
                loop {
                    match after[end..].find(close) {
                        // Unterminated: the parser reports it; copy the rest.
                        None => {
                            end = after.len();
                            break;
                        }
                        Some(at) => {
                            let at = end + at;
                            let backslashes = bytes[..at]
                                .iter()
                                .rev()
                                .take_while(|&&b| b == b'\\')
                                .count();
                            end = at + close.len();
                            if !(backslash && backslashes % 2 == 1) {
                                break;
                            }
                        }
                    }
                }
                let taken = open.len() + end;
                out.push_str(&rest[..taken]);
                rest = &rest[taken..];
                continue 'scan;
            }
        }
        if c.is_ascii() {
            out.push(c);
        } else {
            out.push_str(&format!("{UTF8_ESCAPE}{:x}__", u32::from(c)));
            escaped = true;
        }
        rest = &rest[c.len_utf8()..];
    }
    escaped.then_some(out)
}

/// The name `name` read through [`escape_utf8_identifiers`], with its own characters back.
fn unescape_utf8_identifiers(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut rest = name;
    while let Some(at) = rest.find(UTF8_ESCAPE) {
        out.push_str(&rest[..at]);
        let after = &rest[at + UTF8_ESCAPE.len()..];
        let decoded = after.find("__").and_then(|end| {
            u32::from_str_radix(&after[..end], 16)
                .ok()
                .and_then(char::from_u32)
                .map(|c| (c, end + 2))
        });
        match decoded {
            Some((c, used)) => {
                out.push(c);
                rest = &after[used..];
            }
            None => {
                out.push_str(UTF8_ESCAPE);
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Read the groom of one USD layer, whatever its encoding (text or crate), without validation
/// of values, with what the layer holds that the groom does not (see
/// [`crate::ReadReport::not_read`]). The `.usdc` and `.usdz` readers call it after their own
/// guards.
pub(crate) fn decode_data(data: &dyn AbstractData) -> Result<(Groom, Vec<String>)> {
    let root = Path::abs_root();

    if let Some(Value::StringVec(layers)) = field(data, &root, "subLayers")
        && !layers.is_empty()
    {
        return Err(malformed(format!(
            "the layer has subLayers {layers:?}, which this reader does not compose; flatten \
             the stage first (usdcat --flatten)"
        )));
    }
    let up_axis = match field(data, &root, "upAxis") {
        None => UpAxis::Y,
        Some(v) => match text_of(&v).as_deref() {
            Some("Y") => UpAxis::Y,
            Some("Z") => UpAxis::Z,
            _ => {
                return Err(malformed(format!("upAxis {v:?} is not supported (Y or Z)")));
            }
        },
    };
    let meters_per_unit = match field(data, &root, "metersPerUnit") {
        None => FALLBACK_METERS_PER_UNIT,
        Some(v) => {
            let m = scalar(&v)
                .ok_or_else(|| malformed(format!("metersPerUnit {v:?} is not a number")))?;
            // Checked here, where the file's own value is known: its reciprocal (0 → inf)
            // would report a value the file does not contain.
            if !(m.is_finite() && m > 0.0 && (1.0 / m).is_finite()) {
                return Err(malformed(format!(
                    "metersPerUnit must be finite and positive (with a finite reciprocal), got \
                     {m:e}"
                )));
            }
            m
        }
    };

    let mut prims = Vec::new();
    let mut arcs = Vec::new();
    let mut notes = Vec::new();
    collect_curves(data, &root, &mut prims, &mut arcs, &mut notes)?;
    if prims.is_empty() {
        return Err(malformed(format!(
            "no linear BasisCurves prims{}",
            if arcs.is_empty() {
                String::new()
            } else {
                format!(
                    " in this layer (composition arcs are not followed: {})",
                    arcs.join(", ")
                )
            }
        )));
    }

    let mut parts = Vec::with_capacity(prims.len());
    for prim in &prims {
        parts.push(read_prim(data, prim, &mut notes)?);
    }
    let mut groom = merge(&prims, parts)?;
    groom.up_axis = up_axis;
    groom.units_per_meter = 1.0 / meters_per_unit;
    if groom.groups.len() == 1 && groom.groups[0].name == DEFAULT_PRIM_PATH {
        groom.groups.clear();
    }
    Ok((groom, notes))
}

/// Refuse `.usda` text nested deeper than [`MAX_NESTING`] levels of `{`, `(` and `[`, before
/// the recursive parser sees it. A cheap scan that follows the tokenizer's rules for what is not
/// code: strings (`"..."` and `'...'` with backslash escapes, `"""..."""` and `'''...'''`),
/// asset paths (`@...@`, `@@@...@@@`), `#` line comments (the `#usda` header is one) and
/// `/* */` block comments; brackets inside them do not count. Closing brackets are not matched
/// against their openers (the parser reports mismatches); the depth never goes below 0. An
/// unterminated string or comment ends the scan: the tokenizer fails there too, so the parser
/// never recurses past it.
fn check_nesting(text: &str) -> Result<()> {
    let bytes = text.as_bytes();
    let mut depth = 0usize;
    let mut line = 1usize;
    let mut i = 0usize;
    // Skip to just after the first occurrence of `end` at or after `from`, counting lines;
    // `None` if it does not occur.
    let skip_to = |from: usize, end: &[u8], line: &mut usize| -> Option<usize> {
        let rest = bytes.get(from..)?;
        let at = rest.windows(end.len()).position(|w| w == end)?;
        *line += rest[..at + end.len()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        Some(from + at + end.len())
    };
    while i < bytes.len() {
        let b = bytes[i];
        let next = match b {
            b'\n' => {
                line += 1;
                Some(i + 1)
            }
            b'#' => Some(
                bytes[i..]
                    .iter()
                    .position(|&c| c == b'\n' || c == b'\r')
                    .map_or(bytes.len(), |n| i + n),
            ),
            b'/' if bytes.get(i + 1) == Some(&b'*') => skip_to(i + 2, b"*/", &mut line),
            b'"' | b'\'' => {
                let triple = [b, b, b];
                if bytes[i..].starts_with(&triple) {
                    skip_to(i + 3, &triple, &mut line)
                } else {
                    // Backslash escapes; the tokenizer lets such a string span lines.
                    let mut j = i + 1;
                    loop {
                        match bytes.get(j) {
                            None => break None,
                            Some(&c) if c == b => break Some(j + 1),
                            Some(b'\\') => {
                                if bytes.get(j + 1) == Some(&b'\n') {
                                    line += 1;
                                }
                                j += 2;
                            }
                            Some(b'\n') => {
                                line += 1;
                                j += 1;
                            }
                            Some(_) => j += 1,
                        }
                    }
                }
            }
            b'@' => {
                if bytes[i..].starts_with(b"@@@") {
                    skip_to(i + 3, b"@@@", &mut line)
                } else {
                    skip_to(i + 1, b"@", &mut line)
                }
            }
            b'{' | b'(' | b'[' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(malformed(format!(
                        "line {line}: `{}` nests deeper than {MAX_NESTING} levels of {{, ( and [ \
                         (this reader's limit; a groom needs a handful): refused before parsing",
                        char::from(b)
                    )));
                }
                Some(i + 1)
            }
            b'}' | b')' | b']' => {
                depth = depth.saturating_sub(1);
                Some(i + 1)
            }
            _ => Some(i + 1),
        };
        match next {
            Some(n) => i = n,
            None => break,
        }
    }
    Ok(())
}

fn field(data: &dyn AbstractData, path: &Path, name: &str) -> Option<Value> {
    match data.try_field(path, name) {
        Ok(Some(v)) => Some(v.into_owned()),
        _ => None,
    }
}

fn tokens(data: &dyn AbstractData, path: &Path, name: &str) -> Vec<String> {
    match field(data, path, name) {
        Some(Value::TokenVec(v)) => v.iter().map(|t| t.as_str().to_string()).collect(),
        _ => Vec::new(),
    }
}

fn text_of(v: &Value) -> Option<String> {
    match v {
        Value::Token(t) => Some(t.as_str().to_string()),
        Value::String(s) => Some(s.clone()),
        _ => None,
    }
}

fn scalar(v: &Value) -> Option<f64> {
    match v {
        Value::Double(x) => Some(*x),
        Value::Float(x) => Some(f64::from(*x)),
        Value::Half(x) => Some(f64::from(x.to_f32())),
        Value::Int(x) => Some(f64::from(*x)),
        Value::Int64(x) => Some(*x as f64),
        _ => None,
    }
}

/// Depth-first, file order: active `def BasisCurves` prims; composition arcs found on the way.
fn collect_curves(
    data: &dyn AbstractData,
    parent: &Path,
    out: &mut Vec<Path>,
    arcs: &mut Vec<String>,
    notes: &mut Vec<String>,
) -> Result<()> {
    for name in tokens(data, parent, "primChildren") {
        if parent.as_str().matches('/').count() > MAX_NESTING {
            return Err(malformed(format!(
                "prims nest deeper than {MAX_NESTING} levels"
            )));
        }
        let path = parent
            .append_path(name.as_str())
            .map_err(|e| malformed(format!("bad prim name '{name}' under {parent}: {e}")))?;
        // A crate file's children are tokens of any text: `..` or a path would walk back up
        // (and recurse forever). A child must be one element below its parent.
        let expected = if parent.as_str() == "/" {
            format!("/{name}")
        } else {
            format!("{parent}/{name}")
        };
        if name.is_empty() || name.contains('/') || path.as_str() != expected {
            return Err(malformed(format!(
                "prim {parent} lists a child '{name}' that is not a prim name"
            )));
        }
        if matches!(field(data, &path, "active"), Some(Value::Bool(false))) {
            continue;
        }
        let specifier = match field(data, &path, "specifier") {
            Some(Value::Specifier(s)) => s,
            _ => Specifier::Def,
        };
        let arc_fields: Vec<&str> = [
            "references",
            "payload",
            "inherits",
            "specializes",
            "variantSetNames",
        ]
        .into_iter()
        .filter(|f| data.has_field(&path, f))
        .collect();
        if !arc_fields.is_empty() {
            arcs.push(format!("{} on {path}", arc_fields.join("/")));
        }
        let is_curves = matches!(
            field(data, &path, "typeName"),
            Some(Value::Token(t)) if t.as_str() == "BasisCurves"
        );
        if is_curves && specifier == Specifier::Def {
            if !arc_fields.is_empty() {
                return Err(malformed(format!(
                    "prim {path} has {}, which this reader does not compose; flatten the stage \
                     first (usdcat --flatten)",
                    arc_fields.join(", ")
                )));
            }
            out.push(path.clone());
        } else {
            // Grouping prims carry nothing of their own; anything else is not read.
            let type_name = match field(data, &path, "typeName") {
                Some(Value::Token(t)) => t.as_str().to_string(),
                _ => String::new(),
            };
            if specifier == Specifier::Class {
                notes.push(format!("class prim {path}"));
            } else if !matches!(type_name.as_str(), "" | "Xform" | "Scope") {
                notes.push(format!("prim {path} ({type_name})"));
            }
        }
        if specifier != Specifier::Class {
            collect_curves(data, &path, out, arcs, notes)?;
        }
    }
    Ok(())
}

/// The value of an attribute: its default, else its earliest time sample.
fn attribute_value(data: &dyn AbstractData, attr: &Path) -> Option<Value> {
    match field(data, attr, "default") {
        Some(Value::ValueBlock) => None,
        Some(v) => Some(v),
        None => match field(data, attr, "timeSamples") {
            Some(Value::TimeSamples(mut samples)) => {
                samples.sort_by(|a, b| a.0.total_cmp(&b.0));
                samples
                    .into_iter()
                    .map(|(_, v)| v)
                    .find(|v| !matches!(v, Value::ValueBlock))
            }
            _ => None,
        },
    }
}

fn vectors(v: &Value) -> Option<Vec<[f64; 3]>> {
    match v {
        Value::Vec3fVec(a) => Some(
            a.iter()
                .map(|p| [f64::from(p.x), f64::from(p.y), f64::from(p.z)])
                .collect(),
        ),
        Value::Vec3dVec(a) => Some(a.iter().map(|p| [p.x, p.y, p.z]).collect()),
        Value::Vec3hVec(a) => Some(
            a.iter()
                .map(|p| {
                    [
                        f64::from(p.x.to_f32()),
                        f64::from(p.y.to_f32()),
                        f64::from(p.z.to_f32()),
                    ]
                })
                .collect(),
        ),
        _ => None,
    }
}

fn floats(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::FloatVec(a) => Some(a.iter().map(|&x| f64::from(x)).collect()),
        Value::DoubleVec(a) => Some(a.clone()),
        Value::HalfVec(a) => Some(a.iter().map(|x| f64::from(x.to_f32())).collect()),
        Value::Float(_) | Value::Double(_) | Value::Half(_) => scalar(v).map(|x| vec![x]),
        _ => None,
    }
}

/// One prim's data, each optional array already per vertex.
struct PrimData {
    counts: Vec<usize>,
    points: Vec<[f64; 3]>,
    widths: Option<Vec<f64>>,
    primvars: BTreeMap<String, Vec<f64>>,
    rest_points: Option<Vec<[f64; 3]>>,
    pinned: Option<Vec<bool>>,
}

/// Expand `values` to one per vertex according to `interpolation` (or the length when absent).
fn per_vertex<T: Clone>(
    prim: &str,
    what: &str,
    values: Vec<T>,
    interpolation: Option<&str>,
    counts: &[usize],
    vertices: usize,
) -> Result<Vec<T>> {
    let curves = counts.len();
    let interpolation = match interpolation {
        Some(i) => i,
        None if values.len() == vertices => "vertex",
        None if values.len() == curves => "uniform",
        None if values.len() == 1 => "constant",
        None => {
            return Err(invalid_at(
                prim,
                format!(
                    "{what} has {} values but there are {vertices} vertices and {curves} curves \
                     (and no interpolation metadata)",
                    values.len()
                ),
            ));
        }
    };
    let expected = match interpolation {
        "constant" => 1,
        "uniform" => curves,
        "vertex" | "varying" | "faceVarying" => vertices,
        other => {
            return Err(invalid_at(
                prim,
                format!("{what} has unsupported interpolation '{other}'"),
            ));
        }
    };
    if values.len() != expected {
        return Err(invalid_at(
            prim,
            format!(
                "{what} has {} values, but {interpolation} interpolation needs {expected}",
                values.len()
            ),
        ));
    }
    Ok(match interpolation {
        "constant" => vec![values[0].clone(); vertices],
        "uniform" => counts
            .iter()
            .zip(values)
            .flat_map(|(&n, v)| std::iter::repeat_n(v, n))
            .collect(),
        _ => values,
    })
}

/// What a property holds for preload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    RestPoints,
    Pinned,
}

/// The `customData` key that marks a rest-points or pinned property written under another
/// name ([`UsdNames`]), and its two values.
pub const ROLE_KEY: &str = "preload";

/// A property's preload role: by its default name, or by the [`ROLE_KEY`] marker.
fn role_of(data: &dyn AbstractData, attr: &Path, property: &str) -> Option<Role> {
    if property == format!("primvars:{REST_POINTS_PRIMVAR}") {
        return Some(Role::RestPoints);
    }
    if property == format!("primvars:{PINNED_PRIMVAR}") {
        return Some(Role::Pinned);
    }
    match field(data, attr, "customData") {
        Some(Value::Dictionary(d)) => match d.get(ROLE_KEY).and_then(text_of).as_deref() {
            Some("restPoints") => Some(Role::RestPoints),
            Some("pinned") => Some(Role::Pinned),
            _ => None,
        },
        _ => None,
    }
}

/// The USD property names the writers give the preload result, so that other tools pick it
/// up: Houdini reads `primvars:rest` as its `rest` point attribute, RenderMan's reference
/// position is `__Pref`, the OmniPhysics deformable-curves proposal names `restShapePoints`
/// (see `docs/formats.md`, "Rest-shape names"). A property written under another name than
/// the default carries `customData = { string preload = "restPoints" }` (or `"pinned"`), by
/// which every reader here finds it again whatever the name; the default names are always
/// recognised. Names apply to the USD formats (`.usda`, `.usdc`, `.usd`, `.usdz`); `.json` has
/// its own fixed keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsdNames {
    /// The full property name of the rest points (point3d[], vertex interpolation when it is a
    /// primvar). Default `primvars:preload:restPoints`.
    pub rest_points: String,
    /// The full property name of the per-vertex pinned flags (bool[]). Default
    /// `primvars:preload:pinned`.
    pub pinned: String,
}

impl Default for UsdNames {
    fn default() -> Self {
        UsdNames {
            rest_points: format!("primvars:{REST_POINTS_PRIMVAR}"),
            pinned: format!("primvars:{PINNED_PRIMVAR}"),
        }
    }
}

/// Properties of a `BasisCurves` prim the writer authors itself or USD defines for curves.
const RESERVED_PROPERTIES: [&str; 12] = [
    "points",
    "widths",
    "primvars:widths",
    "curveVertexCounts",
    "type",
    "basis",
    "wrap",
    "extent",
    "normals",
    "velocities",
    "accelerations",
    "primvars:normals",
];

/// Whether `text` is a USD identifier: a letter (Unicode XID_Start) or `_`, then letters,
/// digits or `_` (XID_Continue), as usd-core accepts and writes them.
pub fn is_identifier(text: &str) -> bool {
    let mut chars = text.chars();
    chars
        .next()
        .is_some_and(|c| c == '_' || unicode_ident::is_xid_start(c))
        && chars.all(unicode_ident::is_xid_continue)
}

/// Whether `text` is a namespaced USD property name: identifiers joined by `:`.
pub fn is_namespaced_identifier(text: &str) -> bool {
    text.split(':').all(is_identifier)
}

impl UsdNames {
    /// Check the names: valid USD property names (identifiers joined by `:`), different from
    /// each other, from the properties a curves prim already has (`points`, `widths`, ...)
    /// and not ending in `:indices`.
    pub fn validate(&self) -> Result<()> {
        for (what, name) in [
            ("rest_name", &self.rest_points),
            ("pinned_name", &self.pinned),
        ] {
            if !is_namespaced_identifier(name)
                || name.ends_with(":indices")
                || RESERVED_PROPERTIES.contains(&name.as_str())
            {
                return Err(GroomError::invalid(
                    None,
                    None,
                    format!(
                        "{what} '{name}' is not a usable USD property name (identifiers, \
                         each a letter or '_' then letters, digits or '_', joined by ':', e.g. \
                         primvars:rest; not one of {})",
                        RESERVED_PROPERTIES.join(", ")
                    ),
                ));
            }
        }
        if self.rest_points == self.pinned {
            return Err(GroomError::invalid(
                None,
                None,
                format!("rest_name and pinned_name are both '{}'", self.rest_points),
            ));
        }
        Ok(())
    }

    /// Check, before any work, that a result for `groom` can be written under these names:
    /// the names are usable and no primvar of the groom takes one of them.
    pub fn check_for(&self, groom: &Groom) -> Result<()> {
        check_primvar_names(groom, self)
    }

    /// The primvar names (without `primvars:`) these names take.
    fn primvars(&self) -> Vec<&str> {
        [&self.rest_points, &self.pinned]
            .into_iter()
            .filter_map(|n| n.strip_prefix("primvars:"))
            .collect()
    }
}

fn read_prim(data: &dyn AbstractData, prim: &Path, notes: &mut Vec<String>) -> Result<PrimData> {
    let name = prim.as_str();
    let attr = |property: &str| {
        prim.append_property(property)
            .map_err(|e| malformed(format!("prim {name}: bad property '{property}': {e}")))
    };
    let value =
        |property: &str| -> Result<Option<Value>> { Ok(attribute_value(data, &attr(property)?)) };
    let token = |property: &str| -> Result<Option<String>> {
        Ok(value(property)?.as_ref().and_then(text_of))
    };
    match token("type")?.as_deref() {
        Some("linear") => {}
        None => {
            return Err(invalid_at(
                name,
                "curve type is not authored, and USD's fallback is cubic; only linear curves \
                 are supported (author uniform token type = \"linear\")",
            ));
        }
        Some(other) => {
            return Err(invalid_at(
                name,
                format!("curve type '{other}': only linear BasisCurves are supported"),
            ));
        }
    }
    if let Some(wrap) = token("wrap")?
        && wrap != "nonperiodic"
        && wrap != "pinned"
    {
        return Err(invalid_at(
            name,
            format!("wrap '{wrap}': only open (nonperiodic) curves are supported"),
        ));
    }
    let counts = match value("curveVertexCounts")? {
        Some(Value::IntVec(c)) => c
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                usize::try_from(n).map_err(|_| {
                    invalid_at(name, format!("curveVertexCounts[{i}] is negative ({n})"))
                })
            })
            .collect::<Result<Vec<_>>>()?,
        Some(other) => {
            return Err(invalid_at(
                name,
                format!("curveVertexCounts is not an int[] ({other:?})"),
            ));
        }
        None => return Err(invalid_at(name, "has no curveVertexCounts")),
    };
    let points = match value("points")? {
        Some(v) => {
            vectors(&v).ok_or_else(|| invalid_at(name, "points is not an array of 3-vectors"))?
        }
        None => return Err(invalid_at(name, "has no points")),
    };
    let vertices = points.len();
    let total: usize = counts.iter().sum();
    if total != vertices {
        return Err(invalid_at(
            name,
            format!(
                "curveVertexCounts of {} curves sum to {total} but there are {vertices} points",
                counts.len()
            ),
        ));
    }

    let interpolation = |property: &str| -> Result<Option<String>> {
        let p = attr(property)?;
        if let Some(size) = field(data, &p, "elementSize").as_ref().and_then(scalar)
            && size != 1.0
        {
            return Err(invalid_at(
                name,
                format!("{property} has elementSize {size}; only 1 is supported"),
            ));
        }
        Ok(field(data, &p, "interpolation").as_ref().and_then(text_of))
    };
    // Indexed primvars: `primvars:NAME:indices` selects from the authored values.
    let indexed = |property: &str, len: usize| -> Result<Option<Vec<usize>>> {
        match value(&format!("{property}:indices"))? {
            Some(Value::IntVec(ix)) => ix
                .iter()
                .map(|&i| {
                    usize::try_from(i).ok().filter(|&i| i < len).ok_or_else(|| {
                        invalid_at(
                            name,
                            format!("{property}:indices has {i}, out of range of {len} values"),
                        )
                    })
                })
                .collect::<Result<Vec<_>>>()
                .map(Some),
            _ => Ok(None),
        }
    };
    let expand_floats = |property: &str, v: Value| -> Result<Vec<f64>> {
        let mut values = floats(&v)
            .ok_or_else(|| invalid_at(name, format!("{property} is not a float array")))?;
        if let Some(ix) = indexed(property, values.len())? {
            values = ix.iter().map(|&i| values[i]).collect();
        }
        per_vertex(
            name,
            property,
            values,
            interpolation(property)?.as_deref(),
            &counts,
            vertices,
        )
    };

    let properties = tokens(data, prim, "propertyChildren");
    let widths_property = if properties.iter().any(|p| p == "primvars:widths") {
        "primvars:widths"
    } else {
        "widths"
    };
    let widths = match value(widths_property)? {
        Some(v) => Some(expand_floats(widths_property, v)?),
        None => None,
    };
    let mut primvars = BTreeMap::new();
    let mut rest_points = None;
    let mut pinned = None;
    for property in &properties {
        let role = role_of(data, &attr(property)?, property);
        let primvar = match property.strip_prefix("primvars:") {
            Some(p) => p,
            None if role.is_some() => property.as_str(),
            None => continue,
        };
        if role.is_none() && (primvar == "widths" || primvar.ends_with(":indices")) {
            continue;
        }
        let Some(v) = value(property)? else {
            continue;
        };
        if role == Some(Role::RestPoints) {
            let r = vectors(&v).ok_or_else(|| {
                invalid_at(name, format!("{property} is not an array of 3-vectors"))
            })?;
            one_per_point(name, property, r.len(), vertices)?;
            rest_points = Some(r);
        } else if role == Some(Role::Pinned) {
            let flags: Vec<bool> = match &v {
                Value::BoolVec(b) => b.clone(),
                Value::IntVec(i) => i.iter().map(|&x| x != 0).collect(),
                Value::UcharVec(i) => i.iter().map(|&x| x != 0).collect(),
                other => {
                    return Err(invalid_at(
                        name,
                        format!("{property} is not a bool[] or int[] ({other:?})"),
                    ));
                }
            };
            one_per_point(name, property, flags.len(), vertices)?;
            pinned = Some(flags);
        } else if floats(&v).is_some() {
            if let Some(kind @ ("constant" | "uniform")) = interpolation(property)?.as_deref() {
                notes.push(format!(
                    "the {kind} interpolation of {property} of {name} (read, and written, one \
                     value per vertex)"
                ));
            }
            primvars.insert(primvar.to_string(), expand_floats(property, v)?);
        } else {
            notes.push(format!("{property} of {name} (not a float primvar)"));
        }
    }
    Ok(PrimData {
        counts,
        points,
        widths,
        primvars,
        rest_points,
        pinned,
    })
}

/// Concatenate the prims into one groom with one group per prim.
fn merge(prims: &[Path], parts: Vec<PrimData>) -> Result<Groom> {
    let first = &parts[0];
    let names: Vec<&String> = first.primvars.keys().collect();
    for (prim, part) in prims.iter().zip(&parts) {
        let same = part.widths.is_some() == first.widths.is_some()
            && part.rest_points.is_some() == first.rest_points.is_some()
            && part.pinned.is_some() == first.pinned.is_some()
            && part.primvars.keys().collect::<Vec<_>>() == names;
        if !same {
            return Err(invalid_at(
                prim.as_str(),
                format!(
                    "carries different optional data (widths, primvars, rest points, pinned) \
                     than {}; every prim of a groom must carry the same",
                    prims[0]
                ),
            ));
        }
    }
    let mut groom = Groom::default();
    for (prim, part) in prims.iter().zip(parts) {
        groom.groups.push(CurveGroup {
            name: prim.as_str().to_string(),
            curves: part.counts.len(),
        });
        groom.curve_vertex_counts.extend(part.counts);
        groom.points.extend(part.points);
        if let Some(w) = part.widths {
            groom.widths.get_or_insert_with(Vec::new).extend(w);
        }
        if let Some(r) = part.rest_points {
            groom.rest_points.get_or_insert_with(Vec::new).extend(r);
        }
        if let Some(p) = part.pinned {
            groom.pinned.get_or_insert_with(Vec::new).extend(p);
        }
        for (name, values) in part.primvars {
            match groom.primvars.entry(name) {
                Entry::Vacant(e) => {
                    e.insert(values);
                }
                Entry::Occupied(mut e) => e.get_mut().extend(values),
            }
        }
    }
    Ok(groom)
}

/// `metersPerUnit` for `units_per_meter`: the reciprocal, nudged by an ulp if needed so that
/// the reader's `1 / metersPerUnit` gives back exactly `units_per_meter`.
fn meters_per_unit(units_per_meter: f64) -> f64 {
    let m = 1.0 / units_per_meter;
    [m, m.next_up(), m.next_down()]
        .into_iter()
        .find(|&c| 1.0 / c == units_per_meter)
        .unwrap_or(m)
}

/// Check a group name is an absolute prim path of valid identifiers, and split it.
fn prim_elements(name: &str) -> Option<Vec<&str>> {
    let rest = name.strip_prefix('/')?;
    let elements: Vec<&str> = rest.split('/').collect();
    elements
        .iter()
        .all(|e| is_identifier(e))
        .then_some(elements)
}

fn token(s: &str) -> Value {
    Value::Token(Token::from(s))
}

/// Authors the attributes of one prim, remembering their order for `propertyChildren`.
struct PrimWriter<'a> {
    data: &'a mut sdf::Data,
    prim: Path,
    properties: Vec<Token>,
}

impl PrimWriter<'_> {
    fn add(
        &mut self,
        name: &str,
        type_name: &str,
        value: Value,
        interpolation: Option<&str>,
    ) -> Result<()> {
        let path = self.prim.append_property(name).map_err(|e| {
            GroomError::invalid(None, None, format!("bad property name '{name}': {e}"))
        })?;
        let spec = self.data.create_spec(path, SpecType::Attribute);
        spec.add("typeName", token(type_name));
        if name == "type" {
            spec.add("variability", Value::Variability(Variability::Uniform));
        }
        spec.add("default", value);
        if let Some(i) = interpolation {
            spec.add("interpolation", token(i));
        }
        self.properties.push(Token::from(name));
        Ok(())
    }

    /// Mark the property `name` with its preload role (`customData`, see [`UsdNames`]).
    fn mark(&mut self, name: &str, role: &str) -> Result<()> {
        let path = self.prim.append_property(name).map_err(|e| {
            GroomError::invalid(None, None, format!("bad property name '{name}': {e}"))
        })?;
        let spec = self
            .data
            .spec_mut(&path)
            .ok_or_else(|| GroomError::invalid(None, None, "internal: missing property spec"))?;
        let mut data = std::collections::HashMap::new();
        data.insert(ROLE_KEY.to_string(), Value::String(role.to_string()));
        spec.add("customData", Value::Dictionary(data));
        Ok(())
    }

    fn finish(self) -> Result<()> {
        let spec = self
            .data
            .spec_mut(&self.prim)
            .ok_or_else(|| GroomError::invalid(None, None, "internal: missing prim spec"))?;
        spec.add("propertyChildren", Value::TokenVec(self.properties));
        Ok(())
    }
}

fn vec3f(points: &[[f64; 3]]) -> Value {
    Value::Vec3fVec(
        points
            .iter()
            .map(|p| gf::Vec3f::from([p[0] as f32, p[1] as f32, p[2] as f32]))
            .collect(),
    )
}

fn floats_f32(values: &[f64]) -> Value {
    Value::FloatVec(values.iter().map(|&x| x as f32).collect())
}

/// Encode an already validated groom.
pub(crate) fn encode(groom: &Groom, names: &UsdNames) -> Result<String> {
    encode_text(groom, names, None)
}

/// [`encode`], with the points time-sampled when `animation` is given.
fn encode_text(
    groom: &Groom,
    names: &UsdNames,
    animation: Option<&Animation<'_>>,
) -> Result<String> {
    let data = encode_data(groom, names, animation)?;
    openusd::usda::TextWriter::write_to_string(&data)
        .map_err(|e| GroomError::invalid(None, None, format!("USD text writer failed: {e:#}")))
}

/// The USD layer of an already validated groom, as `.usda` and `.usdc` write it (see the
/// module documentation for what it holds), with the points time-sampled when `animation` is
/// given.
pub(crate) fn encode_data(
    groom: &Groom,
    names: &UsdNames,
    animation: Option<&Animation<'_>>,
) -> Result<sdf::Data> {
    check_f32_range(groom, false)?;
    let default_group = [CurveGroup {
        name: DEFAULT_PRIM_PATH.to_string(),
        curves: groom.strand_count(),
    }];
    let groups: &[CurveGroup] = if groom.groups.is_empty() {
        &default_group
    } else {
        &groom.groups
    };
    check_primvar_names(groom, names)?;

    // The prim tree: children of every prim in first-use order.
    let mut children: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut curve_prims = std::collections::BTreeSet::new();
    for g in groups {
        let elements = prim_elements(&g.name).ok_or_else(|| {
            GroomError::invalid(
                None,
                None,
                format!(
                    "group name '{}' is not an absolute USD prim path (like /Groom/Hair)",
                    g.name
                ),
            )
        })?;
        if elements.len() > MAX_PRIM_DEPTH {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "group name '{}...' has {} prim path elements; at most {MAX_PRIM_DEPTH} \
                     can be written as .usda (the reader's nesting limit)",
                    g.name.chars().take(40).collect::<String>(),
                    elements.len()
                ),
            ));
        }
        if !curve_prims.insert(g.name.clone()) {
            return Err(GroomError::invalid(
                None,
                None,
                format!("two groups are named '{}'", g.name),
            ));
        }
        let mut parent = String::from("/");
        for e in elements {
            let kids = children.entry(parent.clone()).or_default();
            if !kids.iter().any(|k| k == e) {
                kids.push(e.to_string());
            }
            parent = if parent == "/" {
                format!("/{e}")
            } else {
                format!("{parent}/{e}")
            };
        }
    }
    // The reader walks depth-first; the groups must come out in their own order.
    let mut order = Vec::new();
    fn walk(
        prim: &str,
        children: &BTreeMap<String, Vec<String>>,
        curves: &std::collections::BTreeSet<String>,
        order: &mut Vec<String>,
    ) {
        for c in children.get(prim).into_iter().flatten() {
            let path = if prim == "/" {
                format!("/{c}")
            } else {
                format!("{prim}/{c}")
            };
            if curves.contains(&path) {
                order.push(path.clone());
            }
            walk(&path, children, curves, order);
        }
    }
    walk("/", &children, &curve_prims, &mut order);
    if order.iter().zip(groups).any(|(a, g)| *a != g.name) {
        return Err(GroomError::invalid(
            None,
            None,
            format!(
                "the groups cannot be written as USD prims in their order (prims are read back \
                 depth-first: {})",
                order.join(", ")
            ),
        ));
    }

    let mut data = sdf::Data::new();
    let root = Path::abs_root();
    {
        let spec = data.create_spec(root.clone(), SpecType::PseudoRoot);
        spec.add(
            "upAxis",
            token(if groom.up_axis == UpAxis::Z { "Z" } else { "Y" }),
        );
        spec.add(
            "metersPerUnit",
            Value::Double(meters_per_unit(groom.units_per_meter)),
        );
        if let Some(first) = children.get("/").and_then(|c| c.first()) {
            spec.add("defaultPrim", token(first));
        }
        if let Some(a) = animation {
            let last = a.start + a.frames.len().saturating_sub(1) as f64;
            spec.add("timeCodesPerSecond", Value::Double(a.fps));
            spec.add("framesPerSecond", Value::Double(a.fps));
            spec.add("startTimeCode", Value::Double(a.start));
            spec.add("endTimeCode", Value::Double(last));
        }
    }
    for (prim, kids) in &children {
        let path = sdf::path(prim).map_err(|e| GroomError::invalid(None, None, e.to_string()))?;
        if !data.has_spec(&path) {
            data.create_spec(path.clone(), SpecType::Prim);
        }
        let spec = data
            .spec_mut(&path)
            .ok_or_else(|| GroomError::invalid(None, None, "internal: missing prim spec"))?;
        spec.add(
            "primChildren",
            Value::TokenVec(kids.iter().map(Token::from).collect()),
        );
        for k in kids {
            let child = if prim == "/" {
                format!("/{k}")
            } else {
                format!("{prim}/{k}")
            };
            let child_path =
                sdf::path(&child).map_err(|e| GroomError::invalid(None, None, e.to_string()))?;
            let spec = data.create_spec(child_path, SpecType::Prim);
            spec.add("specifier", Value::Specifier(Specifier::Def));
            spec.add(
                "typeName",
                token(if curve_prims.contains(&child) {
                    "BasisCurves"
                } else {
                    "Xform"
                }),
            );
        }
    }

    let ranges = groom.strand_ranges();
    let mut first_curve = 0;
    for g in groups {
        let curves = first_curve..first_curve + g.curves;
        let vertices = if g.curves == 0 {
            0..0
        } else {
            ranges[curves.start].start..ranges[curves.end - 1].end
        };
        first_curve = curves.end;
        let prim =
            sdf::path(&g.name).map_err(|e| GroomError::invalid(None, None, e.to_string()))?;
        let mut w = PrimWriter {
            data: &mut data,
            prim,
            properties: Vec::new(),
        };
        let v = vertices;
        w.add("type", "token", token("linear"), None)?;
        let counts: Vec<i32> = groom.curve_vertex_counts[curves]
            .iter()
            .map(|&n| i32::try_from(n))
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| GroomError::invalid(None, None, "a strand has more than 2^31 points"))?;
        w.add("curveVertexCounts", "int[]", Value::IntVec(counts), None)?;
        let points = &groom.points[v.clone()];
        w.add("points", "point3f[]", vec3f(points), None)?;
        if let Some(a) = animation {
            let samples: sdf::TimeSampleMap = a
                .frames
                .iter()
                .enumerate()
                .map(|(f, frame)| (a.start + f as f64, vec3f(&frame[v.clone()])))
                .collect();
            let attribute = w.prim.append_property("points").map_err(|e| {
                GroomError::invalid(None, None, format!("bad property name 'points': {e}"))
            })?;
            w.data
                .spec_mut(&attribute)
                .ok_or_else(|| GroomError::invalid(None, None, "internal: missing points spec"))?
                .add("timeSamples", Value::TimeSamples(samples));
        }
        let widths = groom.widths.as_ref().map(|w| &w[v.clone()]);
        if let Some(widths) = widths {
            w.add("widths", "float[]", floats_f32(widths), Some("vertex"))?;
        }
        for (name, values) in &groom.primvars {
            let property = format!("primvars:{name}");
            w.add(
                &property,
                "float[]",
                floats_f32(&values[v.clone()]),
                Some("vertex"),
            )?;
        }
        let defaults = UsdNames::default();
        if let Some(r) = &groom.rest_points {
            let value = Value::Vec3dVec(r[v.clone()].iter().map(|p| gf::Vec3d::from(*p)).collect());
            let property = &names.rest_points;
            let primvar = property.starts_with("primvars:").then_some("vertex");
            w.add(property, "point3d[]", value, primvar)?;
            if *property != defaults.rest_points {
                w.mark(property, "restPoints")?;
            }
        }
        if let Some(p) = &groom.pinned {
            let value = Value::BoolVec(p[v.clone()].to_vec());
            let property = &names.pinned;
            let primvar = property.starts_with("primvars:").then_some("vertex");
            w.add(property, "bool[]", value, primvar)?;
            if *property != defaults.pinned {
                w.mark(property, "pinned")?;
            }
        }
        if !points.is_empty() {
            // An animation's extent bounds every frame (a renderer culls by it).
            let mut bounds = extent(points, widths);
            for frame in animation.iter().flat_map(|a| a.frames) {
                let b = extent(&frame[v.clone()], widths);
                for k in 0..3 {
                    bounds[0][k] = bounds[0][k].min(b[0][k]);
                    bounds[1][k] = bounds[1][k].max(b[1][k]);
                }
            }
            w.add("extent", "float3[]", vec3f(&bounds), None)?;
        }
        w.finish()?;
    }
    Ok(data)
}

/// Bounding box of the points grown by half the largest width (USD `extent`).
fn extent(points: &[[f64; 3]], widths: Option<&[f64]>) -> [[f64; 3]; 2] {
    let pad = widths.map_or(0.0, |w| w.iter().fold(0.0_f64, |m, &x| m.max(x)) / 2.0);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    [lo.map(|x| x - pad), hi.map(|x| x + pad)]
}

/// Rewrite `original`, the `.usda` text `groom` was read from, with the groom's data, keeping
/// everything else of the file: other prims (meshes, classes, inactive prims), other attributes
/// and primvars (colours, `st`, normals, custom data), metadata. This is the way to write a
/// preload result next to the untouched groom of a production file.
///
/// The groom must have the same curves as the file (same prims in the same order, same
/// `curveVertexCounts`): a groom whose strands were dropped or added is refused (write a new
/// file with [`write_string`] instead). Attributes whose values are unchanged (at the file's
/// f32 precision) are left exactly as authored; changed ones are re-authored per vertex:
/// `points` keeps its other metadata (and must not be time-sampled), `widths` (or
/// `primvars:widths` when the file uses it), float primvars, `primvars:preload:restPoints`
/// (point3d[]) and `primvars:preload:pinned` (bool[]) get vertex interpolation and lose any
/// indices, element size and time samples. Primvars, rest points and pinned flags the groom no
/// longer has are removed. `upAxis` and `metersPerUnit` are set when they changed. The text is
/// re-emitted by `openusd`'s writer, so comments and formatting of the original are not kept.
pub fn update_string(original: &str, groom: &Groom) -> Result<String> {
    check_writable(groom)?;
    check_f32_range(groom, false)?;
    let (before, _) = decode(original)?;
    let before_groups = groups_or_default(&before);
    let groups = groups_or_default(groom);
    if before_groups != groups || before.curve_vertex_counts != groom.curve_vertex_counts {
        return Err(GroomError::invalid(
            None,
            None,
            format!(
                "the groom's curves ({} strands in {} prims) no longer match the file's ({} \
                 strands in {} prims): it can only be written as a new file",
                groom.strand_count(),
                groups.len(),
                before.strand_count(),
                before_groups.len()
            ),
        ));
    }
    check_primvar_names(groom, &UsdNames::default())?;
    // `decode` above has checked the nesting of `original`.
    let mut data = sdf::Data::from_specs(
        openusd::usda::parser::Parser::new(original)
            .parse()
            .map_err(|e| malformed(format!("USD text parse error: {e:#}")))?,
    );
    let root = Path::abs_root();
    if groom.up_axis != before.up_axis {
        let up = if groom.up_axis == UpAxis::Z { "Z" } else { "Y" };
        set_field(&mut data, &root, "upAxis", token(up))?;
    }
    if groom.units_per_meter != before.units_per_meter {
        let m = Value::Double(meters_per_unit(groom.units_per_meter));
        set_field(&mut data, &root, "metersPerUnit", m)?;
    }
    let ranges = groom.strand_ranges();
    let f32_of = |v: &[f64]| v.iter().map(|&x| f64::from(x as f32)).collect::<Vec<_>>();
    let mut first_curve = 0;
    for g in &groups {
        let curves = first_curve..first_curve + g.curves;
        first_curve = curves.end;
        let v = if g.curves == 0 {
            0..0
        } else {
            ranges[curves.start].start..ranges[curves.end - 1].end
        };
        let prim =
            sdf::path(&g.name).map_err(|e| GroomError::invalid(None, None, e.to_string()))?;
        let mut edit = PrimEditor::new(&mut data, prim)?;

        let points = &groom.points[v.clone()];
        let rounded: Vec<[f64; 3]> = points
            .iter()
            .map(|p| p.map(|x| f64::from(x as f32)))
            .collect();
        if rounded != before.points[v.clone()] {
            edit.set_points(points)?;
        }

        let widths_property = if edit.has("primvars:widths") {
            "primvars:widths"
        } else {
            "widths"
        };
        match (&groom.widths, &before.widths) {
            (Some(w), Some(b)) if f32_of(&w[v.clone()]) == b[v.clone()] => {}
            (Some(w), _) => edit.author(widths_property, "float[]", floats_f32(&w[v.clone()]))?,
            (None, Some(_)) => edit.remove(widths_property),
            (None, None) => {}
        }
        for (name, values) in &groom.primvars {
            let unchanged = before
                .primvars
                .get(name)
                .is_some_and(|b| f32_of(&values[v.clone()]) == b[v.clone()]);
            if !unchanged {
                let property = format!("primvars:{name}");
                edit.author(&property, "float[]", floats_f32(&values[v.clone()]))?;
            }
        }
        for name in before.primvars.keys() {
            if !groom.primvars.contains_key(name) {
                edit.remove(&format!("primvars:{name}"));
            }
        }
        let rest_property = format!("primvars:{REST_POINTS_PRIMVAR}");
        match (&groom.rest_points, &before.rest_points) {
            (Some(r), Some(b)) if r[v.clone()] == b[v.clone()] => {}
            (Some(r), _) => {
                let value =
                    Value::Vec3dVec(r[v.clone()].iter().map(|p| gf::Vec3d::from(*p)).collect());
                edit.author(&rest_property, "point3d[]", value)?;
            }
            (None, _) => edit.remove(&rest_property),
        }
        let pinned_property = format!("primvars:{PINNED_PRIMVAR}");
        match (&groom.pinned, &before.pinned) {
            (Some(p), Some(b)) if p[v.clone()] == b[v.clone()] => {}
            (Some(p), _) => edit.author(
                &pinned_property,
                "bool[]",
                Value::BoolVec(p[v.clone()].to_vec()),
            )?,
            (None, _) => edit.remove(&pinned_property),
        }
        edit.finish()?;
    }
    openusd::usda::TextWriter::write_to_string(&data)
        .map_err(|e| GroomError::invalid(None, None, format!("USD text writer failed: {e:#}")))
}

/// [`update_string`] on files: read `source`, write `out` atomically (it may be `source`).
/// Errors name `source` (reading, and a groom that does not match it) or `out` (writing).
pub fn update_file(source: &std::path::Path, groom: &Groom, out: &std::path::Path) -> Result<()> {
    let text = std::fs::read_to_string(source).map_err(|e| GroomError::Io {
        path: source.to_path_buf(),
        source: e,
    })?;
    let updated = update_string(&text, groom).map_err(|e| e.in_file(source))?;
    crate::io::write_atomically(out, updated.as_bytes())
}

fn groups_or_default(groom: &Groom) -> Vec<CurveGroup> {
    if groom.groups.is_empty() {
        vec![CurveGroup {
            name: DEFAULT_PRIM_PATH.to_string(),
            curves: groom.strand_count(),
        }]
    } else {
        groom.groups.clone()
    }
}

fn set_field(data: &mut sdf::Data, path: &Path, name: &str, value: Value) -> Result<()> {
    data.spec_mut(path)
        .ok_or_else(|| GroomError::invalid(None, None, format!("internal: no spec at {path}")))?
        .add(name, value);
    Ok(())
}

/// Edits the attributes of one existing prim in place, keeping `propertyChildren` in step.
struct PrimEditor<'a> {
    data: &'a mut sdf::Data,
    prim: Path,
    properties: Vec<Token>,
}

impl<'a> PrimEditor<'a> {
    fn new(data: &'a mut sdf::Data, prim: Path) -> Result<Self> {
        let properties = match field(data, &prim, "propertyChildren") {
            Some(Value::TokenVec(t)) => t,
            _ => Vec::new(),
        };
        Ok(PrimEditor {
            data,
            prim,
            properties,
        })
    }

    fn has(&self, name: &str) -> bool {
        self.properties.iter().any(|p| p.as_str() == name)
    }

    fn path(&self, name: &str) -> Result<Path> {
        self.prim.append_property(name).map_err(|e| {
            GroomError::invalid(None, None, format!("bad property name '{name}': {e}"))
        })
    }

    fn set_points(&mut self, points: &[[f64; 3]]) -> Result<()> {
        let path = self.path("points")?;
        if self.data.has_field(&path, "timeSamples") {
            return Err(invalid_at(
                self.prim.as_str(),
                "points are time-sampled and changed: cannot update them in place",
            ));
        }
        let value = match field(self.data, &path, "typeName") {
            Some(Value::Token(t)) if t.as_str().ends_with("3d[]") => {
                Value::Vec3dVec(points.iter().map(|p| gf::Vec3d::from(*p)).collect())
            }
            _ => vec3f(points),
        };
        match self.data.spec_mut(&path) {
            Some(spec) => spec.add("default", value),
            None => return self.author("points", "point3f[]", value),
        }
        Ok(())
    }

    /// Create or re-author an attribute as a per-vertex value.
    fn author(&mut self, name: &str, type_name: &str, value: Value) -> Result<()> {
        let path = self.path(name)?;
        let spec = match self.data.spec_mut(&path) {
            Some(spec) => spec,
            None => self.data.create_spec(path, SpecType::Attribute),
        };
        for stale in ["timeSamples", "elementSize", "spline"] {
            spec.remove(stale);
        }
        spec.add("typeName", token(type_name));
        spec.add("default", value);
        spec.add("interpolation", token("vertex"));
        if !self.has(name) {
            self.properties.push(Token::from(name));
        }
        // Indices of an indexed primvar no longer apply to per-vertex values.
        self.remove(&format!("{name}:indices"));
        Ok(())
    }

    fn remove(&mut self, name: &str) {
        if let Ok(path) = self.path(name) {
            self.data.erase_spec(&path);
        }
        self.properties.retain(|p| p.as_str() != name);
    }

    fn finish(self) -> Result<()> {
        set_field(
            self.data,
            &self.prim,
            "propertyChildren",
            Value::TokenVec(self.properties),
        )
    }
}

//! The `preload-groom` JSON schema (`.json`): read and write, full f64 precision.
//!
//! For scripting and tests: a Python script can read and check a groom with `json.load`.
//!
//! ```json
//! {
//!   "format": "preload-groom",
//!   "version": 1,
//!   "up_axis": "Y",
//!   "units_per_meter": 1.0,
//!   "curve_vertex_counts": [3, 3],
//!   "points": [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0],
//!              [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 2.0, 0.0]],
//!   "widths": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
//!   "primvars": {"map": [0.0, 0.5, 1.0, 0.0, 0.5, 1.0]},
//!   "rest_points": [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0],
//!                   [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 2.0, 0.0]],
//!   "pinned": [true, false, false, true, false, false],
//!   "groups": [{"name": "/Groom/Left", "curves": 1}, {"name": "/Groom/Right", "curves": 1}]
//! }
//! ```
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `format` | string, required | always `"preload-groom"` |
//! | `version` | integer, required | schema version, `1`; other versions are rejected |
//! | `up_axis` | `"Y"` or `"Z"`, default `"Y"` | the up axis (gravity is -up) |
//! | `units_per_meter` | number, default `1.0` | length units per metre (centimetres: 100) |
//! | `curve_vertex_counts` | integer array, required | vertices per strand, in order |
//! | `points` | array of `[x, y, z]`, required | all vertices, strand after strand, root first |
//! | `widths` | number array, optional | per-vertex width (diameter), groom units |
//! | `primvars` | object of number arrays, optional | named per-vertex floats (artist maps) |
//! | `rest_points` | array of `[x, y, z]`, optional | per-vertex rest positions (preload result) |
//! | `pinned` | boolean array, optional | per-vertex pinned flags |
//! | `groups` | array of `{"name", "curves"}`, optional | runs of consecutive curves (USD prims) |
//! | `frames` | array of arrays of `[x, y, z]`, optional | an animation (`preload simulate`): per frame all vertices as in `points`; the reader accepts and ignores it ([`write_string_with_frames`]) |
//!
//! Optional keys are left out when empty. Unknown keys are rejected (a misspelt key would
//! otherwise be silently ignored). Numbers are written as the shortest decimal that reads back
//! as the same f64 and read exactly, so JSON round trips are bit-exact. JSON has no NaN or
//! infinity: such values cannot be written (the groom would not validate) and are a syntax
//! error on reading.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::binary::malformed;
use crate::error::{GroomError, Result};
use crate::io::{Format, ReadOptions, check_writable, finish_read};
use crate::model::{CurveGroup, Groom, UpAxis};

/// The value of the `format` key.
pub const FORMAT_NAME: &str = "preload-groom";
/// The schema version this crate reads and writes.
pub const VERSION: u64 = 1;

/// Read a groom from JSON text with the default [`ReadOptions`] (parse and validate).
pub fn read_str(text: &str) -> Result<Groom> {
    finish_read(decode(text)?, Format::Json, &ReadOptions::default()).map(|(g, _)| g)
}

/// Encode a groom as JSON (validates first).
pub fn write_string(groom: &Groom) -> Result<String> {
    check_writable(groom)?;
    Ok(encode(groom))
}

/// Encode a groom as JSON with an animation: `"frames"` holds, per frame, every vertex
/// position (groom units, the layout of `points`). Validates the groom first; every frame must
/// have one finite position per point.
pub fn write_string_with_frames(groom: &Groom, frames: &[Vec<[f64; 3]>]) -> Result<String> {
    check_writable(groom)?;
    crate::validate::check_frames(groom, frames)?;
    let mut out = encode(groom);
    // `encode` ends with "\n}\n": the frames go before the closing brace.
    out.truncate(out.len() - 3);
    out.push_str(",\n  \"frames\": [");
    for (f, frame) in frames.iter().enumerate() {
        out.push_str(if f > 0 { ",\n  " } else { "\n  " });
        points(&mut out, frame);
    }
    out.push_str("\n  ]\n}\n");
    Ok(out)
}

#[derive(serde::Deserialize)]
struct Probe {
    format: Option<serde_json::Value>,
    version: Option<serde_json::Value>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonGroom {
    #[allow(dead_code)] // checked by the probe
    format: String,
    #[allow(dead_code)] // checked by the probe
    version: u64,
    #[serde(default)]
    up_axis: UpAxis,
    #[serde(default = "one")]
    units_per_meter: f64,
    curve_vertex_counts: Vec<usize>,
    points: Vec<[f64; 3]>,
    #[serde(default)]
    widths: Option<Vec<f64>>,
    #[serde(default)]
    primvars: BTreeMap<String, Vec<f64>>,
    #[serde(default)]
    rest_points: Option<Vec<[f64; 3]>>,
    #[serde(default)]
    pinned: Option<Vec<bool>>,
    #[serde(default)]
    groups: Vec<JsonGroup>,
    /// An animation's frames (written by [`write_string_with_frames`]): not part of the groom.
    #[serde(default)]
    #[allow(dead_code)] // accepted, not read
    frames: Option<serde::de::IgnoredAny>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonGroup {
    name: String,
    curves: usize,
}

fn one() -> f64 {
    1.0
}

fn syntax(e: serde_json::Error) -> GroomError {
    if e.line() == 0 {
        malformed(format!("invalid JSON: {e}"))
    } else {
        // serde_json's message already ends with "at line L column C".
        malformed(format!("invalid preload-groom JSON: {e}"))
    }
}

/// Parse without validation (the read pipeline validates).
pub(crate) fn decode(text: &str) -> Result<Groom> {
    // A byte-order mark, as some Windows editors write: JSON text without it.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(malformed("empty file: no JSON document"));
    }
    let probe: Probe = serde_json::from_str(text).map_err(syntax)?;
    match probe.format {
        Some(serde_json::Value::String(f)) if f == FORMAT_NAME => {}
        Some(serde_json::Value::String(f)) if f == "preload-shard" => {
            return Err(malformed(
                "a shard of a farm job (`run --strands` or `verify --strands`), not a groom: \
                 join the shards with `preload merge PARTS -o OUT` first",
            ));
        }
        Some(other) => {
            return Err(malformed(format!(
                "unknown format {other} (expected \"format\": \"{FORMAT_NAME}\")"
            )));
        }
        None => {
            return Err(malformed(format!(
                "no \"format\" key: not a {FORMAT_NAME} JSON file"
            )));
        }
    }
    match probe.version {
        Some(serde_json::Value::Number(v)) if v.as_u64() == Some(VERSION) => {}
        Some(other) => {
            return Err(malformed(format!(
                "unsupported {FORMAT_NAME} version {other} (this reader reads version {VERSION})"
            )));
        }
        None => return Err(malformed("no \"version\" key")),
    }
    let j: JsonGroom = serde_json::from_str(text).map_err(syntax)?;
    let mut groom = Groom::from_curves(j.curve_vertex_counts, j.points);
    groom.widths = j.widths;
    groom.primvars = j.primvars;
    groom.rest_points = j.rest_points;
    groom.pinned = j.pinned;
    groom.up_axis = j.up_axis;
    groom.units_per_meter = j.units_per_meter;
    groom.groups = j
        .groups
        .into_iter()
        .map(|g| CurveGroup {
            name: g.name,
            curves: g.curves,
        })
        .collect();
    Ok(groom)
}

fn number(out: &mut String, x: f64) {
    // serde_json formats with ryu: the shortest representation that round-trips.
    out.push_str(&serde_json::to_string(&x).unwrap_or_else(|_| "null".into()));
}

fn string(out: &mut String, s: &str) {
    out.push_str(&serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into()));
}

fn numbers(out: &mut String, values: &[f64]) {
    out.push('[');
    for (i, &x) in values.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        number(out, x);
    }
    out.push(']');
}

fn points(out: &mut String, pts: &[[f64; 3]]) {
    out.push_str("[\n");
    for (i, p) in pts.iter().enumerate() {
        out.push_str("    ");
        numbers(out, p);
        out.push_str(if i + 1 < pts.len() { ",\n" } else { "\n" });
    }
    out.push_str("  ]");
}

/// Encode an already validated groom (finite values only).
pub(crate) fn encode(groom: &Groom) -> String {
    let mut out = String::with_capacity(groom.points.len() * 64);
    let _ = write!(
        out,
        "{{\n  \"format\": \"{FORMAT_NAME}\",\n  \"version\": {VERSION},\n  \"up_axis\": \"{:?}\",\n  \"units_per_meter\": ",
        groom.up_axis
    );
    number(&mut out, groom.units_per_meter);
    out.push_str(",\n  \"curve_vertex_counts\": [");
    for (i, n) in groom.curve_vertex_counts.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let _ = write!(out, "{n}");
    }
    out.push_str("],\n  \"points\": ");
    points(&mut out, &groom.points);
    if let Some(w) = &groom.widths {
        out.push_str(",\n  \"widths\": ");
        numbers(&mut out, w);
    }
    if !groom.primvars.is_empty() {
        out.push_str(",\n  \"primvars\": {");
        for (i, (name, values)) in groom.primvars.iter().enumerate() {
            out.push_str(if i > 0 { ",\n    " } else { "\n    " });
            string(&mut out, name);
            out.push_str(": ");
            numbers(&mut out, values);
        }
        out.push_str("\n  }");
    }
    if let Some(r) = &groom.rest_points {
        out.push_str(",\n  \"rest_points\": ");
        points(&mut out, r);
    }
    if let Some(p) = &groom.pinned {
        out.push_str(",\n  \"pinned\": [");
        for (i, b) in p.iter().enumerate() {
            out.push_str(if i > 0 { ", " } else { "" });
            out.push_str(if *b { "true" } else { "false" });
        }
        out.push(']');
    }
    if !groom.groups.is_empty() {
        out.push_str(",\n  \"groups\": [");
        for (i, g) in groom.groups.iter().enumerate() {
            out.push_str(if i > 0 { ",\n    " } else { "\n    " });
            out.push_str("{\"name\": ");
            string(&mut out, &g.name);
            let _ = write!(out, ", \"curves\": {}}}", g.curves);
        }
        out.push_str("\n  ]");
    }
    out.push_str("\n}\n");
    out
}

//! Alembic (`.abc`, Ogawa) curves: a reader of our own, from the Ogawa container
//! specification ([`ogawa`]) and the AbcCoreOgawa / AbcGeom layouts below. No maintained Rust
//! crate reads Alembic; this one reads what a groom needs and nothing else. Read only: USD is
//! the write path.
//!
//! # What is read
//! Every `ICurves` object (object metadata `schema=AbcGeom_Curve_v2`) in the hierarchy,
//! depth-first in file order, becomes one [`CurveGroup`] named by its full object path (each
//! element made a valid USD identifier: other characters become `_`), so several curve objects
//! are one groom and a USD export keeps them apart. From its `.geom` compound, first sample
//! (the earliest; animated files give their first frame):
//! - `P` (float32 × 3) → points, transformed to world space by the `IXform` ancestors
//!   (`schema=AbcGeom_Xform_v3`; `.xform/.ops`, `.vals`, `.inherits`: scale, translate, rotate
//!   about an axis, matrix and rotateX/Y/Z ops composed as Alembic's `XformSample::getMatrix`
//!   does, an ancestor chain stopping at an Xform that does not inherit);
//! - `nVertices` (int32) → curve vertex counts, which must sum to the points;
//! - `curveBasisAndType` (uint8 × 4: type, wrap, basis, step) must be linear (type 1) and
//!   non-periodic: cubic and variable-order curves are refused with an error that says so;
//! - `width` (float32, plain, or indexed: a compound of `.vals` and `.indices`) → widths;
//! - every float (float16/32/64, one value per element) parameter of `.arbGeomParams`, plain or
//!   indexed → the primvar of its name (so Unreal's `groom_*` float attributes come through;
//!   integer, string and vector attributes such as `groom_group_id` or `groom_root_uv` are not
//!   read).
//!
//! Widths and primvars are expanded per vertex by their `geoScope` metadata (`con` one value,
//! `uni` one per curve, `var`/`vtx`/`fvr` one per vertex); without it the length decides, as
//! for USD. Widths are not scaled by the transforms (Alembic's own convention). Every curve
//! object must carry the same optional data (all or none of widths, each primvar), as USD prims
//! must. Alembic has no units and no up axis: the groom is Y up, 1 unit per metre, like the
//! other unitless formats (the CLI's unit settings apply).
//!
//! # The AbcCoreOgawa layout relied on
//! (`lib/Alembic/AbcCoreOgawa/ArImpl.cpp`, `OrData.cpp`, `CprData.cpp`, `ReadUtil.cpp`,
//! `AprImpl.cpp`, `SprImpl.cpp`.)
//! - Root group: child 0 data (archive version, i32), 1 data (library version), 2 group (the
//!   top object), 3 data (archive metadata), 4 data (time samplings), 5 data (indexed metadata:
//!   a run of `u8 size, text`; index 0 is the empty metadata).
//! - Object group: child 0 the group of its properties (a compound), children `1..n-1` its
//!   child objects, child `n-1` data: the child objects' headers followed by 32 bytes of hashes.
//!   A header is `u32 name size, name, u8 metadata index` and, for index 255, `u32 size,
//!   metadata text`.
//! - Compound property group: children `0..n-1` the properties, child `n-1` data: their
//!   headers. A property header is a packed u32 (bits 0–1 kind: 0 compound, 1 scalar, 2 array;
//!   2–3 the byte size (1, 2, 4) of the integers that follow; 4–7 the POD type; 8 has a time
//!   sampling index; 9 has first/last changed indices; 12–19 extent; 20–27 metadata index),
//!   then, for scalars and arrays, the sample count, the optional first/last changed indices
//!   and time sampling index, then the name size and name, and for metadata index 255 the
//!   metadata size and text. Metadata text is `key=value` pairs separated by `;`.
//! - Scalar property group: child `i` the data of stored sample `i`; array property group:
//!   children `2i` (data) and `2i + 1` (dimensions: u64 per rank; empty means one rank of
//!   `(data size − 16) / element size`). Sample data starts with a 16-byte key (a digest),
//!   then the values, little-endian.
//!
//! # Hostile files
//! Every offset, size and count is checked against the file (see [`ogawa`]); the object and
//! property trees are walked with a depth limit ([`MAX_DEPTH`]) and the container's read
//! budget, so truncated files, sizes past the end, looping group offsets and absurd counts are
//! errors, never a panic, a hang or an allocation beyond the size of the file.

mod ogawa;

use std::collections::BTreeMap;

use crate::binary::malformed;
use crate::error::{GroomError, Result};
use crate::model::{CurveGroup, Groom};
use crate::scope::Scope;
use ogawa::{Archive, Child, Group};

/// The deepest nesting of objects or compound properties read.
pub const MAX_DEPTH: usize = 256;

fn bad(message: impl std::fmt::Display) -> GroomError {
    malformed(format!("Alembic: {message}"))
}

/// Alembic's plain old data types (`Alembic::Util::PlainOldDataType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pod {
    Bool,
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F16,
    F32,
    F64,
    String,
    Wstring,
}

impl Pod {
    fn from_code(code: u32) -> Option<Pod> {
        use Pod::*;
        Some(match code {
            0 => Bool,
            1 => U8,
            2 => I8,
            3 => U16,
            4 => I16,
            5 => U32,
            6 => I32,
            7 => U64,
            8 => I64,
            9 => F16,
            10 => F32,
            11 => F64,
            12 => String,
            13 => Wstring,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        use Pod::*;
        match self {
            Bool | U8 | I8 | String => 1,
            U16 | I16 | F16 => 2,
            U32 | I32 | F32 | Wstring => 4,
            U64 | I64 | F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Pod::F16 | Pod::F32 | Pod::F64)
    }
}

/// What a property is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Compound,
    Scalar,
    Array,
}

/// A property header and where its group is.
#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: Kind,
    pod: Pod,
    extent: usize,
    samples: u32,
    metadata: String,
    /// The property's group (its samples, or a compound's children).
    group: u64,
}

impl Property {
    fn meta(&self, key: &str) -> Option<&str> {
        meta_value(&self.metadata, key)
    }
}

fn meta_value<'m>(metadata: &'m str, key: &str) -> Option<&'m str> {
    metadata
        .split(';')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == key)
        .map(|(_, v)| v)
}

/// A little-endian reader over a header buffer.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| bad(format!("{} truncated", self.what)))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    fn u32(&mut self) -> Result<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A u32 stored in 1, 2 or 4 bytes (`hint` 0, 1, 2).
    fn hinted(&mut self, hint: u32) -> Result<u32> {
        match hint {
            0 => Ok(u32::from(self.u8()?)),
            1 => {
                let b = self.take(2)?;
                Ok(u32::from(u16::from_le_bytes([b[0], b[1]])))
            }
            2 => self.u32(),
            _ => Err(bad(format!("{}: invalid size hint {hint}", self.what))),
        }
    }

    fn text(&mut self, n: usize) -> Result<String> {
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
}

/// The reader's state: the container and the indexed metadata.
struct Reader<'a> {
    archive: Archive<'a>,
    metadata: Vec<String>,
}

/// An object: its name, metadata, property compound and child object groups.
struct Object {
    path: String,
    metadata: String,
    properties: Vec<Property>,
    children: Vec<(String, String, u64)>,
}

impl<'a> Reader<'a> {
    fn indexed_metadata(&self, index: u8, what: &str) -> Result<String> {
        self.metadata
            .get(index as usize)
            .cloned()
            .ok_or_else(|| bad(format!("{what}: metadata index {index} out of range")))
    }

    /// The properties of the compound property group at `offset`.
    fn compound(&self, offset: u64) -> Result<Vec<Property>> {
        let group = self.archive.group(offset)?;
        let Some((&last, properties)) = group.children.split_last() else {
            return Ok(Vec::new());
        };
        let Child::Data(headers) = last else {
            return Err(bad(format!(
                "the compound property at offset {offset} has no header data"
            )));
        };
        let bytes = self.archive.data(headers)?;
        let mut c = Cursor {
            bytes,
            pos: 0,
            what: "a property header",
        };
        let mut out = Vec::new();
        while c.pos < bytes.len() {
            let info = c.u32()?;
            let kind = match info & 3 {
                0 => Kind::Compound,
                1 => Kind::Scalar,
                _ => Kind::Array,
            };
            let hint = (info >> 2) & 3;
            let (mut pod, mut extent, mut samples) = (Pod::U8, 0usize, 0u32);
            if kind != Kind::Compound {
                pod = Pod::from_code((info >> 4) & 0xf)
                    .ok_or_else(|| bad(format!("invalid POD type {}", (info >> 4) & 0xf)))?;
                extent = ((info >> 12) & 0xff) as usize;
                samples = c.hinted(hint)?;
                if info & 0x200 != 0 {
                    c.hinted(hint)?;
                    c.hinted(hint)?;
                }
                if info & 0x100 != 0 {
                    c.hinted(hint)?;
                }
            }
            let name_size = c.hinted(hint)? as usize;
            if name_size == 0 {
                return Err(bad("a property with an empty name"));
            }
            let name = c.text(name_size)?;
            let index = ((info >> 20) & 0xff) as u8;
            let metadata = if index == 0xff {
                let size = c.hinted(hint)? as usize;
                c.text(size)?
            } else {
                self.indexed_metadata(index, &name)?
            };
            let group = match properties.get(out.len()) {
                Some(Child::Group(g)) => *g,
                _ => {
                    return Err(bad(format!(
                        "property '{name}' has no group of its own in the compound at offset \
                         {offset}"
                    )));
                }
            };
            out.push(Property {
                name,
                kind,
                pod,
                extent,
                samples,
                metadata,
                group,
            });
        }
        Ok(out)
    }

    /// The object whose group is at `offset`, named `path` with `metadata`.
    fn object(&self, offset: u64, path: String, metadata: String) -> Result<Object> {
        let group = self.archive.group(offset)?;
        let n = group.children.len();
        let properties = match group.children.first() {
            Some(Child::Group(p)) if n > 0 => self.compound(*p)?,
            _ => Vec::new(),
        };
        let mut children = Vec::new();
        if n >= 2
            && let Child::Data(headers) = group.children[n - 1]
        {
            let bytes = self.archive.data(headers)?;
            let bytes = &bytes[..bytes.len().saturating_sub(32)];
            let mut c = Cursor {
                bytes,
                pos: 0,
                what: "an object header",
            };
            while c.pos < bytes.len() {
                let size = c.u32()? as usize;
                if size == 0 {
                    return Err(bad(format!("an object under {path} has an empty name")));
                }
                let name = c.text(size)?;
                let index = c.u8()?;
                let metadata = if index == 0xff {
                    let size = c.u32()? as usize;
                    c.text(size)?
                } else {
                    self.indexed_metadata(index, &name)?
                };
                let child = group.group_child(children.len() + 1, &format!("object {name}"))?;
                if children.len() + 2 > n {
                    return Err(bad(format!("object {name} under {path} has no group")));
                }
                let full = if path == "/" {
                    format!("/{name}")
                } else {
                    format!("{path}/{name}")
                };
                children.push((full, metadata, child));
            }
        }
        Ok(Object {
            path,
            metadata,
            properties,
            children,
        })
    }

    /// The first stored sample of a scalar or array property: its values' bytes (after the
    /// 16-byte key) and, for arrays, the number of elements.
    fn first_sample(&self, p: &Property) -> Result<(&'a [u8], usize)> {
        if p.samples == 0 {
            return Ok((&[], 0));
        }
        let group: Group = self.archive.group(p.group)?;
        let data = self
            .archive
            .data(group.data_child(0, &format!("property {}", p.name))?)?;
        let values = if data.len() >= 16 { &data[16..] } else { &[] };
        let element = p.pod.size() * p.extent.max(1);
        let count = match p.kind {
            Kind::Array => {
                let dims = self
                    .archive
                    .data(group.data_child(1, &format!("property {}", p.name))?)?;
                if dims.is_empty() {
                    values.len() / element
                } else {
                    let mut n: u64 = 1;
                    for d in dims.chunks_exact(8) {
                        let d = u64::from_le_bytes(d.try_into().expect("8 bytes"));
                        n = n.saturating_mul(d);
                    }
                    n as usize
                }
            }
            _ => 1,
        };
        let needed = count.checked_mul(element).filter(|&b| b <= values.len());
        if needed.is_none() {
            return Err(bad(format!(
                "property {} claims {count} elements of {element} bytes but holds {} bytes",
                p.name,
                values.len()
            )));
        }
        Ok((&values[..count * element], count))
    }

    /// The first sample of a property as f64 values (`extent` per element).
    fn floats(&self, p: &Property) -> Result<Vec<f64>> {
        let (bytes, _) = self.first_sample(p)?;
        Ok(match p.pod {
            Pod::F32 => bytes
                .chunks_exact(4)
                .map(|b| f64::from(f32::from_le_bytes(b.try_into().expect("4 bytes"))))
                .collect(),
            Pod::F64 => bytes
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect(),
            Pod::F16 => bytes
                .chunks_exact(2)
                .map(|b| f64::from(half_to_f32(u16::from_le_bytes([b[0], b[1]]))))
                .collect(),
            other => {
                return Err(bad(format!(
                    "property {} holds {other:?}, not floats",
                    p.name
                )));
            }
        })
    }

    /// The first sample of an integer property as i64 values.
    fn ints(&self, p: &Property) -> Result<Vec<i64>> {
        let (bytes, _) = self.first_sample(p)?;
        Ok(match p.pod {
            Pod::I32 => bytes
                .chunks_exact(4)
                .map(|b| i64::from(i32::from_le_bytes(b.try_into().expect("4 bytes"))))
                .collect(),
            Pod::U32 => bytes
                .chunks_exact(4)
                .map(|b| i64::from(u32::from_le_bytes(b.try_into().expect("4 bytes"))))
                .collect(),
            Pod::U8 | Pod::Bool => bytes.iter().map(|&b| i64::from(b)).collect(),
            other => {
                return Err(bad(format!(
                    "property {} holds {other:?}, not integers",
                    p.name
                )));
            }
        })
    }
}

/// IEEE half to f32.
fn half_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f32::from(h & 0x3ff);
    sign * match exp {
        0 => frac * 2f32.powi(-24),
        31 if frac == 0.0 => f32::INFINITY,
        31 => f32::NAN,
        e => (1.0 + frac / 1024.0) * 2f32.powi(e - 15),
    }
}

/// A row-vector 4×4 matrix (Imath's convention: `p' = p M`).
type M44 = [[f64; 4]; 4];

const IDENTITY: M44 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

fn mul(a: &M44, b: &M44) -> M44 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Imath's `setAxisAngle` (row-vector rotation by `degrees` about `axis`).
fn axis_angle(axis: [f64; 3], degrees: f64) -> Result<M44> {
    let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if !(len > 0.0 && len.is_finite()) {
        return Err(bad("a rotate op has a zero or non-finite axis"));
    }
    let [x, y, z] = axis.map(|a| a / len);
    let (s, c) = degrees.to_radians().sin_cos();
    let t = 1.0 - c;
    Ok([
        [x * x * t + c, x * y * t + z * s, x * z * t - y * s, 0.0],
        [x * y * t - z * s, y * y * t + c, y * z * t + x * s, 0.0],
        [x * z * t + y * s, y * z * t - x * s, z * z * t + c, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])
}

/// An Xform object's local matrix and whether it inherits its parent's.
fn xform(reader: &Reader<'_>, object: &Object) -> Result<(M44, bool)> {
    let Some(x) = object.properties.iter().find(|p| p.name == ".xform") else {
        return Ok((IDENTITY, true));
    };
    if x.kind != Kind::Compound {
        return Err(bad(format!("{}: .xform is not a compound", object.path)));
    }
    let props = reader.compound(x.group)?;
    let find = |name: &str| props.iter().find(|p| p.name == name);
    let inherits = match find(".inherits") {
        Some(p) => reader.ints(p)?.first().is_none_or(|&v| v != 0),
        None => true,
    };
    let ops = match find(".ops") {
        Some(p) => reader.ints(p)?,
        None => return Ok((IDENTITY, inherits)),
    };
    let vals = match find(".vals") {
        Some(p) => reader.floats(p)?,
        None => Vec::new(),
    };
    let mut at = 0usize;
    let mut matrix = IDENTITY;
    for op in ops {
        let code = (op as u8) >> 4;
        let n = match code {
            0 | 1 => 3,
            2 => 4,
            3 => 16,
            4..=6 => 1,
            _ => return Err(bad(format!("{}: unknown xform op {code}", object.path))),
        };
        let v = vals.get(at..at + n).ok_or_else(|| {
            bad(format!(
                "{}: the xform ops need more than the {} values given",
                object.path,
                vals.len()
            ))
        })?;
        at += n;
        let mut m = IDENTITY;
        match code {
            0 => {
                for k in 0..3 {
                    m[k][k] = v[k];
                }
            }
            1 => m[3][..3].copy_from_slice(&v[..3]),
            2 => m = axis_angle([v[0], v[1], v[2]], v[3])?,
            3 => {
                for j in 0..4 {
                    m[j].copy_from_slice(&v[4 * j..4 * j + 4]);
                }
            }
            4 => m = axis_angle([1.0, 0.0, 0.0], v[0])?,
            5 => m = axis_angle([0.0, 1.0, 0.0], v[0])?,
            _ => m = axis_angle([0.0, 0.0, 1.0], v[0])?,
        }
        matrix = mul(&m, &matrix);
    }
    Ok((matrix, inherits))
}

fn transform(p: [f64; 3], m: &M44) -> [f64; 3] {
    let mut out = [0.0; 4];
    for (k, o) in out.iter_mut().enumerate() {
        *o = p[0] * m[0][k] + p[1] * m[1][k] + p[2] * m[2][k] + m[3][k];
    }
    if out[3] != 1.0 && out[3] != 0.0 {
        [out[0] / out[3], out[1] / out[3], out[2] / out[3]]
    } else {
        [out[0], out[1], out[2]]
    }
}

/// One curves object's data, optional arrays per vertex.
struct Part {
    name: String,
    counts: Vec<usize>,
    points: Vec<[f64; 3]>,
    widths: Option<Vec<f64>>,
    primvars: BTreeMap<String, Vec<f64>>,
}

/// A geometry parameter's values and scope: a plain array property or an indexed compound
/// (`.vals`, `.indices`). `None`: not a scalar float parameter.
fn float_param(reader: &Reader<'_>, p: &Property) -> Result<Option<(Vec<f64>, Option<String>)>> {
    let scope = p.meta("geoScope").map(str::to_string);
    match p.kind {
        Kind::Array if p.pod.is_float() && p.extent <= 1 => Ok(Some((reader.floats(p)?, scope))),
        Kind::Compound => {
            let props = reader.compound(p.group)?;
            let Some(vals) = props.iter().find(|q| q.name == ".vals") else {
                return Ok(None);
            };
            if !(vals.kind == Kind::Array && vals.pod.is_float() && vals.extent <= 1) {
                return Ok(None);
            }
            let values = reader.floats(vals)?;
            let values = match props.iter().find(|q| q.name == ".indices") {
                Some(ix) => reader
                    .ints(ix)?
                    .into_iter()
                    .map(|i| {
                        usize::try_from(i)
                            .ok()
                            .and_then(|i| values.get(i).copied())
                            .ok_or_else(|| {
                                bad(format!(
                                    "{}: index {i} out of range of {} values",
                                    p.name,
                                    values.len()
                                ))
                            })
                    })
                    .collect::<Result<Vec<_>>>()?,
                None => values,
            };
            Ok(Some((
                values,
                scope.or(vals.meta("geoScope").map(str::to_string)),
            )))
        }
        _ => Ok(None),
    }
}

/// Expand by geometry scope to one value per vertex.
fn per_vertex(
    object: &str,
    what: &str,
    values: Vec<f64>,
    scope: Option<&str>,
    counts: &[usize],
    vertices: usize,
) -> Result<Vec<f64>> {
    let curves = counts.len();
    let scope = match scope {
        Some("con") => Some(Scope::Constant),
        Some("uni") => Some(Scope::Uniform),
        Some("var" | "vtx" | "fvr") => Some(Scope::Vertex),
        Some(other) if other != "unk" => {
            return Err(bad(format!(
                "{object}: {what} has unknown geoScope '{other}'"
            )));
        }
        _ => Scope::of_len(values.len(), curves, vertices),
    };
    let expected = scope.map(|s| s.expected(curves, vertices));
    match scope {
        Some(scope) if expected == Some(values.len()) => Ok(scope.expand(values, counts, vertices)),
        _ => Err(bad(format!(
            "{object}: {what} has {} values; {} vertices in {curves} curves{}",
            values.len(),
            vertices,
            match (scope, expected) {
                (Some(scope), Some(expected)) => {
                    format!(" ({} scope needs {expected})", scope.name())
                }
                _ => String::new(),
            }
        ))),
    }
}

/// Read one curves object.
fn read_curves(reader: &Reader<'_>, object: &Object, world: &M44) -> Result<Part> {
    let name = &object.path;
    let geom = object
        .properties
        .iter()
        .find(|p| p.name == ".geom" && p.kind == Kind::Compound)
        .ok_or_else(|| bad(format!("{name}: a curves object without .geom")))?;
    let props = reader.compound(geom.group)?;
    let find = |n: &str| props.iter().find(|p| p.name == n);
    let need = |n: &str| find(n).ok_or_else(|| bad(format!("{name}: curves without {n}")));

    let basis = need("curveBasisAndType")?;
    let bt = reader.ints(basis)?;
    if bt.len() < 3 {
        return Err(bad(format!(
            "{name}: curveBasisAndType has {} values",
            bt.len()
        )));
    }
    const BASES: [&str; 6] = [
        "no basis",
        "bezier",
        "b-spline",
        "catmull-rom",
        "hermite",
        "power",
    ];
    let basis_name = BASES
        .get(bt[2] as usize)
        .copied()
        .unwrap_or("unknown basis");
    match bt[0] {
        1 => {}
        0 => {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "Alembic object {name}: cubic curves ({basis_name}) are not supported: only \
                     linear curves are (export the groom's curves as linear)"
                ),
            ));
        }
        2 => {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "Alembic object {name}: variable-order curves are not supported: only linear \
                     curves are"
                ),
            ));
        }
        t => return Err(bad(format!("{name}: unknown curve type {t}"))),
    }
    if bt[1] != 0 {
        return Err(GroomError::invalid(
            None,
            None,
            format!("Alembic object {name}: periodic (closed) curves are not supported"),
        ));
    }

    let p = need("P")?;
    if !(p.kind == Kind::Array && p.pod == Pod::F32 && p.extent == 3) {
        return Err(bad(format!("{name}: P is not an array of float32 triples")));
    }
    let flat = reader.floats(p)?;
    let points: Vec<[f64; 3]> = flat
        .chunks_exact(3)
        .map(|c| transform([c[0], c[1], c[2]], world))
        .collect();
    let nv = need("nVertices")?;
    if nv.kind != Kind::Array {
        return Err(bad(format!("{name}: nVertices is not an array")));
    }
    let counts = reader
        .ints(nv)?
        .into_iter()
        .enumerate()
        .map(|(i, n)| {
            usize::try_from(n).map_err(|_| bad(format!("{name}: nVertices[{i}] is negative ({n})")))
        })
        .collect::<Result<Vec<_>>>()?;
    let total = counts.iter().try_fold(0usize, |s, &n| s.checked_add(n));
    if total != Some(points.len()) {
        return Err(bad(format!(
            "{name}: nVertices of {} curves sum to {} but P has {} points",
            counts.len(),
            total.map_or("more than 2^64".to_string(), |t| t.to_string()),
            points.len()
        )));
    }
    let vertices = points.len();
    let widths = match find("width") {
        Some(w) => {
            let (values, scope) = float_param(reader, w)?
                .ok_or_else(|| bad(format!("{name}: width is not a float parameter")))?;
            Some(per_vertex(
                name,
                "width",
                values,
                scope.as_deref(),
                &counts,
                vertices,
            )?)
        }
        None => None,
    };
    let mut primvars = BTreeMap::new();
    if let Some(arb) = find(".arbGeomParams").filter(|a| a.kind == Kind::Compound) {
        for param in reader.compound(arb.group)? {
            if let Some((values, scope)) = float_param(reader, &param)? {
                let what = format!(".arbGeomParams/{}", param.name);
                let v = per_vertex(name, &what, values, scope.as_deref(), &counts, vertices)?;
                primvars.insert(param.name.clone(), v);
            }
        }
    }
    Ok(Part {
        name: usd_name(name),
        counts,
        points,
        widths,
        primvars,
    })
}

/// An object path as a USD prim path: every element a valid identifier.
fn usd_name(path: &str) -> String {
    path.split('/')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let mut s: String = e
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '_' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            if s.starts_with(|c: char| c.is_ascii_digit()) {
                s.insert(0, '_');
            }
            format!("/{s}")
        })
        .collect()
}

/// Parse an Alembic file without validation of values (the read pipeline validates).
pub(crate) fn decode(bytes: &[u8]) -> Result<Groom> {
    let (archive, root) = ogawa::Archive::open(bytes)?;
    let top = archive.group(root)?;
    if top.children.len() < 6 {
        return Err(bad(format!(
            "the archive's root group has {} children (6 expected)",
            top.children.len()
        )));
    }
    let version = archive.data(top.data_child(0, "the archive version")?)?;
    if version.len() < 4
        || i32::from_le_bytes([version[0], version[1], version[2], version[3]]) != 0
    {
        return Err(bad(format!("unsupported archive version data {version:?}")));
    }
    let indexed = archive.data(top.data_child(5, "the indexed metadata")?)?;
    let mut metadata = vec![String::new()];
    let mut c = Cursor {
        bytes: indexed,
        pos: 0,
        what: "the indexed metadata",
    };
    while c.pos < indexed.len() {
        let n = c.u8()? as usize;
        metadata.push(c.text(n)?);
    }
    let reader = Reader { archive, metadata };
    let top_object = top.group_child(2, "the top object")?;

    // Depth-first walk, carrying the world matrix; an explicit stack (no recursion).
    let mut parts = Vec::new();
    let mut stack = vec![(top_object, "/".to_string(), String::new(), IDENTITY, 0usize)];
    while let Some((offset, path, meta, parent, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err(bad(format!(
                "objects nest deeper than {MAX_DEPTH} levels (or their group offsets loop)"
            )));
        }
        let object = reader.object(offset, path, meta)?;
        let schema = meta_value(&object.metadata, "schema").unwrap_or("");
        let world = if schema.starts_with("AbcGeom_Xform") {
            let (local, inherits) = xform(&reader, &object)?;
            if inherits {
                mul(&local, &parent)
            } else {
                local
            }
        } else {
            parent
        };
        if schema.starts_with("AbcGeom_Curve") {
            parts.push(read_curves(&reader, &object, &world)?);
        }
        for (child_path, child_meta, child) in object.children.into_iter().rev() {
            stack.push((child, child_path, child_meta, world, depth + 1));
        }
    }
    if parts.is_empty() {
        return Err(bad("no curves objects (ICurves) in the archive"));
    }
    merge(parts)
}

/// Concatenate the curve objects into one groom, one group per object.
fn merge(parts: Vec<Part>) -> Result<Groom> {
    let first_names: Vec<String> = parts[0].primvars.keys().cloned().collect();
    for part in &parts[1..] {
        let names: Vec<String> = part.primvars.keys().cloned().collect();
        if part.widths.is_some() != parts[0].widths.is_some() || names != first_names {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "Alembic object {} carries different optional data (width, float \
                     attributes {names:?}) than {} ({first_names:?}); every curves object of a \
                     groom must carry the same",
                    part.name, parts[0].name
                ),
            ));
        }
    }
    let mut groom = Groom {
        units_per_meter: 1.0,
        ..Groom::default()
    };
    for part in parts {
        if groom.groups.iter().any(|g| g.name == part.name) {
            return Err(GroomError::invalid(
                None,
                None,
                format!("two Alembic curves objects are both named {}", part.name),
            ));
        }
        groom.groups.push(CurveGroup {
            name: part.name,
            curves: part.counts.len(),
        });
        groom.curve_vertex_counts.extend(part.counts);
        groom.points.extend(part.points);
        if let Some(w) = part.widths {
            groom.widths.get_or_insert_with(Vec::new).extend(w);
        }
        for (k, v) in part.primvars {
            groom.primvars.entry(k).or_default().extend(v);
        }
    }
    Ok(groom)
}

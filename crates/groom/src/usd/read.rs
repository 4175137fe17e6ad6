//! Layer read: a layer's linear `BasisCurves` prims and their primvars into a groom.

use super::names::{DEFAULT_PRIM_PATH, Role, invalid_at, one_per_point, role_of};
use super::text::MAX_NESTING;
use crate::binary::malformed;
use crate::error::Result;
use crate::model::{CurveGroup, Groom, UpAxis};
use crate::scope::Scope;
use openusd::sdf::{AbstractData, Path, Specifier, Value};
use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

/// USD's fallback `metersPerUnit` when a layer does not author it (centimetres).
pub(super) const FALLBACK_METERS_PER_UNIT: f64 = 0.01;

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

pub(super) fn field(data: &dyn AbstractData, path: &Path, name: &str) -> Option<Value> {
    match data.try_field(path, name) {
        Ok(Some(v)) => Some(v.into_owned()),
        _ => None,
    }
}

pub(super) fn tokens(data: &dyn AbstractData, path: &Path, name: &str) -> Vec<String> {
    match field(data, path, name) {
        Some(Value::TokenVec(v)) => v.iter().map(|t| t.as_str().to_string()).collect(),
        _ => Vec::new(),
    }
}

pub(super) fn text_of(v: &Value) -> Option<String> {
    match v {
        Value::Token(t) => Some(t.as_str().to_string()),
        Value::String(s) => Some(s.clone()),
        _ => None,
    }
}

pub(super) fn scalar(v: &Value) -> Option<f64> {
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
pub(super) fn collect_curves(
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
pub(super) fn attribute_value(data: &dyn AbstractData, attr: &Path) -> Option<Value> {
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

pub(super) fn vectors(v: &Value) -> Option<Vec<[f64; 3]>> {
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

pub(super) fn floats(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::FloatVec(a) => Some(a.iter().map(|&x| f64::from(x)).collect()),
        Value::DoubleVec(a) => Some(a.clone()),
        Value::HalfVec(a) => Some(a.iter().map(|x| f64::from(x.to_f32())).collect()),
        Value::Float(_) | Value::Double(_) | Value::Half(_) => scalar(v).map(|x| vec![x]),
        _ => None,
    }
}

/// One prim's data, each optional array already per vertex.
pub(super) struct PrimData {
    counts: Vec<usize>,
    points: Vec<[f64; 3]>,
    widths: Option<Vec<f64>>,
    primvars: BTreeMap<String, Vec<f64>>,
    rest_points: Option<Vec<[f64; 3]>>,
    pinned: Option<Vec<bool>>,
}

/// Expand `values` to one per vertex according to `interpolation` (or the length when absent).
pub(super) fn per_vertex<T: Clone>(
    prim: &str,
    what: &str,
    values: Vec<T>,
    interpolation: Option<&str>,
    counts: &[usize],
    vertices: usize,
) -> Result<Vec<T>> {
    let curves = counts.len();
    let (name, scope) = match interpolation {
        Some(name @ "constant") => (name, Scope::Constant),
        Some(name @ "uniform") => (name, Scope::Uniform),
        Some(name @ ("vertex" | "varying" | "faceVarying")) => (name, Scope::Vertex),
        Some(other) => {
            return Err(invalid_at(
                prim,
                format!("{what} has unsupported interpolation '{other}'"),
            ));
        }
        None => match Scope::of_len(values.len(), curves, vertices) {
            Some(scope) => ("", scope),
            None => {
                return Err(invalid_at(
                    prim,
                    format!(
                        "{what} has {} values but there are {vertices} vertices and {curves} \
                         curves (and no interpolation metadata)",
                        values.len()
                    ),
                ));
            }
        },
    };
    let expected = scope.expected(curves, vertices);
    if values.len() != expected {
        return Err(invalid_at(
            prim,
            format!(
                "{what} has {} values, but {name} interpolation needs {expected}",
                values.len()
            ),
        ));
    }
    Ok(scope.expand(values, counts, vertices))
}

pub(super) fn read_prim(
    data: &dyn AbstractData,
    prim: &Path,
    notes: &mut Vec<String>,
) -> Result<PrimData> {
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
pub(super) fn merge(prims: &[Path], parts: Vec<PrimData>) -> Result<Groom> {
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

//! Layer write: a groom (and optionally its animation) into a layer.

use super::names::{
    DEFAULT_PRIM_PATH, ROLE_KEY, UsdNames, check_primvar_names, meters_per_unit, prim_elements,
    token,
};
use super::text::MAX_PRIM_DEPTH;
use crate::binary::check_f32_range;
use crate::error::{GroomError, Result};
use crate::io::check_writable;
use crate::model::{CurveGroup, Groom, UpAxis};
use openusd::gf;
use openusd::sdf::{self, AbstractData, Path, SpecType, Specifier, Value, Variability};
use openusd::tf::Token;
use std::collections::BTreeMap;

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

/// Authors the attributes of one prim, remembering their order for `propertyChildren`.
pub(super) struct PrimWriter<'a> {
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

pub(super) fn vec3f(points: &[[f64; 3]]) -> Value {
    Value::Vec3fVec(
        points
            .iter()
            .map(|p| gf::Vec3f::from([p[0] as f32, p[1] as f32, p[2] as f32]))
            .collect(),
    )
}

pub(super) fn floats_f32(values: &[f64]) -> Value {
    Value::FloatVec(values.iter().map(|&x| x as f32).collect())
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
pub(super) fn extent(points: &[[f64; 3]], widths: Option<&[f64]>) -> [[f64; 3]; 2] {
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

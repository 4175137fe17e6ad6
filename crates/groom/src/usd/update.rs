//! Rewriting a layer in place: only what changed in the groom is re-authored.

use super::names::{
    DEFAULT_PRIM_PATH, PINNED_PRIMVAR, REST_POINTS_PRIMVAR, UsdNames, check_primvar_names,
    invalid_at, meters_per_unit, token,
};
use super::read::field;
use super::text::decode;
use super::write::{floats_f32, vec3f};
use crate::binary::{check_f32_range, malformed};
use crate::error::{GroomError, Result};
use crate::io::check_writable;
use crate::model::{CurveGroup, Groom, UpAxis};
use openusd::gf;
use openusd::sdf::{self, AbstractData, Path, SpecType, Value};
use openusd::tf::Token;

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

pub(super) fn groups_or_default(groom: &Groom) -> Vec<CurveGroup> {
    if groom.groups.is_empty() {
        vec![CurveGroup {
            name: DEFAULT_PRIM_PATH.to_string(),
            curves: groom.strand_count(),
        }]
    } else {
        groom.groups.clone()
    }
}

pub(super) fn set_field(data: &mut sdf::Data, path: &Path, name: &str, value: Value) -> Result<()> {
    data.spec_mut(path)
        .ok_or_else(|| GroomError::invalid(None, None, format!("internal: no spec at {path}")))?
        .add(name, value);
    Ok(())
}

/// Edits the attributes of one existing prim in place, keeping `propertyChildren` in step.
pub(super) struct PrimEditor<'a> {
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

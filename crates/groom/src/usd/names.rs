//! USD names: the prim path of a groom without groups, the primvars preload writes, the
//! identifier rules, and the names of the result (`output.rest_name`, `output.pinned_name`).

use super::read::{field, text_of};
use crate::error::{GroomError, Result};
use crate::model::Groom;
use openusd::sdf::{AbstractData, Path, Value};
use openusd::tf::Token;

/// Prim path of a groom written without groups (and read back without groups).
pub const DEFAULT_PRIM_PATH: &str = "/Groom/Hair";

/// Primvar (without `primvars:`) holding the rest positions.
pub const REST_POINTS_PRIMVAR: &str = "preload:restPoints";

/// Primvar (without `primvars:`) holding the pinned flags.
pub const PINNED_PRIMVAR: &str = "preload:pinned";

pub(super) fn invalid_at(prim: &str, message: impl std::fmt::Display) -> GroomError {
    GroomError::invalid(None, None, format!("prim {prim}: {message}"))
}

/// Check that every primvar of `groom` can be written under its own name: a valid USD
/// property name, and none this writer uses itself.
pub(super) fn check_primvar_names(groom: &Groom, names: &UsdNames) -> Result<()> {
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
pub(super) fn one_per_point(prim: &str, property: &str, len: usize, vertices: usize) -> Result<()> {
    if len == vertices {
        return Ok(());
    }
    Err(invalid_at(
        prim,
        format!("{property} has {len} values but there are {vertices} points"),
    ))
}

/// What a property holds for preload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    RestPoints,
    Pinned,
}

/// The `customData` key that marks a rest-points or pinned property written under another
/// name ([`UsdNames`]), and its two values.
pub const ROLE_KEY: &str = "preload";

/// A property's preload role: by its default name, or by the [`ROLE_KEY`] marker.
pub(super) fn role_of(data: &dyn AbstractData, attr: &Path, property: &str) -> Option<Role> {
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
pub(super) const RESERVED_PROPERTIES: [&str; 12] = [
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

/// `metersPerUnit` for `units_per_meter`: the reciprocal, nudged by an ulp if needed so that
/// the reader's `1 / metersPerUnit` gives back exactly `units_per_meter`.
pub(super) fn meters_per_unit(units_per_meter: f64) -> f64 {
    let m = 1.0 / units_per_meter;
    [m, m.next_up(), m.next_down()]
        .into_iter()
        .find(|&c| 1.0 / c == units_per_meter)
        .unwrap_or(m)
}

/// Check a group name is an absolute prim path of valid identifiers, and split it.
pub(super) fn prim_elements(name: &str) -> Option<Vec<&str>> {
    let rest = name.strip_prefix('/')?;
    let elements: Vec<&str> = rest.split('/').collect();
    elements
        .iter()
        .all(|e| is_identifier(e))
        .then_some(elements)
}

pub(super) fn token(s: &str) -> Value {
    Value::Token(Token::from(s))
}

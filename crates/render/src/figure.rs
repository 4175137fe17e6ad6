//! What a figure shows: panels, views, colourings, colliders, sizes — and their validation.

use std::fmt;
use std::str::FromStr;

use preload_groom::{Groom, UpAxis};

use crate::error::{RenderError, Result};
use crate::layout::Layout;

/// Smallest accepted image width and height, in pixels.
pub const MIN_IMAGE_SIDE: u32 = 64;
/// Largest accepted image width and height, in pixels (a 16384x16384 RGBA image is 1 GiB).
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Smallest accepted panel width (image width divided by the panel count), in pixels.
pub const MIN_PANEL_WIDTH: u32 = 64;
/// Most caption lines a panel may carry (the footer reserves room for exactly this many, so
/// that every figure of a given size and panel count has the same layout).
pub const MAX_CAPTION_LINES: usize = 4;

/// The default panel width used by [`default_size`], in pixels.
pub const DEFAULT_PANEL_WIDTH: u32 = 600;
/// The default image height used by [`default_size`], in pixels.
pub const DEFAULT_HEIGHT: u32 = 720;

/// Where the camera looks from.
///
/// Directions are given in the groom's frame, built from its up axis: `up` is +Y (Y-up) or +Z
/// (Z-up); `right` is +X in both; `front` (towards the viewer of the front view) is +Z for Y-up
/// and −Y for Z-up, so that `right × up = front` (right-handed, and the usual "front" of USD/Maya
/// and of Blender respectively).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// Orthographic, looking along −front (Y-up: along −Z): `right` to the right, `up` up.
    #[default]
    Front,
    /// Orthographic, looking along −right (along −X, i.e. from the model's +X side): `−front`
    /// to the right (Y-up: −Z right, so the model's front faces left), `up` up.
    Side,
    /// Orthographic, looking down the up axis (along −up): `right` to the right, `−front` up
    /// (the model's front is at the bottom of the image).
    Top,
    /// Perspective (30° vertical field of view) from the front-right-above direction
    /// `normalise(front + 0.7 right + 0.45 up)`, looking at the centre of the framed box from
    /// just far enough that its bounding sphere fits, `up` kept vertical.
    Persp,
}

impl View {
    /// Every view, in the order the CLI lists them.
    pub const ALL: [View; 4] = [View::Front, View::Side, View::Top, View::Persp];

    /// The view's command-line name (`front`, `side`, `top`, `persp`).
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
            View::Persp => "persp",
        }
    }
}

impl fmt::Display for View {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for View {
    type Err = RenderError;

    /// Parses `front`, `side`, `top` or `persp` (case-insensitive; `perspective` also works).
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "front" => Ok(View::Front),
            "side" => Ok(View::Side),
            "top" => Ok(View::Top),
            "persp" | "perspective" => Ok(View::Persp),
            _ => Err(RenderError::UnknownView(s.to_string())),
        }
    }
}

/// How a panel's strands are coloured.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Colouring {
    /// Every strand in one dark slate colour ([`crate::STRAND_RGB`]).
    #[default]
    Uniform,
    /// Colour by a non-negative per-vertex value (e.g. the settle residual over strand length),
    /// through the viridis colour map, with a colour bar in the panel's legend. A segment takes
    /// the mean of its two vertices' values.
    ByResidual {
        /// One value per vertex of the panel's groom (`groom.points.len()` entries), finite and
        /// ≥ 0, in any unit (the caption says which).
        values: Vec<f64>,
        /// The value shown at the top of the colour map; larger values saturate. `None`: the
        /// panel's own largest value. Give the same value to every panel of a figure so that
        /// their colours compare. Must be finite and > 0 when given.
        scale_max: Option<f64>,
    },
    /// Pinned vertices (the groom's `pinned` flags, e.g. fail-safe output) and segments between
    /// two pinned vertices in red ([`crate::PINNED_RGB`]), a dot on every pinned vertex, the
    /// rest in neutral grey ([`crate::NEUTRAL_RGB`]). A groom without flags has none pinned.
    ByPinned,
}

/// One picture of a figure: a groom seen through the figure's shared camera, with a legend.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Shown at the top of the panel (e.g. the file name). Truncated with `...` to fit.
    pub title: String,
    /// The groom drawn (its `points`; rest points are not drawn).
    pub groom: &'a Groom,
    /// How its strands are coloured.
    pub colouring: Colouring,
    /// Lines shown under the panel (e.g. `max residual 3.1e-6 L`), at most
    /// [`MAX_CAPTION_LINES`]; each truncated with `...` to fit.
    pub captions: Vec<String>,
}

impl<'a> Panel<'a> {
    /// A uniformly coloured panel without captions.
    pub fn new(title: impl Into<String>, groom: &'a Groom) -> Self {
        Panel {
            title: title.into(),
            groom,
            colouring: Colouring::Uniform,
            captions: Vec::new(),
        }
    }

    /// The same panel with another colouring.
    pub fn with_colouring(mut self, colouring: Colouring) -> Self {
        self.colouring = colouring;
        self
    }

    /// The same panel with one more caption line.
    pub fn with_caption(mut self, line: impl Into<String>) -> Self {
        self.captions.push(line.into());
        self
    }
}

/// A collision shape drawn semi-transparent behind the strands of every panel, in the grooms'
/// coordinates and units (the one shape type of the workspace).
pub use preload_math::shape::ColliderShape;

/// A figure: panels side by side, one shared camera, optional colliders.
///
/// `width` x `height` is the size of the **whole image**; each panel is `width / panels` wide
/// (the remainder, under one pixel per panel, is left as background margin, split left and
/// right) and `height` tall, including its legend. See [`Layout`] for the exact geometry.
#[derive(Debug, Clone)]
pub struct Figure<'a> {
    /// The panels, left to right (at least one).
    pub panels: Vec<Panel<'a>>,
    /// Width of the whole image, in pixels, in [`MIN_IMAGE_SIDE`, `MAX_IMAGE_SIDE`], and at
    /// least [`MIN_PANEL_WIDTH`] per panel.
    pub width: u32,
    /// Height of the whole image, in pixels, in [`MIN_IMAGE_SIDE`, `MAX_IMAGE_SIDE`].
    pub height: u32,
    /// Where the camera looks from. Default [`View::Front`].
    pub view: View,
    /// Colliders drawn in every panel. Default none.
    pub colliders: Vec<ColliderShape>,
    /// Whether bounded colliders (sphere, capsule, mesh) count towards the framing, besides the
    /// strands. Default true.
    pub frame_colliders: bool,
    /// Stroke width of the strands, in pixels, in (0, 32]. Default 1.
    pub strand_width_px: f64,
}

impl<'a> Figure<'a> {
    /// A front-view figure of `panels` at `width` x `height` (whole image) with default
    /// settings and no colliders.
    pub fn new(panels: Vec<Panel<'a>>, width: u32, height: u32) -> Self {
        Figure {
            panels,
            width,
            height,
            view: View::Front,
            colliders: Vec::new(),
            frame_colliders: true,
            strand_width_px: 1.0,
        }
    }

    /// The pixel geometry of this figure's panels (depends on size and panel count only).
    pub fn layout(&self) -> Result<Layout> {
        Layout::new(self.width, self.height, self.panels.len())
    }

    /// The up axis shared by every panel's groom (Y for a figure without panels).
    pub fn up_axis(&self) -> Result<UpAxis> {
        let Some(first) = self.panels.first() else {
            return Ok(UpAxis::Y);
        };
        let up = first.groom.up_axis;
        for (index, panel) in self.panels.iter().enumerate() {
            if panel.groom.up_axis != up {
                return Err(panel_error(
                    index,
                    panel,
                    None,
                    None,
                    format!(
                        "up axis {:?} differs from panel 0's {:?}; one camera cannot frame both",
                        panel.groom.up_axis, up
                    ),
                ));
            }
        }
        Ok(up)
    }

    /// Checks every setting, panel and collider; [`crate::render`] calls it first.
    pub fn validate(&self) -> Result<()> {
        if self.panels.is_empty() {
            return Err(RenderError::NoPanels);
        }
        self.layout()?;
        if !(self.strand_width_px.is_finite()
            && self.strand_width_px > 0.0
            && self.strand_width_px <= 32.0)
        {
            return Err(RenderError::Setting {
                name: "strand_width_px",
                message: format!("{} is not in (0, 32] pixels", self.strand_width_px),
            });
        }
        self.up_axis()?;
        for (index, panel) in self.panels.iter().enumerate() {
            validate_panel(index, panel)?;
        }
        for (index, collider) in self.colliders.iter().enumerate() {
            validate_collider(index, collider)?;
        }
        Ok(())
    }
}

/// The default whole-image size for `panel_count` panels: [`DEFAULT_PANEL_WIDTH`] per panel
/// (capped at [`MAX_IMAGE_SIDE`] in total) by [`DEFAULT_HEIGHT`].
pub fn default_size(panel_count: usize) -> (u32, u32) {
    let panels = u32::try_from(panel_count.max(1)).unwrap_or(u32::MAX);
    let width = DEFAULT_PANEL_WIDTH
        .saturating_mul(panels)
        .min(MAX_IMAGE_SIDE);
    (width, DEFAULT_HEIGHT)
}

/// Reads a whole-image size written `WxH` (e.g. `1800x720`; `X` and `×` also separate), and
/// checks both sides are in [`MIN_IMAGE_SIDE`, `MAX_IMAGE_SIDE`].
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let syntax = |message: &str| RenderError::SizeSyntax {
        text: text.to_string(),
        message: message.to_string(),
    };
    let trimmed = text.trim();
    let (w, h) = trimmed
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| syntax("expected WIDTHxHEIGHT in pixels, e.g. 1800x720"))?;
    let side = |s: &str| -> Result<u64> {
        s.trim()
            .parse::<u64>()
            .map_err(|_| syntax("width and height must be whole numbers of pixels"))
    };
    let (width, height) = (side(w)?, side(h)?);
    check_image_size(width, height)?;
    // Both fit in u32: check_image_size bounded them by MAX_IMAGE_SIDE.
    Ok((width as u32, height as u32))
}

/// Errors unless both sides are in [`MIN_IMAGE_SIDE`, `MAX_IMAGE_SIDE`].
pub(crate) fn check_image_size(width: u64, height: u64) -> Result<()> {
    let range = u64::from(MIN_IMAGE_SIDE)..=u64::from(MAX_IMAGE_SIDE);
    if !range.contains(&width) || !range.contains(&height) {
        return Err(RenderError::Size {
            width,
            height,
            message: format!(
                "width and height must each be between {MIN_IMAGE_SIDE} and {MAX_IMAGE_SIDE} pixels"
            ),
        });
    }
    Ok(())
}

pub(crate) fn panel_error(
    index: usize,
    panel: &Panel<'_>,
    strand: Option<usize>,
    vertex: Option<usize>,
    message: impl Into<String>,
) -> RenderError {
    RenderError::Panel {
        panel: index,
        title: panel.title.clone(),
        strand,
        vertex,
        message: message.into(),
    }
}

/// The strand and the vertex within it of flat vertex index `flat`.
pub(crate) fn locate_vertex(groom: &Groom, flat: usize) -> (usize, usize) {
    let mut start = 0;
    for (strand, &count) in groom.curve_vertex_counts.iter().enumerate() {
        if flat < start + count {
            return (strand, flat - start);
        }
        start += count;
    }
    (groom.curve_vertex_counts.len(), flat - start)
}

fn validate_panel(index: usize, panel: &Panel<'_>) -> Result<()> {
    let groom = panel.groom;
    let err = |strand, vertex, message: String| panel_error(index, panel, strand, vertex, message);
    let counted: usize = groom.curve_vertex_counts.iter().sum();
    if counted != groom.points.len() {
        return Err(err(
            None,
            None,
            format!(
                "curve vertex counts add up to {counted} but the groom has {} points",
                groom.points.len()
            ),
        ));
    }
    if let Some(flat) = groom
        .points
        .iter()
        .position(|p| p.iter().any(|c| !c.is_finite()))
    {
        let (strand, vertex) = locate_vertex(groom, flat);
        return Err(err(
            Some(strand),
            Some(vertex),
            format!("non-finite coordinate {:?}", groom.points[flat]),
        ));
    }
    if panel.captions.len() > MAX_CAPTION_LINES {
        return Err(err(
            None,
            None,
            format!(
                "{} caption lines; at most {MAX_CAPTION_LINES} fit",
                panel.captions.len()
            ),
        ));
    }
    match &panel.colouring {
        Colouring::Uniform => {}
        Colouring::ByPinned => {
            if let Some(pinned) = &groom.pinned
                && pinned.len() != groom.points.len()
            {
                return Err(err(
                    None,
                    None,
                    format!(
                        "{} pinned flags for {} vertices",
                        pinned.len(),
                        groom.points.len()
                    ),
                ));
            }
        }
        Colouring::ByResidual { values, scale_max } => {
            if values.len() != groom.points.len() {
                return Err(err(
                    None,
                    None,
                    format!(
                        "{} residual values for {} vertices",
                        values.len(),
                        groom.points.len()
                    ),
                ));
            }
            if let Some(flat) = values.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                let (strand, vertex) = locate_vertex(groom, flat);
                return Err(err(
                    Some(strand),
                    Some(vertex),
                    format!("residual {} is not finite and >= 0", values[flat]),
                ));
            }
            if let Some(max) = scale_max
                && !(max.is_finite() && *max > 0.0)
            {
                return Err(err(
                    None,
                    None,
                    format!("colour scale maximum {max} is not finite and > 0"),
                ));
            }
        }
    }
    Ok(())
}

fn validate_collider(index: usize, collider: &ColliderShape) -> Result<()> {
    let err = |message: String| RenderError::Collider { index, message };
    let finite = |p: &[f64; 3]| p.iter().all(|c| c.is_finite());
    let radius_ok = |r: f64| r.is_finite() && r > 0.0;
    match collider {
        ColliderShape::Sphere { center, radius } => {
            if !finite(center) {
                return Err(err(format!("sphere centre {center:?} is not finite")));
            }
            if !radius_ok(*radius) {
                return Err(err(format!("sphere radius {radius} is not finite and > 0")));
            }
        }
        ColliderShape::Capsule { a, b, radius } => {
            if !finite(a) || !finite(b) {
                return Err(err(format!("capsule ends {a:?}, {b:?} are not finite")));
            }
            if !radius_ok(*radius) {
                return Err(err(format!(
                    "capsule radius {radius} is not finite and > 0"
                )));
            }
        }
        ColliderShape::Plane { point, normal } => {
            if !finite(point) || !finite(normal) {
                return Err(err(format!(
                    "plane point {point:?} or normal {normal:?} is not finite"
                )));
            }
            let length = preload_math::vec3::norm(*normal);
            if !(length > 0.0 && length.is_finite()) {
                return Err(err("plane normal has zero length".to_string()));
            }
        }
        ColliderShape::Mesh {
            vertices,
            triangles,
        } => {
            if let Some(v) = vertices.iter().position(|p| !finite(p)) {
                return Err(err(format!(
                    "mesh vertex {v} {:?} is not finite",
                    vertices[v]
                )));
            }
            if let Some(t) = triangles
                .iter()
                .position(|tri| tri.iter().any(|&i| i >= vertices.len()))
            {
                return Err(err(format!(
                    "mesh triangle {t} {:?} indexes past the {} vertices",
                    triangles[t],
                    vertices.len()
                )));
            }
        }
    }
    Ok(())
}

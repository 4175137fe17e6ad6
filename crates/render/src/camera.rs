//! The camera shared by every panel of a figure: view basis, projection and framing.

use preload_groom::UpAxis;

use crate::error::{RenderError, Result};
use crate::figure::{ColliderShape, Figure, View};

/// Vertical field of view of [`View::Persp`], in degrees.
pub const PERSP_FIELD_OF_VIEW_DEG: f64 = 30.0;

pub(crate) use preload_math::vec3::{axpy, cross, dot, scale, sub};

/// `a / |a|`, or `a` itself when it has no direction (zero, or a non-finite length).
pub(crate) fn normalise(a: [f64; 3]) -> [f64; 3] {
    preload_math::vec3::normalized(a).unwrap_or(a)
}

/// An axis-aligned box, in the grooms' coordinates; empty until a point is included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds3 {
    /// Smallest coordinate on each axis (+inf when empty).
    pub min: [f64; 3],
    /// Largest coordinate on each axis (−inf when empty).
    pub max: [f64; 3],
}

impl Default for Bounds3 {
    fn default() -> Self {
        Self::empty()
    }
}

impl Bounds3 {
    /// The empty box.
    pub fn empty() -> Self {
        Bounds3 {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// Whether no point has been included.
    pub fn is_empty(&self) -> bool {
        (0..3).any(|k| self.min[k] > self.max[k])
    }

    /// Grows the box to contain `p`.
    pub fn include(&mut self, p: [f64; 3]) {
        for (k, &c) in p.iter().enumerate() {
            self.min[k] = self.min[k].min(c);
            self.max[k] = self.max[k].max(c);
        }
    }

    /// Grows the box to contain the ball of `radius` around `p`.
    pub fn include_ball(&mut self, p: [f64; 3], radius: f64) {
        self.include(axpy(p, -radius, [1.0; 3]));
        self.include(axpy(p, radius, [1.0; 3]));
    }

    /// The centre (meaningless when empty).
    pub fn center(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| 0.5 * (self.min[k] + self.max[k]))
    }

    /// Half the diagonal: the radius of the smallest ball about the centre holding the box.
    pub fn radius(&self) -> f64 {
        0.5 * preload_math::vec3::distance(self.max, self.min)
    }

    /// The eight corners.
    pub fn corners(&self) -> [[f64; 3]; 8] {
        std::array::from_fn(|i| {
            [
                if i & 1 == 0 { self.min[0] } else { self.max[0] },
                if i & 2 == 0 { self.min[1] } else { self.max[1] },
                if i & 4 == 0 { self.min[2] } else { self.max[2] },
            ]
        })
    }
}

/// The box framed by a figure's camera: every panel's points and, when
/// [`Figure::frame_colliders`] is set, every bounded collider (planes never count).
pub fn figure_bounds(figure: &Figure<'_>) -> Bounds3 {
    let mut bounds = Bounds3::empty();
    for panel in &figure.panels {
        for &p in &panel.groom.points {
            bounds.include(p);
        }
    }
    if figure.frame_colliders {
        include_colliders(&mut bounds, &figure.colliders);
    }
    bounds
}

/// Grows `bounds` to hold every bounded collider (planes are unbounded and never count).
fn include_colliders(bounds: &mut Bounds3, colliders: &[ColliderShape]) {
    for collider in colliders {
        match collider {
            ColliderShape::Sphere { center, radius } => bounds.include_ball(*center, *radius),
            ColliderShape::Capsule { a, b, radius } => {
                bounds.include_ball(*a, *radius);
                bounds.include_ball(*b, *radius);
            }
            ColliderShape::Plane { .. } => {}
            ColliderShape::Mesh {
                vertices,
                triangles,
            } => {
                // Only referenced vertices: stray unused vertices should not shrink the hair.
                for &i in triangles.iter().flatten() {
                    if let Some(&v) = vertices.get(i) {
                        bounds.include(v);
                    }
                }
            }
        }
    }
}

/// The groom frame of an up axis: (right, up, front), right-handed (`right × up = front`).
pub fn groom_frame(up_axis: UpAxis) -> ([f64; 3], [f64; 3], [f64; 3]) {
    match up_axis {
        UpAxis::Y => ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        UpAxis::Z => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]),
    }
}

/// A point seen by the camera, in plot pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    /// Column, from the plot's left edge (may be fractional, may lie outside the plot).
    pub x: f64,
    /// Row, from the plot's top edge, downwards.
    pub y: f64,
    /// Distance from the viewer along the view direction, in groom units (orthographic views:
    /// relative to an arbitrary origin). Larger is farther.
    pub depth: f64,
}

/// One camera for all panels of a figure: a view basis, a projection and a 2-D fit that maps
/// the framed box into the plot with margins.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    view: View,
    /// Screen right, screen up and towards-the-viewer, unit and right-handed.
    right: [f64; 3],
    up: [f64; 3],
    toward_viewer: [f64; 3],
    /// Perspective only: the eye and the focal length (1 / tan(fov / 2)).
    eye: Option<[f64; 3]>,
    focal: f64,
    pixels_per_unit: f64,
    raw_center: [f64; 2],
    plot_center: [f64; 2],
    scene_center: [f64; 3],
    scene_radius: f64,
}

impl Camera {
    /// The camera of `view` for grooms with `up_axis` that frames `bounds` in a plot of
    /// `plot_width` x `plot_height` pixels, with a margin of 4% of the smaller plot side
    /// (at least 4 pixels) all round. Errors with [`RenderError::EmptyScene`] on an empty box.
    pub fn new(
        view: View,
        up_axis: UpAxis,
        bounds: &Bounds3,
        plot_width: u32,
        plot_height: u32,
    ) -> Result<Camera> {
        if bounds.is_empty() {
            return Err(RenderError::EmptyScene);
        }
        let (r, u, f) = groom_frame(up_axis);
        let scene_center = bounds.center();
        // A box of one point still needs a scale; any positive size frames it.
        let scene_radius = if bounds.radius() > 0.0 {
            bounds.radius()
        } else {
            1.0
        };
        let half_fov = 0.5 * PERSP_FIELD_OF_VIEW_DEG.to_radians();
        let (right, up, toward_viewer, eye, focal) = match view {
            View::Front => (r, u, f, None, 1.0),
            View::Side => (scale(f, -1.0), u, r, None, 1.0),
            View::Top => (r, scale(f, -1.0), u, None, 1.0),
            View::Persp => {
                let toward = normalise(axpy(axpy(f, 0.7, r), 0.45, u));
                let look = scale(toward, -1.0);
                let right = normalise(cross(look, u));
                let up = cross(right, look);
                // Far enough that the bounding ball fits inside the viewing cone.
                let distance = scene_radius / half_fov.sin();
                let eye = axpy(scene_center, distance, toward);
                (right, up, toward, Some(eye), 1.0 / half_fov.tan())
            }
        };
        let mut camera = Camera {
            view,
            right,
            up,
            toward_viewer,
            eye,
            focal,
            pixels_per_unit: 1.0,
            raw_center: [0.0; 2],
            plot_center: [0.5 * f64::from(plot_width), 0.5 * f64::from(plot_height)],
            scene_center,
            scene_radius,
        };
        camera.fit(bounds.corners(), plot_width, plot_height);
        Ok(camera)
    }

    /// The camera of a figure: its view, its grooms' up axis, [`figure_bounds`] and the plot
    /// size of its [`crate::Layout`]. Orthographic views fit the box (which is exactly the
    /// extent of the points); the perspective view fits the projected strand vertices and the
    /// colliders' boxes, which frames tighter than the box's corners.
    pub fn for_figure(figure: &Figure<'_>) -> Result<Camera> {
        let layout = figure.layout()?;
        let (w, h) = layout.plot_size();
        let bounds = figure_bounds(figure);
        let mut camera = Camera::new(figure.view, figure.up_axis()?, &bounds, w, h)?;
        if camera.eye.is_some() {
            // In perspective the box's corners frame loosely; the points themselves (and the
            // colliders' boxes) frame tightly, still one fit for all panels.
            let mut colliders = Bounds3::empty();
            if figure.frame_colliders {
                include_colliders(&mut colliders, &figure.colliders);
            }
            let strand_points = figure
                .panels
                .iter()
                .flat_map(|p| p.groom.points.iter().copied());
            let collider_corners = (!colliders.is_empty())
                .then(|| colliders.corners())
                .into_iter()
                .flatten();
            camera.fit(strand_points.chain(collider_corners), w, h);
        }
        Ok(camera)
    }

    /// Sets the 2-D fit so that the projections of `points` fill the plot, less the margins.
    fn fit(
        &mut self,
        points: impl IntoIterator<Item = [f64; 3]>,
        plot_width: u32,
        plot_height: u32,
    ) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points {
            // Every framed point is in front of the eye: the eye is outside the bounding ball.
            let (raw, _) = self.raw(p);
            for k in 0..2 {
                lo[k] = lo[k].min(raw[k]);
                hi[k] = hi[k].max(raw[k]);
            }
        }
        if lo[0] > hi[0] {
            return;
        }
        let mut extent = [hi[0] - lo[0], hi[1] - lo[1]];
        let largest = extent[0].max(extent[1]);
        let largest = if largest > 0.0 { largest } else { 1.0 };
        // A flat extent (a straight strand seen edge-on) must not divide by zero: the other
        // side then decides the scale.
        for e in &mut extent {
            *e = e.max(largest * 1e-9);
        }
        let (w, h) = (f64::from(plot_width), f64::from(plot_height));
        let margin = (0.04 * w.min(h)).max(4.0);
        let usable_w = (w - 2.0 * margin).max(1.0);
        let usable_h = (h - 2.0 * margin).max(1.0);
        self.pixels_per_unit = (usable_w / extent[0]).min(usable_h / extent[1]);
        self.raw_center = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    }

    /// The view this camera was made for.
    pub fn view(&self) -> View {
        self.view
    }

    /// Image-plane coordinates before the 2-D fit, and the depth.
    fn raw(&self, p: [f64; 3]) -> ([f64; 2], f64) {
        match self.eye {
            None => (
                [dot(p, self.right), dot(p, self.up)],
                -dot(p, self.toward_viewer),
            ),
            Some(eye) => {
                let v = sub(p, eye);
                let z = -dot(v, self.toward_viewer);
                let z_safe = z.max(f64::MIN_POSITIVE);
                (
                    [
                        dot(v, self.right) * self.focal / z_safe,
                        dot(v, self.up) * self.focal / z_safe,
                    ],
                    z,
                )
            }
        }
    }

    /// Where `p` appears in the plot, or `None` when it is too close to or behind the eye of a
    /// perspective camera (never for orthographic views).
    pub fn project(&self, p: [f64; 3]) -> Option<Projected> {
        let (raw, depth) = self.raw(p);
        if self.eye.is_some() && depth < 0.01 * self.scene_radius {
            return None;
        }
        Some(Projected {
            x: self.plot_center[0] + (raw[0] - self.raw_center[0]) * self.pixels_per_unit,
            y: self.plot_center[1] - (raw[1] - self.raw_center[1]) * self.pixels_per_unit,
            depth,
        })
    }

    /// How many plot pixels one groom unit spans at `depth` (perpendicular to the view).
    pub fn pixels_per_unit_at(&self, depth: f64) -> f64 {
        match self.eye {
            None => self.pixels_per_unit,
            Some(_) => self.pixels_per_unit * self.focal / depth.max(f64::MIN_POSITIVE),
        }
    }

    /// The unit vector from `p` towards the viewer (constant for orthographic views).
    pub fn toward_viewer_from(&self, p: [f64; 3]) -> [f64; 3] {
        match self.eye {
            None => self.toward_viewer,
            Some(eye) => normalise(sub(eye, p)),
        }
    }

    /// The centre of the framed box.
    pub fn scene_center(&self) -> [f64; 3] {
        self.scene_center
    }

    /// Half the diagonal of the framed box (1 for a box of one point).
    pub fn scene_radius(&self) -> f64 {
        self.scene_radius
    }
}

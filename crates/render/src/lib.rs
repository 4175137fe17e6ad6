//! Figures of grooms: strands as anti-aliased polylines (tiny-skia), one panel per groom side by
//! side under one shared camera, coloured uniformly, by a per-vertex residual (viridis, with a
//! colour bar) or by pinned flags, with colliders drawn translucent behind the strands and a
//! legend per panel in an 8x8 bitmap font (no system fonts needed). Output is deterministic.
//!
//! ```no_run
//! # fn demo(groom: &preload_groom::Groom, settled: &preload_groom::Groom) -> preload_render::Result<()> {
//! use preload_render::{Figure, Panel, View, render_to_file};
//! let mut figure = Figure::new(
//!     vec![
//!         Panel::new("groom.usda", groom),
//!         Panel::new("settled", settled).with_caption("max residual 3.1e-6 L"),
//!     ],
//!     1200,
//!     720,
//! );
//! figure.view = View::Persp;
//! render_to_file(&figure, std::path::Path::new("out.png"))?;
//! # Ok(()) }
//! ```
//!
//! [`stats`] measures rendered panels (ink, centroid, differences), so that tests can check
//! what a figure shows.

mod camera;
mod colormap;
mod draw;
mod error;
mod figure;
mod layout;
pub mod stats;
mod text;

pub use camera::{Bounds3, Camera, PERSP_FIELD_OF_VIEW_DEG, Projected, figure_bounds, groom_frame};
pub use colormap::{
    BACKGROUND_RGB, COLLIDER_OPACITY, COLLIDER_RGB, COLOUR_MAP_LEVELS, COLOUR_MAP_TOP, NEUTRAL_RGB,
    PINNED_RGB, SEPARATOR_RGB, STRAND_RGB, TEXT_RGB, residual_colour, viridis,
};
pub use draw::{
    format_scale_value, render, render_png, render_rows, render_rows_to_file, render_to_file,
    write_atomically,
};
pub use error::{RenderError, Result};
pub use figure::{
    ColliderShape, Colouring, DEFAULT_HEIGHT, DEFAULT_PANEL_WIDTH, Figure, MAX_CAPTION_LINES,
    MAX_IMAGE_SIDE, MIN_IMAGE_SIDE, MIN_PANEL_WIDTH, Panel, View, default_size, parse_size,
};
pub use layout::{LEGEND_MIN_HEIGHT, Layout, PixelRect};
pub use stats::{
    PanelDifference, PanelStats, ink_centroid, ink_strength, is_ink, load_png, panel_difference,
    panel_stats,
};
/// The rasteriser, re-exported so that callers can hold and inspect a [`tiny_skia::Pixmap`]
/// without depending on it themselves.
pub use tiny_skia;

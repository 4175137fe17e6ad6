//! Rasterising a figure: colliders, strands, legends, and writing the PNG.

use std::path::Path;

use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, PixmapPaint, PremultipliedColorU8,
    Stroke, Transform,
};

use crate::camera::{Camera, Projected, axpy, cross, dot, normalise, sub};
use crate::colormap::{
    BACKGROUND_RGB, COLLIDER_OPACITY, COLLIDER_RGB, NEUTRAL_RGB, PINNED_RGB, SEPARATOR_RGB,
    STRAND_RGB, TEXT_RGB, residual_colour,
};
use crate::error::{RenderError, Result};
use crate::figure::{ColliderShape, Colouring, Figure, MAX_CAPTION_LINES, Panel};
use crate::layout::{Layout, PixelRect};
use crate::text::{draw_text, fit_text, text_width};

/// Renders `figure` to an opaque RGBA pixmap of `figure.width` x `figure.height`.
///
/// Validates the figure first ([`Figure::validate`]). The same figure always gives the same
/// pixels: nothing depends on time, threads or hash order.
pub fn render(figure: &Figure<'_>) -> Result<Pixmap> {
    figure.validate()?;
    let layout = figure.layout()?;
    let camera = Camera::for_figure(figure)?;
    let mut image = new_pixmap(layout.width(), layout.height())?;
    fill_rgb(&mut image, BACKGROUND_RGB);
    for panel in 1..layout.panel_count() {
        if let Some(rect) = layout.panel_rect(panel) {
            fill_rect_rgb(&mut image, PixelRect { width: 1, ..rect }, SEPARATOR_RGB);
        }
    }
    let (plot_width, plot_height) = layout.plot_size();
    for (index, panel) in figure.panels.iter().enumerate() {
        let plot = render_plot(figure, panel, &camera, plot_width, plot_height)?;
        if let Some(rect) = layout.plot_rect(index) {
            blit(&mut image, &plot, rect.x, rect.y);
        }
        draw_legend(&mut image, &layout, index, panel);
    }
    Ok(image)
}

/// Renders `figure` ([`render`]) with its panels wrapped into `rows` rows of equal length
/// (panel `i` in row `i / (panels / rows)`), left to right, top to bottom: every panel keeps
/// the one camera the whole figure frames, so the rows compare directly. The image is
/// `figure.width / rows` (rounded down to whole panels, the same margins) by
/// `rows · figure.height`. `rows` must divide the panel count.
pub fn render_rows(figure: &Figure<'_>, rows: usize) -> Result<Pixmap> {
    let wide = render(figure)?;
    let layout = figure.layout()?;
    let panels = layout.panel_count();
    let size_error = |message: String| RenderError::Size {
        width: u64::from(figure.width),
        height: u64::from(figure.height),
        message,
    };
    if rows == 0 || panels % rows != 0 {
        return Err(size_error(format!(
            "{panels} panels cannot be wrapped into {rows} equal rows"
        )));
    }
    let columns = panels / rows;
    let (Some(first), Some(last)) = (layout.panel_rect(0), layout.panel_rect(columns - 1)) else {
        return Err(size_error("no panel geometry".into()));
    };
    let row_width = last.x + last.width - first.x;
    let height = u32::try_from(rows)
        .ok()
        .and_then(|r| r.checked_mul(layout.height()))
        .ok_or_else(|| size_error(format!("{rows} rows are too tall")))?;
    let mut image = new_pixmap(row_width + 2 * first.x, height)?;
    fill_rgb(&mut image, BACKGROUND_RGB);
    for row in 0..rows {
        let Some(start) = layout.panel_rect(row * columns) else {
            continue;
        };
        let rect = tiny_skia::IntRect::from_xywh(start.x as i32, 0, row_width, layout.height())
            .ok_or_else(|| size_error("bad row rectangle".into()))?;
        let part = wide
            .clone_rect(rect)
            .ok_or_else(|| size_error("row outside the image".into()))?;
        blit(&mut image, &part, first.x, row as u32 * layout.height());
    }
    // A line between the rows, as between the panels.
    let full_width = image.width();
    for row in 1..rows {
        fill_rect_rgb(
            &mut image,
            PixelRect {
                x: 0,
                y: row as u32 * layout.height(),
                width: full_width,
                height: 1,
            },
            SEPARATOR_RGB,
        );
    }
    Ok(image)
}

/// [`render_rows`] written as a PNG to `path` atomically (see [`render_to_file`]).
pub fn render_rows_to_file(figure: &Figure<'_>, rows: usize, path: &Path) -> Result<()> {
    let bytes = render_rows(figure, rows)?
        .encode_png()
        .map_err(|e| RenderError::Png(e.to_string()))?;
    write_atomically(path, &bytes)
}

/// Renders `figure` ([`render`]) and encodes it as PNG bytes (deterministic).
pub fn render_png(figure: &Figure<'_>) -> Result<Vec<u8>> {
    render(figure)?
        .encode_png()
        .map_err(|e| RenderError::Png(e.to_string()))
}

/// Renders `figure` and writes it as a PNG to `path` atomically: the bytes go to a temporary
/// file in the same directory, which is renamed over `path` only once complete, so `path` is
/// never left half-written (nothing is written at all if rendering fails).
pub fn render_to_file(figure: &Figure<'_>, path: &Path) -> Result<()> {
    let bytes = render_png(figure)?;
    write_atomically(path, &bytes)
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    preload_groom::write_atomically(path, bytes).map_err(|e| match e {
        preload_groom::GroomError::Io { path, source } => RenderError::Io { path, source },
        other => RenderError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(other.to_string()),
        },
    })
}

fn new_pixmap(width: u32, height: u32) -> Result<Pixmap> {
    Pixmap::new(width, height).ok_or_else(|| RenderError::Size {
        width: u64::from(width),
        height: u64::from(height),
        message: "cannot allocate a pixmap of this size".to_string(),
    })
}

fn opaque(rgb: [u8; 3]) -> PremultipliedColorU8 {
    PremultipliedColorU8::from_rgba(rgb[0], rgb[1], rgb[2], 255)
        .unwrap_or(PremultipliedColorU8::TRANSPARENT)
}

fn fill_rgb(pixmap: &mut Pixmap, rgb: [u8; 3]) {
    let colour = opaque(rgb);
    pixmap.pixels_mut().fill(colour);
}

fn fill_rect_rgb(pixmap: &mut Pixmap, rect: PixelRect, rgb: [u8; 3]) {
    let colour = opaque(rgb);
    let width = pixmap.width();
    let height = pixmap.height();
    let pixels = pixmap.pixels_mut();
    for y in rect.y..(rect.y + rect.height).min(height) {
        for x in rect.x..(rect.x + rect.width).min(width) {
            pixels[(y * width + x) as usize] = colour;
        }
    }
}

/// Copies `source` into `target` with its top-left corner at (`x`, `y`), exactly.
fn blit(target: &mut Pixmap, source: &Pixmap, x: u32, y: u32) {
    let target_width = target.width() as usize;
    let source_width = source.width() as usize;
    let columns = source_width.min(target_width.saturating_sub(x as usize));
    let rows =
        (source.height() as usize).min((target.height() as usize).saturating_sub(y as usize));
    let source_pixels = source.pixels();
    let target_pixels = target.pixels_mut();
    for row in 0..rows {
        let from = row * source_width;
        let to = (y as usize + row) * target_width + x as usize;
        target_pixels[to..to + columns].copy_from_slice(&source_pixels[from..from + columns]);
    }
}

fn paint_of(rgb: [u8; 3]) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(rgb[0], rgb[1], rgb[2], 255);
    paint.anti_alias = true;
    paint
}

fn shade(rgb: [u8; 3], factor: f64) -> [u8; 3] {
    rgb.map(|c| (f64::from(c) * factor).round().clamp(0.0, 255.0) as u8)
}

/// One panel's plot: background, the collider layer, then the strands.
fn render_plot(
    figure: &Figure<'_>,
    panel: &Panel<'_>,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Result<Pixmap> {
    let mut plot = new_pixmap(width, height)?;
    fill_rgb(&mut plot, BACKGROUND_RGB);
    if !figure.colliders.is_empty() {
        // Colliders are drawn opaque on their own layer and composited once, so that
        // overlapping parts (capsule ends, mesh triangles) do not stack their translucency.
        let mut layer = new_pixmap(width, height)?;
        for collider in &figure.colliders {
            draw_collider(&mut layer, collider, camera);
        }
        plot.draw_pixmap(
            0,
            0,
            layer.as_ref(),
            &PixmapPaint {
                opacity: COLLIDER_OPACITY,
                ..PixmapPaint::default()
            },
            Transform::identity(),
            None,
        );
    }
    draw_strands(&mut plot, panel, camera, figure.strand_width_px as f32);
    Ok(plot)
}

fn fill_disc(pixmap: &mut Pixmap, centre: Projected, radius: f64, rgb: [u8; 3]) {
    if let Some(path) = PathBuilder::from_circle(centre.x as f32, centre.y as f32, radius as f32) {
        pixmap.fill_path(
            &path,
            &paint_of(rgb),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

/// A sphere or capsule as the union of discs at its ends and the band between them; drawn
/// first one pixel larger in a darker tone, so that the union gets a clean outline.
fn draw_round_shape(layer: &mut Pixmap, ends: &[(Projected, f64)]) {
    for (grow, rgb) in [(1.0, shade(COLLIDER_RGB, 0.6)), (0.0, COLLIDER_RGB)] {
        for &(centre, radius) in ends {
            fill_disc(layer, centre, radius + grow, rgb);
        }
        if let [(a, ra), (b, rb)] = ends {
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            let length = (dx * dx + dy * dy).sqrt();
            if length > 1e-9 {
                let (nx, ny) = (-dy / length, dx / length);
                let (ra, rb) = (ra + grow, rb + grow);
                let mut builder = PathBuilder::new();
                builder.move_to((a.x + nx * ra) as f32, (a.y + ny * ra) as f32);
                builder.line_to((b.x + nx * rb) as f32, (b.y + ny * rb) as f32);
                builder.line_to((b.x - nx * rb) as f32, (b.y - ny * rb) as f32);
                builder.line_to((a.x - nx * ra) as f32, (a.y - ny * ra) as f32);
                builder.close();
                if let Some(path) = builder.finish() {
                    layer.fill_path(
                        &path,
                        &paint_of(rgb),
                        FillRule::Winding,
                        Transform::identity(),
                        None,
                    );
                }
            }
        }
    }
}

fn draw_collider(layer: &mut Pixmap, collider: &ColliderShape, camera: &Camera) {
    let ball = |centre: [f64; 3], radius: f64| {
        camera
            .project(centre)
            .map(|p| (p, radius * camera.pixels_per_unit_at(p.depth)))
    };
    match collider {
        ColliderShape::Sphere { center, radius } => {
            if let Some(end) = ball(*center, *radius) {
                draw_round_shape(layer, &[end]);
            }
        }
        ColliderShape::Capsule { a, b, radius } => {
            if let (Some(ea), Some(eb)) = (ball(*a, *radius), ball(*b, *radius)) {
                draw_round_shape(layer, &[ea, eb]);
            }
        }
        ColliderShape::Plane { point, normal } => draw_plane(layer, *point, *normal, camera),
        ColliderShape::Mesh {
            vertices,
            triangles,
        } => draw_mesh(layer, vertices, triangles, camera),
    }
}

/// A square patch of the plane around the scene centre's foot point, filled and outlined (the
/// outline keeps an edge-on plane visible as a line).
fn draw_plane(layer: &mut Pixmap, point: [f64; 3], normal: [f64; 3], camera: &Camera) {
    let n = normalise(normal);
    let centre = camera.scene_center();
    let foot = axpy(centre, -dot(sub(centre, point), n), n);
    // Any vector not parallel to n gives a tangent basis.
    let helper = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let t1 = normalise(cross(n, helper));
    let t2 = cross(n, t1);
    let half = 1.2 * camera.scene_radius();
    let corners = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
        .map(|(a, b)| camera.project(axpy(axpy(foot, a * half, t1), b * half, t2)));
    let mut builder = PathBuilder::new();
    for (i, corner) in corners.iter().enumerate() {
        let Some(c) = corner else { return };
        if i == 0 {
            builder.move_to(c.x as f32, c.y as f32);
        } else {
            builder.line_to(c.x as f32, c.y as f32);
        }
    }
    builder.close();
    let Some(path) = builder.finish() else { return };
    layer.fill_path(
        &path,
        &paint_of(COLLIDER_RGB),
        FillRule::Winding,
        Transform::identity(),
        None,
    );
    let stroke = Stroke {
        width: 1.5,
        ..Stroke::default()
    };
    layer.stroke_path(
        &path,
        &paint_of(shade(COLLIDER_RGB, 0.6)),
        &stroke,
        Transform::identity(),
        None,
    );
}

/// A mesh: its silhouette in a mid tone (so that anti-aliased seams between triangles never
/// show the background), then every triangle back to front, shaded by a head-light.
fn draw_mesh(layer: &mut Pixmap, vertices: &[[f64; 3]], triangles: &[[usize; 3]], camera: &Camera) {
    let projected: Vec<Option<Projected>> = vertices.iter().map(|&v| camera.project(v)).collect();
    struct Face {
        corners: [Projected; 3],
        depth: f64,
        rgb: [u8; 3],
    }
    let mut faces = Vec::with_capacity(triangles.len());
    for tri in triangles {
        let (Some(a), Some(b), Some(c)) = (
            projected.get(tri[0]).copied().flatten(),
            projected.get(tri[1]).copied().flatten(),
            projected.get(tri[2]).copied().flatten(),
        ) else {
            continue;
        };
        let area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        if area2.abs() < 1e-6 {
            continue;
        }
        let [pa, pb, pc] = tri.map(|i| vertices[i]);
        let normal = normalise(cross(sub(pb, pa), sub(pc, pa)));
        let centroid = [0, 1, 2].map(|k| (pa[k] + pb[k] + pc[k]) / 3.0);
        let facing = dot(normal, camera.toward_viewer_from(centroid)).abs();
        // Counter-clockwise on screen for every face, so that the union fills with no holes.
        let corners = if area2 > 0.0 { [a, b, c] } else { [a, c, b] };
        faces.push(Face {
            corners,
            depth: (a.depth + b.depth + c.depth) / 3.0,
            rgb: shade(COLLIDER_RGB, 0.45 + 0.55 * facing),
        });
    }
    if faces.is_empty() {
        return;
    }
    let triangle_path = |corners: &[Projected; 3], builder: &mut PathBuilder| {
        builder.move_to(corners[0].x as f32, corners[0].y as f32);
        builder.line_to(corners[1].x as f32, corners[1].y as f32);
        builder.line_to(corners[2].x as f32, corners[2].y as f32);
        builder.close();
    };
    let mut silhouette = PathBuilder::new();
    for face in &faces {
        triangle_path(&face.corners, &mut silhouette);
    }
    if let Some(path) = silhouette.finish() {
        layer.fill_path(
            &path,
            &paint_of(shade(COLLIDER_RGB, 0.7)),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    // Far first; ties keep the mesh order, so the result is deterministic.
    let mut order: Vec<usize> = (0..faces.len()).collect();
    order.sort_by(|&i, &j| faces[j].depth.total_cmp(&faces[i].depth).then(i.cmp(&j)));
    for i in order {
        let mut builder = PathBuilder::new();
        triangle_path(&faces[i].corners, &mut builder);
        if let Some(path) = builder.finish() {
            layer.fill_path(
                &path,
                &paint_of(faces[i].rgb),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }
}

/// The colour of each segment of strand `range`.
fn segment_colours(
    panel: &Panel<'_>,
    range: std::ops::Range<usize>,
    scale_max: f64,
) -> Vec<[u8; 3]> {
    let segments = range.start..range.end.saturating_sub(1);
    match &panel.colouring {
        Colouring::Uniform => segments.map(|_| STRAND_RGB).collect(),
        Colouring::ByResidual { values, .. } => segments
            .map(|i| residual_colour(0.5 * (values[i] + values[i + 1]), scale_max))
            .collect(),
        Colouring::ByPinned => {
            let pinned = |i: usize| panel.groom.pinned.as_ref().is_some_and(|p| p[i]);
            segments
                .map(|i| {
                    if pinned(i) && pinned(i + 1) {
                        PINNED_RGB
                    } else {
                        NEUTRAL_RGB
                    }
                })
                .collect()
        }
    }
}

/// The top of a residual panel's colour scale: the given maximum, else the largest value
/// (0 when all are 0, in which case everything takes the bottom colour).
fn residual_scale_max(colouring: &Colouring) -> f64 {
    match colouring {
        Colouring::ByResidual {
            scale_max: Some(max),
            ..
        } => *max,
        Colouring::ByResidual {
            values,
            scale_max: None,
        } => values.iter().copied().fold(0.0, f64::max),
        _ => 0.0,
    }
}

/// Strands back to front (by mean depth), each as runs of equally coloured segments, one
/// anti-aliased round-joined stroke per run; then dots on pinned vertices when colouring by pins.
fn draw_strands(plot: &mut Pixmap, panel: &Panel<'_>, camera: &Camera, width: f32) {
    let groom = panel.groom;
    let scale_max = residual_scale_max(&panel.colouring);
    let ranges = groom.strand_ranges();
    let projected: Vec<Option<Projected>> =
        groom.points.iter().map(|&p| camera.project(p)).collect();
    let depths: Vec<f64> = ranges
        .iter()
        .map(|r| {
            let (sum, count) = projected[r.clone()]
                .iter()
                .flatten()
                .fold((0.0, 0usize), |(s, n), p| (s + p.depth, n + 1));
            if count == 0 { 0.0 } else { sum / count as f64 }
        })
        .collect();
    let mut order: Vec<usize> = (0..ranges.len()).collect();
    order.sort_by(|&i, &j| depths[j].total_cmp(&depths[i]).then(i.cmp(&j)));
    let stroke = Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    };
    for strand in order {
        let range = ranges[strand].clone();
        if range.len() == 1 {
            if let Some(p) = projected[range.start] {
                fill_disc(
                    plot,
                    p,
                    f64::from(width).max(1.5) * 0.5,
                    segment_rgb_single(panel),
                );
            }
            continue;
        }
        let colours = segment_colours(panel, range.clone(), scale_max);
        let mut run_start = 0;
        while run_start < colours.len() {
            let rgb = colours[run_start];
            let mut run_end = run_start + 1;
            while run_end < colours.len() && colours[run_end] == rgb {
                run_end += 1;
            }
            // Segments run_start..run_end join vertices run_start..=run_end of the strand.
            stroke_polyline(
                plot,
                &projected[range.start + run_start..=range.start + run_end],
                rgb,
                &stroke,
            );
            run_start = run_end;
        }
    }
    if matches!(panel.colouring, Colouring::ByPinned)
        && let Some(pinned) = &groom.pinned
    {
        let radius = (f64::from(width) * 1.2).max(1.5);
        for (p, _) in projected.iter().zip(pinned).filter(|(_, pin)| **pin) {
            if let Some(p) = p {
                fill_disc(plot, *p, radius, PINNED_RGB);
            }
        }
    }
}

fn segment_rgb_single(panel: &Panel<'_>) -> [u8; 3] {
    match panel.colouring {
        Colouring::ByPinned => NEUTRAL_RGB,
        _ => STRAND_RGB,
    }
}

/// Strokes a polyline; a vertex that could not be projected breaks it. A piece seen end-on
/// (all its points within a hundredth of a pixel) is drawn as a dot of the stroke's width, as
/// a strand pointing at the viewer looks.
fn stroke_polyline(plot: &mut Pixmap, points: &[Option<Projected>], rgb: [u8; 3], stroke: &Stroke) {
    for piece in points.split(Option::is_none) {
        let piece: Vec<Projected> = piece.iter().flatten().copied().collect();
        let Some(first) = piece.first() else { continue };
        let end_on = piece
            .iter()
            .all(|p| (p.x - first.x).abs() < 0.01 && (p.y - first.y).abs() < 0.01);
        if end_on {
            fill_disc(plot, *first, 0.5 * f64::from(stroke.width), rgb);
            continue;
        }
        let mut builder = PathBuilder::new();
        builder.move_to(first.x as f32, first.y as f32);
        for p in &piece[1..] {
            builder.line_to(p.x as f32, p.y as f32);
        }
        if let Some(path) = builder.finish() {
            plot.stroke_path(&path, &paint_of(rgb), stroke, Transform::identity(), None);
        }
    }
}

/// Formats a colour-bar end value: three significant digits in scientific notation.
pub fn format_scale_value(value: f64) -> String {
    if value == 0.0 {
        "0".to_string()
    } else {
        format!("{value:.2e}")
    }
}

fn draw_legend(image: &mut Pixmap, layout: &Layout, index: usize, panel: &Panel<'_>) {
    let (Some(scale), Some(header), Some(footer)) = (
        layout.text_scale(),
        layout.header_rect(index),
        layout.footer_rect(index),
    ) else {
        return;
    };
    let pad = layout.pad();
    let line = layout.line_height();
    let text_room = header.width.saturating_sub(2 * pad);
    let left = i64::from(header.x + pad);
    draw_text(
        image,
        &fit_text(&panel.title, scale, text_room),
        left,
        i64::from(header.y + pad),
        scale,
        TEXT_RGB,
    );
    let top = footer.y + pad;
    for (i, caption) in panel.captions.iter().take(MAX_CAPTION_LINES).enumerate() {
        draw_text(
            image,
            &fit_text(caption, scale, text_room),
            left,
            i64::from(top + i as u32 * line),
            scale,
            TEXT_RGB,
        );
    }
    if let Colouring::ByResidual { .. } = panel.colouring {
        let max = residual_scale_max(&panel.colouring);
        let y = top + MAX_CAPTION_LINES as u32 * line;
        let low = "0 ";
        let high = format!(" {}", format_scale_value(max));
        let bar_x = header.x + pad + text_width(low, scale);
        let bar_width = text_room
            .saturating_sub(text_width(low, scale))
            .saturating_sub(text_width(&high, scale));
        if bar_width < 16 {
            return;
        }
        draw_text(image, low, left, i64::from(y), scale, TEXT_RGB);
        draw_text(
            image,
            &high,
            i64::from(bar_x + bar_width),
            i64::from(y),
            scale,
            TEXT_RGB,
        );
        for column in 0..bar_width {
            let t = f64::from(column) / f64::from(bar_width - 1);
            let rgb = residual_colour(t, 1.0);
            fill_rect_rgb(
                image,
                PixelRect {
                    x: bar_x + column,
                    y,
                    width: 1,
                    height: 8 * scale,
                },
                rgb,
            );
        }
    }
}

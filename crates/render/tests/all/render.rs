//! What rendered figures show, checked by pixel statistics.

use preload_groom::{Groom, UpAxis};
use preload_render::tiny_skia::Pixmap;
use preload_render::{
    Camera, ColliderShape, Colouring, Figure, Layout, Panel, View, ink_centroid, load_png,
    panel_difference, panel_stats, render, render_png, render_to_file, residual_colour,
    stats::is_ink,
};

/// Horizontal strands along +X at heights 0, 0.25, ..., each of `vertices` points over length 1.
fn combed(strands: usize, vertices: usize) -> Groom {
    let mut points = Vec::new();
    for s in 0..strands {
        for i in 0..vertices {
            let x = i as f64 / (vertices - 1) as f64;
            points.push([x, 0.25 * s as f64, 0.0]);
        }
    }
    Groom::from_curves(vec![vertices; strands], points)
}

/// Strands curving in all three axes, so that every view sees them spread out.
fn wavy(strands: usize, vertices: usize) -> Groom {
    let mut points = Vec::new();
    for s in 0..strands {
        for i in 0..vertices {
            let t = i as f64 / (vertices - 1) as f64;
            let phase = s as f64;
            points.push([
                t + 0.1 * (5.0 * t + phase).sin(),
                0.25 * phase - 0.3 * t * t,
                0.4 * (3.0 * t + phase).sin(),
            ]);
        }
    }
    Groom::from_curves(vec![vertices; strands], points)
}

/// The same strands with each vertex lowered by `amount * x^2` (a cantilever's droop).
fn sagged(groom: &Groom, amount: f64) -> Groom {
    let mut out = groom.clone();
    for p in &mut out.points {
        p[1] -= amount * p[0] * p[0];
    }
    out
}

fn pixel(pixmap: &Pixmap, x: u32, y: u32) -> preload_render::tiny_skia::PremultipliedColorU8 {
    pixmap.pixel(x, y).unwrap()
}

/// Distance from (px, py) to the segment a-b, in pixels.
fn distance_to_segment(px: f64, py: f64, a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let length2 = dx * dx + dy * dy;
    let t = if length2 > 0.0 {
        (((px - a.0) * dx + (py - a.1) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (cx, cy) = (a.0 + t * dx, a.1 + t * dy);
    ((px - cx).powi(2) + (py - cy).powi(2)).sqrt()
}

#[test]
fn image_size_is_the_whole_figure_size() {
    let groom = combed(3, 8);
    for (width, height, panels) in [(64, 64, 1), (300, 200, 3), (1001, 333, 2), (640, 480, 1)] {
        let figure = Figure::new(vec![Panel::new("g", &groom); panels], width, height);
        let image = render(&figure).unwrap();
        assert_eq!((image.width(), image.height()), (width, height));
        let layout = figure.layout().unwrap();
        // Panels tile the image without overlap and leave under one pixel per panel unused.
        let rects: Vec<_> = (0..panels).map(|i| layout.panel_rect(i).unwrap()).collect();
        for pair in rects.windows(2) {
            assert_eq!(pair[0].x + pair[0].width, pair[1].x);
        }
        let used: u32 = rects.iter().map(|r| r.width).sum();
        assert!(width - used < panels as u32);
        assert!(layout.panel_rect(panels).is_none());
    }
}

#[test]
fn ink_lies_on_the_strands_and_background_elsewhere() {
    // A zig-zag strand and a diagonal one, so that both directions and joints are covered.
    let groom = Groom::from_curves(
        vec![5, 2],
        vec![
            [0.0, 0.0, 0.0],
            [0.3, 0.5, 0.0],
            [0.6, 0.1, 0.0],
            [0.8, 0.9, 0.0],
            [1.0, 0.4, 0.0],
            [0.0, 1.0, 0.0],
            [0.4, 0.7, 0.0],
        ],
    );
    let figure = Figure::new(vec![Panel::new("zigzag", &groom)], 240, 240);
    let image = render(&figure).unwrap();
    let layout = figure.layout().unwrap();
    let camera = Camera::for_figure(&figure).unwrap();
    let plot = layout.plot_rect(0).unwrap();
    let mut segments = Vec::new();
    for range in groom.strand_ranges() {
        for i in range.start..range.end - 1 {
            let a = camera.project(groom.points[i]).unwrap();
            let b = camera.project(groom.points[i + 1]).unwrap();
            segments.push(((a.x, a.y), (b.x, b.y)));
        }
    }
    let (mut near_checked, mut far_checked) = (0, 0);
    for y in 0..plot.height {
        for x in 0..plot.width {
            let (cx, cy) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
            let distance = segments
                .iter()
                .map(|&(a, b)| distance_to_segment(cx, cy, a, b))
                .fold(f64::INFINITY, f64::min);
            let ink = is_ink(pixel(&image, plot.x + x, plot.y + y));
            if distance < 0.25 {
                assert!(
                    ink,
                    "no ink at plot ({x}, {y}), {distance:.2} px from a strand"
                );
                near_checked += 1;
            } else if distance > 2.0 {
                assert!(
                    !ink,
                    "ink at plot ({x}, {y}), {distance:.2} px from every strand"
                );
                far_checked += 1;
            }
        }
    }
    assert!(
        near_checked > 200,
        "only {near_checked} pixels on the strands"
    );
    assert!(
        far_checked > 30_000,
        "only {far_checked} pixels away from them"
    );
    // The framing uses the plot: the ink spans most of it, inside the margins.
    let stats = panel_stats(&image, &layout, 0).unwrap();
    let bounds = stats.ink_bounds.unwrap();
    assert!(bounds.x >= 4 && bounds.y >= 4);
    assert!(bounds.x + bounds.width <= plot.width - 4);
    let filled = (f64::from(bounds.width) / f64::from(plot.width))
        .max(f64::from(bounds.height) / f64::from(plot.height));
    assert!(
        filled > 0.85,
        "the strands fill only {filled:.2} of the plot"
    );
}

#[test]
fn panels_of_the_same_groom_are_pixel_identical() {
    let groom = wavy(4, 10);
    let copy = groom.clone();
    for view in View::ALL {
        let mut figure = Figure::new(
            vec![
                Panel::new("first", &groom).with_caption("one caption"),
                Panel::new("second, another title", &copy),
                Panel::new("third", &groom)
                    .with_caption("a")
                    .with_caption("b"),
            ],
            3 * 150,
            260,
        );
        figure.view = view;
        let image = render(&figure).unwrap();
        let layout = figure.layout().unwrap();
        for other in [1, 2] {
            let diff = panel_difference(&image, 0, &image, other, &layout).unwrap();
            assert_eq!(diff.max_channel_difference, 0, "{view}: panel {other}");
            assert!(diff.ink_a > 100, "{view}: no strands drawn");
            assert_eq!(diff.ink_overlap, 1.0);
        }
    }
}

#[test]
fn a_sagged_groom_differs_where_it_sags() {
    let groom = combed(3, 12);
    let droop = sagged(&groom, 0.4);
    let figure = Figure::new(
        vec![Panel::new("groom", &groom), Panel::new("sagged", &droop)],
        2 * 200,
        240,
    );
    let image = render(&figure).unwrap();
    let layout = figure.layout().unwrap();
    let straight = panel_stats(&image, &layout, 0).unwrap();
    let sag = panel_stats(&image, &layout, 1).unwrap();
    let camera = Camera::for_figure(&figure).unwrap();
    // tiny-skia draws strokes of up to one pixel as anti-aliased hairlines, which lay one
    // pixel of coverage per step along the major axis: each panel's centroid is the mean of its
    // projected strands weighted by max(|dx|, |dy|) per segment.
    let expected_centroid = |groom: &Groom| {
        let (mut sx, mut sy, mut total) = (0.0, 0.0, 0.0);
        for range in groom.strand_ranges() {
            for i in range.start..range.end - 1 {
                let a = camera.project(groom.points[i]).unwrap();
                let b = camera.project(groom.points[i + 1]).unwrap();
                let length = (b.x - a.x).abs().max((b.y - a.y).abs());
                sx += length * 0.5 * (a.x + b.x);
                sy += length * 0.5 * (a.y + b.y);
                total += length;
            }
        }
        (sx / total, sy / total)
    };
    for (stats, groom) in [(&straight, &groom), (&sag, &droop)] {
        let (ex, ey) = expected_centroid(groom);
        let (mx, my) = stats.centroid.unwrap();
        assert!(
            (mx - ex).abs() < 1.0 && (my - ey).abs() < 1.0,
            "centroid ({mx:.2}, {my:.2}), expected ({ex:.2}, {ey:.2})"
        );
    }
    let (sx, sy) = straight.centroid.unwrap();
    let (dx, dy) = sag.centroid.unwrap();
    // The droop moves the ink down by about 0.4 * mean(x^2) = 0.13 units: many pixels.
    assert!(dy - sy > 15.0, "centroid moved down only {:.1} px", dy - sy);
    assert!(
        (dx - sx).abs() < 1.0,
        "centroid moved sideways {:.1} px",
        dx - sx
    );
    // Roots agree (same ink at the left edge), tips do not.
    let diff = panel_difference(&image, 0, &image, 1, &layout).unwrap();
    // Only the root ends, where the droop is under a pixel, share ink.
    assert!(diff.ink_overlap < 0.3, "overlap {:.3}", diff.ink_overlap);
    assert!(diff.ink_overlap > 0.02, "overlap {:.3}", diff.ink_overlap);
    let root = camera.project(groom.points[0]).unwrap();
    let tip = camera.project(groom.points[11]).unwrap();
    let plot_a = layout.plot_rect(0).unwrap();
    let plot_b = layout.plot_rect(1).unwrap();
    let at = |rect: preload_render::PixelRect, x: f64, y: f64| {
        is_ink(pixel(&image, rect.x + x as u32, rect.y + y as u32))
    };
    assert!(at(plot_a, root.x + 1.0, root.y) && at(plot_b, root.x + 1.0, root.y));
    assert!(at(plot_a, tip.x - 1.0, tip.y) && !at(plot_b, tip.x - 1.0, tip.y));
    // The centroid helper agrees with the stats.
    assert_eq!(ink_centroid(&image, &layout, 1).unwrap(), Some((dx, dy)));
}

#[test]
fn residual_colouring_changes_the_colour_and_adds_a_colour_bar() {
    let groom = combed(4, 10);
    let n = groom.vertex_count();
    let low = Colouring::ByResidual {
        values: vec![0.0; n],
        scale_max: Some(1.0),
    };
    let high = Colouring::ByResidual {
        values: vec![2.0; n],
        scale_max: Some(1.0),
    };
    let figure = Figure::new(
        vec![
            Panel::new("uniform", &groom),
            Panel::new("low", &groom).with_colouring(low),
            Panel::new("high", &groom).with_colouring(high),
        ],
        3 * 200,
        240,
    );
    let image = render(&figure).unwrap();
    let layout = figure.layout().unwrap();
    let mean = |panel| {
        panel_stats(&image, &layout, panel)
            .unwrap()
            .mean_ink_rgb
            .unwrap()
    };
    let colour_distance = |a: [f64; 3], b: [u8; 3]| {
        (0..3)
            .map(|k| (a[k] - f64::from(b[k])).abs())
            .fold(0.0, f64::max)
    };
    // Anti-aliased edges pull the mean towards white, so compare the darkest-channel structure:
    // the strands' own colour must be much closer to the expected one than to the others.
    let (uniform, zero, saturated) = (mean(0), mean(1), mean(2));
    let bottom = residual_colour(0.0, 1.0);
    let top = residual_colour(1.0, 1.0);
    assert!(colour_distance(zero, bottom) < colour_distance(zero, top));
    assert!(colour_distance(saturated, top) < colour_distance(saturated, bottom));
    assert!(saturated[1] > zero[1] + 60.0, "{saturated:?} vs {zero:?}");
    assert!(colour_distance(uniform, preload_render::STRAND_RGB) < colour_distance(uniform, top));
    // A colour bar sits in the footer of residual panels only: its row holds both ends of the
    // map.
    let line = layout.line_height();
    for panel in 0..3 {
        let footer = layout.footer_rect(panel).unwrap();
        let bar_y = footer.y + layout.pad() + 4 * line + 2;
        let has = |rgb: [u8; 3]| {
            (footer.x..footer.x + footer.width).any(|x| {
                let c = pixel(&image, x, bar_y).demultiply();
                [c.red(), c.green(), c.blue()]
                    .iter()
                    .zip(rgb)
                    .all(|(&a, b)| a.abs_diff(b) <= 2)
            })
        };
        let is_bar = has(residual_colour(0.0, 1.0)) && has(residual_colour(1.0, 1.0));
        assert_eq!(is_bar, panel > 0, "panel {panel}");
    }
}

#[test]
fn pinned_colouring_marks_pinned_vertices_red() {
    let mut groom = combed(3, 10);
    let figure_of = |groom: &Groom| {
        let layout = Layout::new(200, 200, 1).unwrap();
        let figure = Figure::new(
            vec![Panel::new("pins", groom).with_colouring(Colouring::ByPinned)],
            200,
            200,
        );
        let image = render(&figure).unwrap();
        panel_stats(&image, &layout, 0)
            .unwrap()
            .mean_ink_rgb
            .unwrap()
    };
    let none = figure_of(&groom);
    groom.pinned = Some(vec![true; groom.vertex_count()]);
    let all = figure_of(&groom);
    assert!(
        none[0] - none[2] < 10.0,
        "unpinned should be grey: {none:?}"
    );
    assert!(
        all[0] > all[1] + 60.0 && all[0] > all[2] + 60.0,
        "pinned should be red: {all:?}"
    );
}

#[test]
fn colliders_are_drawn_translucent_behind_the_strands() {
    let groom = combed(1, 4);
    let layout = Layout::new(200, 200, 1).unwrap();
    let plot = layout.plot_rect(0).unwrap();
    let colliders = [
        ColliderShape::Sphere {
            center: [0.5, -1.0, 0.0],
            radius: 0.3,
        },
        ColliderShape::Capsule {
            a: [0.0, -2.0, 0.0],
            b: [1.0, -2.0, 0.0],
            radius: 0.2,
        },
        ColliderShape::Mesh {
            vertices: vec![[0.2, -3.0, 0.0], [0.8, -3.0, 0.0], [0.5, -2.6, 0.0]],
            triangles: vec![[0, 1, 2]],
        },
        // Seen edge-on from the front: drawn as a line at y = -2.4.
        ColliderShape::Plane {
            point: [0.0, -2.4, 0.0],
            normal: [0.0, 1.0, 0.0],
        },
    ];
    let mut figure = Figure::new(vec![Panel::new("colliders", &groom)], 200, 200);
    figure.colliders = colliders.to_vec();
    let camera = Camera::for_figure(&figure).unwrap();
    let with = render(&figure).unwrap();
    figure.colliders.clear();
    let without = render(&figure).unwrap();
    let probes = [
        [0.5, -1.0, 0.0],
        [0.1, -2.0, 0.0],
        [0.9, -2.05, 0.0],
        [0.5, -2.85, 0.0],
        [0.5, -2.4, 0.0],
    ];
    for p in probes {
        let q = camera.project(p).unwrap();
        let (x, y) = (plot.x + q.x as u32, plot.y + q.y as u32);
        let c = pixel(&with, x, y).demultiply();
        assert!(is_ink(pixel(&with, x, y)), "no collider at {p:?}");
        // Translucent: lighter than the strands, bluish like the collider colour.
        assert!(c.red() > 150 && c.blue() > c.red(), "{p:?}: {c:?}");
        assert!(
            !is_ink(pixel(&without, x, y)),
            "ink without colliders at {p:?}"
        );
    }
    // The framing includes the bounded colliders (sphere, capsule, mesh) on the same camera.
    assert!(camera.project([0.5, -3.0, 0.0]).unwrap().y < f64::from(plot.height));
}

#[test]
fn views_and_up_axes_put_the_groom_where_documented() {
    // One strand along +X (right), one along up, one along front; Y-up and the same in Z-up.
    let strands = |up: [f64; 3], front: [f64; 3]| {
        let mut points = Vec::new();
        for d in [[1.0, 0.0, 0.0], up, front] {
            for i in 0..5 {
                let t = f64::from(i) / 4.0;
                points.push([d[0] * t, d[1] * t, d[2] * t]);
            }
        }
        points
    };
    let mut y_up = Groom::from_curves(vec![5; 3], strands([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]));
    y_up.up_axis = UpAxis::Y;
    let mut z_up = Groom::from_curves(vec![5; 3], strands([0.0, 0.0, 1.0], [0.0, -1.0, 0.0]));
    z_up.up_axis = UpAxis::Z;
    for groom in [&y_up, &z_up] {
        let up = groom.points[9];
        let front = groom.points[14];
        let right = groom.points[4];
        let origin = groom.points[0];
        let at = |view| {
            let mut figure = Figure::new(vec![Panel::new("axes", groom)], 200, 200);
            figure.view = view;
            let camera = Camera::for_figure(&figure).unwrap();
            move |p: [f64; 3]| {
                let o = camera.project(origin).unwrap();
                let q = camera.project(p).unwrap();
                (q.x - o.x, q.y - o.y)
            }
        };
        let front_view = at(View::Front);
        assert!(front_view(right).0 > 10.0, "front: right goes right");
        assert!(front_view(up).1 < -10.0, "front: up goes up");
        assert!(front_view(front).0.abs() < 1e-9 && front_view(front).1.abs() < 1e-9);
        let side = at(View::Side);
        assert!(side(front).0 < -10.0, "side: front goes left");
        assert!(side(up).1 < -10.0, "side: up goes up");
        let top = at(View::Top);
        assert!(top(right).0 > 10.0, "top: right goes right");
        assert!(top(front).1 > 10.0, "top: front goes down");
        let persp = at(View::Persp);
        assert!(persp(up).1 < -10.0, "persp: up goes up");
        assert!(
            persp(right).0 > 5.0 && persp(front).0 < -5.0,
            "persp: seen from front-right"
        );
    }
}

#[test]
fn output_is_deterministic_and_written_atomically() {
    let groom = sagged(&combed(5, 16), 0.3);
    let n = groom.vertex_count();
    let values: Vec<f64> = (0..n).map(|i| i as f64 / n as f64).collect();
    let mut figure = Figure::new(
        vec![
            Panel::new("a", &groom).with_colouring(Colouring::ByResidual {
                values,
                scale_max: None,
            }),
            Panel::new("b", &groom).with_caption("max residual 3.1e-6 L"),
        ],
        400,
        300,
    );
    figure.view = View::Persp;
    figure.colliders = vec![ColliderShape::Sphere {
        center: [0.5, -0.5, 0.0],
        radius: 0.3,
    }];
    let first = render_png(&figure).unwrap();
    let second = render_png(&figure).unwrap();
    assert_eq!(first, second);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("figure.png");
    std::fs::write(&path, b"old contents").unwrap();
    render_to_file(&figure, &path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), first);
    let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(entries.len(), 1, "a temporary file was left behind");
    let loaded = load_png(&path).unwrap();
    assert_eq!(loaded.data(), render(&figure).unwrap().data());

    // A failing render leaves the old file untouched.
    figure.width = 10;
    assert!(render_to_file(&figure, &path).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), first);
}

#[test]
fn legends_hold_title_and_captions_but_are_not_measured() {
    let groom = combed(2, 6);
    let figure = Figure::new(
        vec![
            Panel::new(
                "a title that is far too long to fit in a narrow panel",
                &groom,
            )
            .with_caption("max residual 3.1e-6 L"),
            Panel::new("", &groom),
        ],
        2 * 160,
        240,
    );
    let image = render(&figure).unwrap();
    let layout = figure.layout().unwrap();
    let ink_in = |rect: preload_render::PixelRect| {
        (rect.y..rect.y + rect.height)
            .flat_map(|y| (rect.x..rect.x + rect.width).map(move |x| (x, y)))
            .filter(|&(x, y)| is_ink(pixel(&image, x, y)))
            .count()
    };
    // Column 0 of every panel after the first is the separator line.
    let inside = |rect: preload_render::PixelRect| preload_render::PixelRect {
        x: rect.x + 1,
        width: rect.width - 1,
        ..rect
    };
    let header = layout.header_rect(0).unwrap();
    assert!(ink_in(header) > 50, "title not drawn");
    assert_eq!(
        ink_in(inside(layout.header_rect(1).unwrap())),
        0,
        "empty title drew ink"
    );
    assert!(
        ink_in(layout.footer_rect(0).unwrap()) > 50,
        "caption not drawn"
    );
    assert_eq!(
        ink_in(inside(layout.footer_rect(1).unwrap())),
        0,
        "no caption drew ink"
    );
    // A long title is cut to the panel, not spilled into the next one.
    let title_right = (header.x..header.x + header.width)
        .rev()
        .find(|&x| (header.y..header.y + header.height).any(|y| is_ink(pixel(&image, x, y))))
        .unwrap();
    assert!(title_right < header.x + header.width - layout.pad());
    // Legends differ but the plots are identical.
    let diff = panel_difference(&image, 0, &image, 1, &layout).unwrap();
    assert_eq!(diff.max_channel_difference, 0);
}

#[test]
fn small_images_drop_the_legend_and_keep_the_plot() {
    let groom = combed(2, 6);
    let figure = Figure::new(
        vec![Panel::new("title", &groom).with_caption("c")],
        100,
        100,
    );
    let layout = figure.layout().unwrap();
    assert!(layout.text_scale().is_none() && layout.header_rect(0).is_none());
    let image = render(&figure).unwrap();
    let stats = panel_stats(&image, &layout, 0).unwrap();
    assert!(stats.ink_pixels > 50);
    let big = Layout::new(1800, 720, 3).unwrap();
    assert_eq!(big.text_scale(), Some(2));
    assert_eq!(Layout::new(900, 300, 3).unwrap().text_scale(), Some(1));
}

#[test]
fn nearer_strands_are_drawn_over_farther_ones() {
    // A red (pinned) strand in front, crossing a grey one behind it; listed behind first, so
    // drawing in file order would put the grey one on top.
    let mut groom = Groom::from_curves(
        vec![2, 2],
        vec![
            [-1.0, 0.0, -1.0],
            [1.0, 0.0, -1.0],
            [0.0, -1.0, 1.0],
            [0.0, 1.0, 1.0],
        ],
    );
    groom.pinned = Some(vec![false, false, true, true]);
    let mut figure = Figure::new(
        vec![Panel::new("crossing", &groom).with_colouring(Colouring::ByPinned)],
        200,
        200,
    );
    figure.strand_width_px = 3.0;
    let camera = Camera::for_figure(&figure).unwrap();
    let plot = figure.layout().unwrap().plot_rect(0).unwrap();
    let crossing = |figure: &Figure| {
        let image = render(figure).unwrap();
        let q = camera.project([0.0, 0.0, 1.0]).unwrap();
        pixel(&image, plot.x + q.x as u32, plot.y + q.y as u32).demultiply()
    };
    let front = crossing(&figure);
    assert_eq!(
        [front.red(), front.green(), front.blue()],
        preload_render::PINNED_RGB
    );
    // Swap the depths: now the grey strand is in front.
    let mut flipped = groom.clone();
    for p in &mut flipped.points {
        p[2] = -p[2];
    }
    figure.panels[0].groom = &flipped;
    let back = crossing(&figure);
    assert_eq!(
        [back.red(), back.green(), back.blue()],
        preload_render::NEUTRAL_RGB
    );
}

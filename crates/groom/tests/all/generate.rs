//! The synthetic groom generator.

use std::f64::consts::PI;

use preload_groom::{GenerateParams, Groom, Style, generate, json, polyline_length};
use preload_math::vec3::{cross, dot, norm, sub};

fn params(style: Style) -> GenerateParams {
    GenerateParams {
        strands: if style.on_scalp() { 20 } else { 1 },
        ..GenerateParams::for_style(style)
    }
}

#[test]
fn style_names_parse_and_print() {
    for style in Style::ALL {
        assert_eq!(style.to_string().parse::<Style>().unwrap(), style);
    }
    assert_eq!("CURLY".parse::<Style>().unwrap(), Style::Curly);
    let e = "frizzy".parse::<Style>().unwrap_err();
    assert!(
        e.contains("straight, wavy, curly, draped, cantilever, column"),
        "{e}"
    );
}

#[test]
fn generation_is_deterministic_and_seeded() {
    for style in Style::ALL {
        let p = params(style);
        assert_eq!(generate(&p).unwrap(), generate(&p).unwrap(), "{style}");
    }
    let a = generate(&params(Style::Wavy)).unwrap();
    let b = generate(&GenerateParams {
        seed: 1,
        ..params(Style::Wavy)
    })
    .unwrap();
    assert_ne!(a.points, b.points);
    // One seed gives the same roots for every scalp style.
    let roots = |g: &Groom| {
        g.strand_ranges()
            .iter()
            .map(|r| g.points[r.start])
            .collect::<Vec<_>>()
    };
    let straight = generate(&params(Style::Straight)).unwrap();
    assert_eq!(roots(&straight), roots(&a));
    assert_eq!(
        roots(&straight),
        roots(&generate(&params(Style::Curly)).unwrap())
    );
}

#[test]
fn counts_lengths_and_even_spacing() {
    for style in Style::ALL {
        let p = GenerateParams {
            points: 48,
            length: 0.3,
            ..params(style)
        };
        let g = generate(&p).unwrap();
        g.validate().unwrap();
        assert_eq!(g.curve_vertex_counts, vec![48; p.strands], "{style}");
        assert_eq!(g.widths, Some(vec![p.width; g.vertex_count()]));
        assert_eq!(
            (g.units_per_meter, g.up_axis),
            (1.0, preload_groom::UpAxis::Y)
        );
        let h = p.length / 47.0;
        for s in 0..g.strand_count() {
            let pts = g.strand_points(s);
            let length = polyline_length(pts);
            assert!(
                (length - p.length).abs() < 1e-12 * p.length,
                "{style} strand {s}: {length}"
            );
            for (i, w) in pts.windows(2).enumerate() {
                let l = norm(sub(w[1], w[0]));
                assert!(
                    (l - h).abs() < 1e-12 * h,
                    "{style} strand {s} segment {i}: {l} vs {h}"
                );
            }
        }
    }
}

#[test]
fn roots_are_on_the_scalp_cap() {
    let p = GenerateParams {
        strands: 500,
        ..params(Style::Straight)
    };
    let g = generate(&p).unwrap();
    let mut lowest = 1.0_f64;
    for r in g.strand_ranges() {
        let root = g.points[r.start];
        assert!((norm(root) - p.scalp_radius).abs() < 1e-12);
        let cos = root[1] / p.scalp_radius;
        assert!(cos >= p.cap_angle.cos() - 1e-12);
        lowest = lowest.min(cos);
    }
    // 500 roots uniform on a 60° cap reach near its rim.
    assert!(lowest < p.cap_angle.cos() + 0.02, "{lowest}");
}

#[test]
fn straight_strands_follow_the_normal() {
    let g = generate(&params(Style::Straight)).unwrap();
    for s in 0..g.strand_count() {
        let pts = g.strand_points(s);
        let n = pts[0].map(|x| x / norm(pts[0]));
        for w in pts.windows(2) {
            let d = sub(w[1], w[0]);
            assert!(norm(cross(d, n)) < 1e-12, "strand {s}");
            assert!(dot(d, n) > 0.0);
        }
    }
}

#[test]
fn wavy_strands_are_planar_sine_generated_waves() {
    let p = params(Style::Wavy);
    let g = generate(&p).unwrap();
    for s in 0..g.strand_count() {
        let pts = g.strand_points(s);
        let n = pts[0].map(|x| x / norm(pts[0]));
        let dirs: Vec<[f64; 3]> = pts
            .windows(2)
            .map(|w| sub(w[1], w[0]).map(|x| x / p.segment_length()))
            .collect();
        // The first segment leaves along the normal.
        assert!(norm(cross(dirs[0], n)) < 1e-12);
        // Every segment lies in the plane of the normal and the second segment.
        let plane = cross(n, dirs[1]);
        let plane = plane.map(|x| x / norm(plane));
        let mut widest = 0.0_f64;
        for (i, d) in dirs.iter().enumerate() {
            assert!(dot(*d, plane).abs() < 1e-12, "strand {s} segment {i}");
            widest = widest.max(dot(*d, n).clamp(-1.0, 1.0).acos());
        }
        // The tangent swings up to the wave angle (4 waves over the strand).
        assert!(
            widest <= p.wave_angle + 1e-12 && widest > 0.95 * p.wave_angle,
            "{widest}"
        );
    }
}

#[test]
fn curly_strands_are_helices_around_the_normal() {
    let p = params(Style::Curly);
    let g = generate(&p).unwrap();
    let chord = |a: [f64; 3], b: [f64; 3]| norm(sub(b, a));
    for s in 0..g.strand_count() {
        let pts = g.strand_points(s);
        let n = pts[0].map(|x| x / norm(pts[0]));
        let rise = dot(sub(pts[1], pts[0]), n);
        assert!(rise > 0.0);
        // Seen along the axis, the strand is a circle of the curl radius through the root.
        let lateral = |q: [f64; 3]| {
            let d = sub(q, pts[0]);
            sub(d, n.map(|x| x * dot(d, n)))
        };
        let (b, c) = (lateral(pts[1]), lateral(pts[2]));
        let w = cross(b, c);
        let centre = cross(sub(c.map(|x| x * dot(b, b)), b.map(|x| x * dot(c, c))), w)
            .map(|x| x / (2.0 * dot(w, w)));
        for i in 0..pts.len() - 2 {
            // Constant rise along the axis and constant second-neighbour chords.
            assert!((dot(sub(pts[i + 1], pts[i]), n) - rise).abs() < 1e-12);
            let c2 = chord(pts[i], pts[i + 2]);
            assert!(
                (c2 - chord(pts[0], pts[2])).abs() < 1e-12,
                "strand {s} vertex {i}"
            );
            let radius = norm(sub(lateral(pts[i]), centre));
            assert!(
                (radius - p.curl_radius).abs() < 1e-12,
                "strand {s} vertex {i}: {radius}"
            );
        }
        // The rise per turn is the pitch.
        let (u, v) = (sub(b, centre), centre.map(|x| -x));
        let step = (dot(u, v) / (norm(u) * norm(v))).clamp(-1.0, 1.0).acos();
        let per_turn = rise * 2.0 * PI / step;
        assert!(
            (per_turn - p.curl_pitch).abs() < 1e-9 * p.curl_pitch,
            "{per_turn}"
        );
    }
}

fn draped(strands: usize, points: usize) -> GenerateParams {
    GenerateParams {
        strands,
        points,
        ..GenerateParams::for_style(Style::Draped)
    }
}

#[test]
fn draped_strands_lie_on_the_head_and_hang_down() {
    for points in [25, 100] {
        let p = draped(200, points);
        assert_eq!(p.length, 0.3);
        let g = generate(&p).unwrap();
        assert_eq!(g, generate(&p).unwrap(), "deterministic");
        g.validate().unwrap();
        let (r, h) = (p.scalp_radius, p.segment_length());
        for s in 0..g.strand_count() {
            let pts = g.strand_points(s);
            assert_eq!(pts.len(), points);
            let length = polyline_length(pts);
            assert!(
                (length - p.length).abs() < 1e-12 * p.length,
                "strand {s}: {length}"
            );
            for (i, w) in pts.windows(2).enumerate() {
                let l = norm(sub(w[1], w[0]));
                assert!(
                    (l - h).abs() < 1e-12 * h,
                    "strand {s} segment {i}: {l} vs {h}"
                );
                // Vertices and segment midpoints are outside the head sphere.
                let mid = w[0].map(|x| 0.5 * x);
                let mid = [0, 1, 2].map(|k| mid[k] + 0.5 * w[1][k]);
                assert!(
                    norm(w[1]) >= r,
                    "strand {s} vertex {}: {}",
                    i + 1,
                    norm(w[1])
                );
                assert!(norm(mid) >= r, "strand {s} segment {i}: {}", norm(mid));
            }
            // The root is on the scalp cap; the first segment leaves along the normal.
            let n = pts[0].map(|x| x / norm(pts[0]));
            assert!((norm(pts[0]) - r).abs() < 1e-12 * r);
            assert!(pts[0][1] / r >= p.cap_angle.cos() - 1e-12);
            // The tip hangs below the equator, within the waviness of the vertical through
            // the strand's equator point (r + offset from the axis).
            let tip = pts[points - 1];
            assert!(
                tip[1] < pts[0][1] && tip[1] < -0.05,
                "strand {s}: tip {tip:?}"
            );
            let across = (tip[0] * tip[0] + tip[2] * tip[2]).sqrt();
            let out = r + p.drape_offset;
            let widest = (out * out + (2.0 * p.drape_wave_amplitude).powi(2)).sqrt();
            assert!(
                across >= out - 1e-12 && across <= widest + 1e-12,
                "strand {s}: {across}"
            );
            // Lying on the head: the vertices above the equator (but the root and those on
            // the lift) are within the offset of the scalp.
            for (i, q) in pts.iter().enumerate().skip(1) {
                if q[1] > 0.0 && dot(sub(*q, pts[0]), n) > p.drape_offset {
                    assert!(
                        norm(*q) <= r + p.drape_offset + 1e-12,
                        "strand {s} vertex {i}: {}",
                        norm(*q)
                    );
                }
            }
        }
    }
    // The seed moves the roots and the waviness; the roots are the other styles'.
    let a = generate(&draped(20, 25)).unwrap();
    let b = generate(&GenerateParams {
        seed: 3,
        ..draped(20, 25)
    })
    .unwrap();
    assert_ne!(a.points, b.points);
    let wavy = generate(&GenerateParams {
        length: 0.3,
        points: 25,
        ..params(Style::Wavy)
    })
    .unwrap();
    for s in 0..20 {
        assert_eq!(a.strand_points(s)[0], wavy.strand_points(s)[0]);
    }
    // Waviness off: the hanging part is vertical.
    let plain = generate(&GenerateParams {
        drape_wave_amplitude: 0.0,
        ..draped(20, 25)
    })
    .unwrap();
    for s in 0..20 {
        let pts = plain.strand_points(s);
        let low: Vec<_> = pts.iter().filter(|q| q[1] < -1e-9).collect();
        assert!(low.len() > 5, "strand {s}");
        for w in low.windows(2) {
            assert!(
                (w[0][0] - w[1][0]).abs() < 1e-12 && (w[0][2] - w[1][2]).abs() < 1e-12,
                "strand {s}"
            );
        }
    }
}

#[test]
fn cantilever_and_column_are_single_straight_strands_from_the_origin() {
    let c = generate(&GenerateParams {
        points: 5,
        length: 2.0,
        ..GenerateParams::for_style(Style::Cantilever)
    })
    .unwrap();
    assert_eq!(
        c.points,
        vec![
            [0.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.5, 0.0, 0.0],
            [2.0, 0.0, 0.0]
        ]
    );
    let col = generate(&GenerateParams {
        points: 3,
        length: 1.0,
        width: 0.0,
        ..GenerateParams::for_style(Style::Column)
    })
    .unwrap();
    assert_eq!(
        col.points,
        vec![[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 1.0, 0.0]]
    );
    assert!(col.widths.is_none());
}

/// A change to generator parameters.
type Tweak = fn(&mut GenerateParams);

#[test]
fn bad_params_are_refused() {
    // (style, the field set to a bad value, what the error must name)
    let cases: [(Style, Tweak, &str); 14] = [
        (
            Style::Straight,
            |p| p.strands = 0,
            "strands must be at least 1",
        ),
        (Style::Cantilever, |p| p.strands = 2, "exactly one strand"),
        (
            Style::Straight,
            |p| p.points = 2,
            "points must be at least 3",
        ),
        (
            Style::Straight,
            |p| p.length = -1.0,
            "length must be finite",
        ),
        (
            Style::Column,
            |p| p.length = f64::NAN,
            "length must be finite",
        ),
        (Style::Wavy, |p| p.scalp_radius = 0.0, "scalp_radius"),
        (Style::Wavy, |p| p.cap_angle = 4.0, "cap_angle"),
        (Style::Wavy, |p| p.width = -1.0, "width"),
        (Style::Wavy, |p| p.wave_angle = 2.0, "wave_angle"),
        (Style::Curly, |p| p.curl_pitch = -1.0, "curl_pitch"),
        (Style::Draped, |p| p.drape_offset = 0.2, "drape_offset"),
        (
            Style::Draped,
            |p| p.drape_wave_amplitude = f64::INFINITY,
            "drape_wave_amplitude",
        ),
        (
            Style::Draped,
            |p| p.cap_angle = 1.56,
            "roots above the equator",
        ),
        (
            Style::Curly,
            |p| p.points = 5,
            "fewer than 4 points per turn",
        ),
    ];
    for (style, set, fragment) in cases {
        let mut p = params(style);
        set(&mut p);
        let e = generate(&p).unwrap_err().to_string();
        assert!(e.contains(fragment), "'{fragment}' not in: {e}");
    }
    GenerateParams::default().validate().unwrap();
}

#[test]
fn generated_grooms_round_trip_through_json_and_files() {
    let dir = tempfile::tempdir().unwrap();
    for style in Style::ALL {
        let g = generate(&params(style)).unwrap();
        assert_eq!(json::read_str(&json::write_string(&g).unwrap()).unwrap(), g);
        let path = dir.path().join(format!("{style}.json"));
        preload_groom::write(&g, &path).unwrap();
        assert_eq!(preload_groom::read(&path).unwrap(), g);
    }
}

#[test]
fn generated_groom_summaries() {
    for style in Style::ALL {
        let g = generate(&GenerateParams::for_style(style)).unwrap();
        insta::assert_snapshot!(style.name(), g.summary().to_string());
    }
}

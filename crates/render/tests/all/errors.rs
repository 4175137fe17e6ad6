//! Bad input is an error naming what is wrong, never a panic or a half-written file.

use preload_groom::{Groom, UpAxis};
use preload_render::{
    ColliderShape, Colouring, Figure, Layout, Panel, RenderError, View, default_size,
    panel_difference, panel_stats, parse_size, render,
};

fn strand() -> Groom {
    Groom::from_curves(
        vec![3],
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
    )
}

#[test]
fn bad_sizes_are_rejected() {
    let groom = strand();
    for (width, height, panels) in [
        (63, 200, 1),
        (200, 63, 1),
        (0, 0, 1),
        (16385, 200, 1),
        (200, 16385, 1),
        (3 * 64 - 1, 200, 3),
    ] {
        let figure = Figure::new(vec![Panel::new("g", &groom); panels], width, height);
        let error = render(&figure).unwrap_err();
        assert!(
            matches!(error, RenderError::Size { .. }),
            "{width}x{height}, {panels} panels: {error}"
        );
    }
    assert!(matches!(
        render(&Figure::new(vec![], 200, 200)),
        Err(RenderError::NoPanels)
    ));
    assert!(render(&Figure::new(vec![Panel::new("g", &groom); 3], 192, 64)).is_ok());
}

#[test]
fn size_strings_parse_or_explain() {
    assert_eq!(parse_size("1800x720").unwrap(), (1800, 720));
    assert_eq!(parse_size(" 64X16384 ").unwrap(), (64, 16384));
    for bad in ["", "1800", "x720", "1800x", "a x b", "-5x100", "1.5x100"] {
        assert!(
            matches!(parse_size(bad), Err(RenderError::SizeSyntax { .. })),
            "{bad:?}"
        );
    }
    for out_of_range in ["32x100", "100x20000", "99999999999x100"] {
        assert!(
            matches!(parse_size(out_of_range), Err(RenderError::Size { .. })),
            "{out_of_range:?}"
        );
    }
    assert_eq!(default_size(3), (1800, 720));
    assert_eq!(default_size(1000).0, 16384);
}

#[test]
fn views_parse_by_name() {
    for view in View::ALL {
        assert_eq!(view.name().parse::<View>().unwrap(), view);
        assert_eq!(
            view.to_string().to_uppercase().parse::<View>().unwrap(),
            view
        );
    }
    let error = "isometric".parse::<View>().unwrap_err();
    assert!(error.to_string().contains("front, side, top, persp"));
}

/// The error message of rendering a 200 x 200 figure of `panel` alone (which must fail).
fn one_panel_error(panel: Panel) -> String {
    render(&Figure::new(vec![panel], 200, 200))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_panels_name_the_panel_strand_and_vertex() {
    let good = strand();
    let mut nan = Groom::from_curves(vec![2, 3], vec![[0.0; 3]; 5]);
    nan.points[3][1] = f64::NAN;
    let figure = Figure::new(
        vec![Panel::new("ok", &good), Panel::new("bad.usda", &nan)],
        400,
        200,
    );
    let message = render(&figure).unwrap_err().to_string();
    assert!(
        message.contains("panel 1")
            && message.contains("bad.usda")
            && message.contains("strand 1, vertex 1"),
        "{message}"
    );

    let miscounted = Groom::from_curves(vec![4], vec![[0.0; 3]; 3]);
    let message = one_panel_error(Panel::new("m", &miscounted));
    assert!(
        message.contains("add up to 4") && message.contains("3 points"),
        "{message}"
    );

    let short = Panel::new("r", &good).with_colouring(Colouring::ByResidual {
        values: vec![0.0; 2],
        scale_max: None,
    });
    let message = one_panel_error(short);
    assert!(
        message.contains("2 residual values for 3 vertices"),
        "{message}"
    );

    let negative = Panel::new("r", &good).with_colouring(Colouring::ByResidual {
        values: vec![0.0, -1.0, 0.0],
        scale_max: None,
    });
    let message = one_panel_error(negative);
    assert!(message.contains("strand 0, vertex 1"), "{message}");

    for scale_max in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        let panel = Panel::new("r", &good).with_colouring(Colouring::ByResidual {
            values: vec![0.0; 3],
            scale_max: Some(scale_max),
        });
        assert!(
            render(&Figure::new(vec![panel], 200, 200)).is_err(),
            "{scale_max}"
        );
    }

    let mut flags = good.clone();
    flags.pinned = Some(vec![true]);
    let pins = Panel::new("p", &flags).with_colouring(Colouring::ByPinned);
    let message = one_panel_error(pins);
    assert!(
        message.contains("1 pinned flags for 3 vertices"),
        "{message}"
    );

    let mut captions = Panel::new("c", &good);
    for i in 0..5 {
        captions = captions.with_caption(format!("line {i}"));
    }
    let message = one_panel_error(captions);
    assert!(message.contains("5 caption lines"), "{message}");

    let mut z_up = good.clone();
    z_up.up_axis = UpAxis::Z;
    let mixed = Figure::new(
        vec![Panel::new("y", &good), Panel::new("z", &z_up)],
        400,
        200,
    );
    assert!(render(&mixed).unwrap_err().to_string().contains("up axis"));
}

#[test]
fn empty_scenes_and_bad_settings_error() {
    let empty = Groom::default();
    assert!(matches!(
        render(&Figure::new(vec![Panel::new("e", &empty)], 200, 200)),
        Err(RenderError::EmptyScene)
    ));
    // A collider alone is something to frame.
    let mut figure = Figure::new(vec![Panel::new("e", &empty)], 200, 200);
    figure.colliders = vec![ColliderShape::Sphere {
        center: [0.0; 3],
        radius: 1.0,
    }];
    assert!(render(&figure).is_ok());

    let good = strand();
    for width in [0.0, -1.0, 33.0, f64::NAN] {
        let mut figure = Figure::new(vec![Panel::new("g", &good)], 200, 200);
        figure.strand_width_px = width;
        assert!(
            matches!(
                render(&figure),
                Err(RenderError::Setting {
                    name: "strand_width_px",
                    ..
                })
            ),
            "{width}"
        );
    }
}

#[test]
fn bad_colliders_are_named() {
    let good = strand();
    let bad = [
        ColliderShape::Sphere {
            center: [0.0; 3],
            radius: 0.0,
        },
        ColliderShape::Capsule {
            a: [0.0; 3],
            b: [f64::NAN, 0.0, 0.0],
            radius: 1.0,
        },
        ColliderShape::Plane {
            point: [0.0; 3],
            normal: [0.0; 3],
        },
        ColliderShape::Mesh {
            vertices: vec![[0.0; 3]; 3],
            triangles: vec![[0, 1, 3]],
        },
    ];
    for shape in bad {
        let mut figure = Figure::new(vec![Panel::new("g", &good)], 200, 200);
        figure.colliders = vec![
            ColliderShape::Sphere {
                center: [0.0; 3],
                radius: 1.0,
            },
            shape.clone(),
        ];
        let error = render(&figure).unwrap_err();
        assert!(
            matches!(error, RenderError::Collider { index: 1, .. }),
            "{shape:?}: {error}"
        );
    }
}

#[test]
fn measuring_checks_the_layout() {
    let good = strand();
    let figure = Figure::new(vec![Panel::new("g", &good); 2], 400, 200);
    let image = render(&figure).unwrap();
    let layout = figure.layout().unwrap();
    assert!(matches!(
        panel_stats(&image, &layout, 2),
        Err(RenderError::Measure(_))
    ));
    let other = Layout::new(400, 201, 2).unwrap();
    assert!(matches!(
        panel_stats(&image, &other, 0),
        Err(RenderError::Measure(_))
    ));
    assert!(panel_difference(&image, 0, &image, 5, &layout).is_err());
}

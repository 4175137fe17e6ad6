//! `Groom::validate`: every error, with the strand and vertex it names; the degenerate-strand
//! helpers.

use crate::common;
use preload_groom::{CurveGroup, Degeneracy, Groom, GroomError};

/// Assert `groom.validate()` fails with `Invalid` at `strand`/`vertex`, with a message
/// containing `fragment`, and that the displayed error names the location.
fn assert_invalid(groom: &Groom, strand: Option<usize>, vertex: Option<usize>, fragment: &str) {
    let err = groom.validate().expect_err("the groom should not validate");
    let text = err.to_string();
    match &err {
        GroomError::Invalid {
            strand: s,
            vertex: v,
            message,
            ..
        } => {
            assert_eq!((*s, *v), (strand, vertex), "location of: {text}");
            assert!(message.contains(fragment), "'{fragment}' not in: {text}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    match (strand, vertex) {
        (Some(s), Some(v)) => assert!(
            text.contains(&format!("strand {s}, vertex {v}: ")),
            "{text}"
        ),
        (Some(s), None) => assert!(text.contains(&format!("strand {s}: ")), "{text}"),
        _ => {}
    }
}

#[test]
fn a_full_groom_validates() {
    common::small_full_groom().validate().unwrap();
}

#[test]
fn units_per_meter_must_be_finite_positive() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut g = common::small_full_groom();
        g.units_per_meter = bad;
        assert_invalid(&g, None, None, "units_per_meter");
    }
}

#[test]
fn counts_must_agree_with_points() {
    let mut g = common::small_full_groom();
    g.curve_vertex_counts = vec![3, 3];
    assert_invalid(&g, None, None, "sum to 6 but there are 7 points");
}

#[test]
fn per_vertex_arrays_must_have_one_value_per_point() {
    let mut g = common::small_full_groom();
    g.widths.as_mut().unwrap().pop();
    assert_invalid(&g, None, None, "widths has 6 values");

    let mut g = common::small_full_groom();
    g.primvars.get_mut("map").unwrap().push(1.0);
    assert_invalid(&g, None, None, "primvar 'map' has 8 values");

    let mut g = common::small_full_groom();
    g.rest_points.as_mut().unwrap().pop();
    assert_invalid(&g, None, None, "rest_points has 6 values");

    let mut g = common::small_full_groom();
    g.pinned.as_mut().unwrap().truncate(2);
    assert_invalid(&g, None, None, "pinned has 2 values");
}

#[test]
fn groups_must_sum_to_the_curve_count() {
    let mut g = common::small_full_groom();
    g.groups = vec![CurveGroup {
        name: "/A".into(),
        curves: 1,
    }];
    assert_invalid(
        &g,
        None,
        None,
        "groups hold 1 curves but there are 2 strands",
    );
    g.groups.push(CurveGroup {
        name: "/B".into(),
        curves: 1,
    });
    g.validate().unwrap();
}

#[test]
fn strands_need_three_points() {
    let mut g = common::small_full_groom();
    // Strand 1 of 4 points becomes strands of 2 and 2.
    g.curve_vertex_counts = vec![3, 2, 2];
    assert_invalid(&g, Some(1), None, "has 2 points; a strand needs at least 3");
}

#[test]
fn non_finite_values_name_strand_and_vertex() {
    let mut g = common::small_full_groom();
    g.points[5][1] = f64::NAN;
    assert_invalid(&g, Some(1), Some(2), "non-finite point");

    let mut g = common::small_full_groom();
    g.rest_points.as_mut().unwrap()[2][0] = f64::INFINITY;
    assert_invalid(&g, Some(0), Some(2), "non-finite rest point");

    let mut g = common::small_full_groom();
    g.widths.as_mut().unwrap()[6] = f64::NAN;
    assert_invalid(&g, Some(1), Some(3), "non-finite width");

    let mut g = common::small_full_groom();
    g.primvars.get_mut("map").unwrap()[4] = f64::NEG_INFINITY;
    assert_invalid(&g, Some(1), Some(1), "non-finite primvar 'map'");
}

#[test]
fn widths_must_not_be_negative() {
    let mut g = common::small_full_groom();
    g.widths.as_mut().unwrap()[1] = -0.5;
    assert_invalid(&g, Some(0), Some(1), "negative width -0.5");
    // Zero width is allowed.
    g.widths.as_mut().unwrap()[1] = 0.0;
    g.validate().unwrap();
}

#[test]
fn zero_length_segments_name_the_end_vertex() {
    let mut g = common::small_full_groom();
    g.points[5] = g.points[4];
    assert_invalid(
        &g,
        Some(1),
        Some(2),
        "zero-length segment between vertices 1 and 2",
    );

    let mut g = common::small_full_groom();
    let rest = g.rest_points.as_mut().unwrap();
    rest[1] = rest[0];
    assert_invalid(
        &g,
        Some(0),
        Some(1),
        "zero-length rest segment between vertices 0 and 1",
    );
}

#[test]
fn rounding_noise_counts_as_zero_length_but_f32_neighbours_do_not() {
    let mut g = common::small_full_groom();
    // One f64 ulp apart at magnitude 2: coincident up to rounding.
    g.points[2] = [0.0, 2.0, 0.5];
    g.points[1] = [0.0, 2.0_f64.next_up(), 0.5];
    assert_invalid(&g, Some(0), Some(2), "zero-length segment");
    // One f32 ulp apart: a (tiny) real segment.
    g.points[1] = [0.0, f64::from(2.0_f32.next_up()), 0.5];
    g.validate().unwrap();
}

#[test]
fn degenerate_strands_are_found_and_removed() {
    let mut g = common::small_full_groom();
    g.groups = vec![
        CurveGroup {
            name: "/A".into(),
            curves: 1,
        },
        CurveGroup {
            name: "/B".into(),
            curves: 1,
        },
    ];
    // Strand 0 is 2.06 long, strand 1 about 3.2.
    let found = g.degenerate_strands(2.5);
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].strand, 0);
    assert!(
        matches!(found[0].reason, Degeneracy::TooShort { length } if (length - (1.0 + 1.25_f64.sqrt())).abs() < 1e-12)
    );
    assert!(g.degenerate_strands(0.0).is_empty());

    let before = g.clone();
    g.remove_strands(&[0]);
    g.validate().unwrap();
    assert_eq!(g.curve_vertex_counts, vec![4]);
    assert_eq!(g.points, before.points[3..].to_vec());
    assert_eq!(
        g.widths.as_deref(),
        Some(&before.widths.as_ref().unwrap()[3..])
    );
    assert_eq!(g.primvars["map"], before.primvars["map"][3..].to_vec());
    assert_eq!(
        g.rest_points.as_deref(),
        Some(&before.rest_points.as_ref().unwrap()[3..])
    );
    assert_eq!(
        g.pinned.as_deref(),
        Some(&before.pinned.as_ref().unwrap()[3..])
    );
    assert_eq!(g.groups[0].curves, 0);
    assert_eq!(g.groups[1].curves, 1);
}

#[test]
fn degeneracy_kinds() {
    let mut g = common::small_full_groom();
    g.points[1] = g.points[0];
    g.curve_vertex_counts = vec![3, 2, 2];
    let found = g.degenerate_strands(0.0);
    assert_eq!(
        found
            .iter()
            .map(|d| (d.strand, d.reason))
            .collect::<Vec<_>>(),
        vec![
            (0, Degeneracy::ZeroLengthSegment { vertex: 1 }),
            (1, Degeneracy::TooFewPoints { points: 2 }),
            (2, Degeneracy::TooFewPoints { points: 2 }),
        ]
    );
}

#[test]
fn a_strand_subset_slices_every_per_vertex_array_and_cuts_the_groups() {
    let points: Vec<[f64; 3]> = (0..12).map(|i| [i as f64, (i * i) as f64, 0.0]).collect();
    let mut g = preload_groom::Groom::from_curves(vec![3, 4, 3, 2], points.clone());
    g.widths = Some((0..12).map(|i| 0.1 * i as f64).collect());
    g.rest_points = Some(points.iter().map(|p| [p[0], p[1], 1.0]).collect());
    g.pinned = Some((0..12).map(|i| i % 3 == 0).collect());
    g.primvars
        .insert("map".into(), (0..12).map(|i| i as f64 / 12.0).collect());
    g.groups = vec![
        preload_groom::CurveGroup {
            name: "/a".into(),
            curves: 2,
        },
        preload_groom::CurveGroup {
            name: "/b".into(),
            curves: 2,
        },
    ];
    let part = g.strand_subset(1..3);
    assert_eq!(part.curve_vertex_counts, vec![4, 3]);
    assert_eq!(part.points, points[3..10].to_vec());
    assert_eq!(
        part.widths.as_deref(),
        Some(&g.widths.as_ref().unwrap()[3..10])
    );
    assert_eq!(
        part.rest_points.as_deref(),
        Some(&g.rest_points.as_ref().unwrap()[3..10])
    );
    assert_eq!(
        part.pinned.as_deref(),
        Some(&g.pinned.as_ref().unwrap()[3..10])
    );
    assert_eq!(part.primvars["map"], g.primvars["map"][3..10].to_vec());
    assert_eq!(
        part.groups,
        vec![
            preload_groom::CurveGroup {
                name: "/a".into(),
                curves: 1
            },
            preload_groom::CurveGroup {
                name: "/b".into(),
                curves: 1
            },
        ]
    );
    part.validate().unwrap();
    assert_eq!(g.strand_subset(0..4), g);
    assert_eq!(g.strand_subset(2..2).strand_count(), 0);
}

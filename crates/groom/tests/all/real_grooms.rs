//! The three real grooms of `fixtures/grooms`: counts, the degenerate-strand policy, round trips
//! through every writable format, and snapshots of their summaries.

use crate::common;
use preload_groom::{
    Degeneracy, Format, Groom, GroomError, ReadOptions, read, read_bytes, read_with, write_bytes,
};

fn drop_degenerate() -> ReadOptions {
    ReadOptions {
        drop_degenerate: true,
        ..ReadOptions::default()
    }
}

fn ratboy() -> Groom {
    read_with(&common::ratboy_tfx(), &drop_degenerate())
        .unwrap()
        .0
}

fn assert_uniform(g: &Groom, strands: usize, points: usize) {
    assert_eq!(g.strand_count(), strands);
    assert!(g.curve_vertex_counts.iter().all(|&n| n == points));
    assert_eq!(g.vertex_count(), strands * points);
}

#[test]
fn sintel_tfx_is_228_strands_of_32_with_pinned_roots() {
    let g = read(&common::sintel_tfx()).unwrap();
    assert_uniform(&g, 228, 32);
    let pinned = g.pinned.as_ref().unwrap();
    for (s, r) in g.strand_ranges().into_iter().enumerate() {
        assert!(pinned[r.start], "root of strand {s}");
        assert!(!pinned[r.start + 1..r.end].iter().any(|&p| p), "strand {s}");
    }
}

#[test]
fn sintel_hair_has_the_same_points_as_sintel_tfx() {
    let hair = read(&common::sintel_hair()).unwrap();
    assert_uniform(&hair, 228, 32);
    let tfx = read(&common::sintel_tfx()).unwrap();
    common::assert_same_geometry(&hair, &tfx);
    assert!(hair.widths.is_none() && hair.pinned.is_none() && hair.primvars.is_empty());
}

#[test]
fn curlycue_frame00_is_98_strands_of_93_to_123_points() {
    let g = read(&common::curlycue_obj()).unwrap();
    assert_eq!(g.strand_count(), 98);
    assert_eq!(g.curve_vertex_counts.iter().min(), Some(&93));
    assert_eq!(g.curve_vertex_counts.iter().max(), Some(&123));
    assert_eq!(g.vertex_count(), 10589);
}

const RATBOY_DEGENERATE: [usize; 9] = [185, 214, 293, 423, 435, 1079, 1819, 2119, 2126];

#[test]
fn ratboy_fails_by_default_on_its_nine_degenerate_strands() {
    let path = common::ratboy_tfx();
    let e = read(&path).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(
            e,
            GroomError::Invalid {
                strand: Some(185),
                vertex: None,
                ..
            }
        ),
        "{text}"
    );
    assert!(text.starts_with(&path.display().to_string()), "{text}");
    assert!(text.contains("9 of 2228 strands are degenerate"), "{text}");
    assert!(text.contains("--drop-degenerate"), "{text}");
}

#[test]
fn ratboy_with_drop_degenerate_loads_2219_strands() {
    let (g, report) = read_with(&common::ratboy_tfx(), &drop_degenerate()).unwrap();
    assert_uniform(&g, 2219, 32);
    assert_eq!(report.format, Format::Tfx);
    assert_eq!(report.dropped_strands(), RATBOY_DEGENERATE);
    // They are tiny stubs of distinct points, not coincident ones.
    for d in &report.dropped {
        match d.reason {
            Degeneracy::TooShort { length } => assert!(length > 7e-6 && length < 1e-3),
            other => panic!("strand {}: {other:?}", d.strand),
        }
    }
    // TressFX pins (w = 0) the root and the second vertex of every Ratboy strand.
    let pinned = g.pinned.as_ref().unwrap();
    for r in g.strand_ranges() {
        assert_eq!(&pinned[r.clone()][..3], &[true, true, false]);
    }
    // Without the length test no strand is degenerate: none has coincident points.
    let options = ReadOptions {
        min_strand_length: 0.0,
        ..ReadOptions::default()
    };
    assert_eq!(
        read_with(&common::ratboy_tfx(), &options)
            .unwrap()
            .0
            .strand_count(),
        2228
    );
}

fn real_grooms() -> Vec<(&'static str, Groom)> {
    vec![
        ("sintel_tfx", read(&common::sintel_tfx()).unwrap()),
        ("sintel_hair", read(&common::sintel_hair()).unwrap()),
        ("ratboy_tfx", ratboy()),
        (
            "curlycue_frame00_obj",
            read(&common::curlycue_obj()).unwrap(),
        ),
    ]
}

#[test]
fn real_grooms_round_trip_through_every_writable_format() {
    for (name, g) in real_grooms() {
        if name != "curlycue_frame00_obj" {
            assert_eq!(common::rounded_to_f32(&g), g, "{name} is f32 data");
        }
        for format in Format::ALL.into_iter().filter(|f| f.can_write()) {
            let bytes = write_bytes(format, &g).unwrap();
            let (back, report) = read_bytes(format, &bytes, &ReadOptions::default())
                .unwrap_or_else(|e| panic!("{name} via {format}: {e}"));
            assert!(report.dropped.is_empty());
            // USD and .hair store f32 points: exact for the TressFX and .hair grooms (f32
            // data), f32 rounding of the Curly-Cue OBJ decimals. JSON and OBJ keep f64.
            let expected = match format {
                Format::Usda | Format::Usdc | Format::Usd | Format::Usdz | Format::Hair => {
                    common::rounded_to_f32(&g)
                }
                _ => g.clone(),
            };
            common::assert_same_geometry(&expected, &back);
            match format {
                // USD and JSON keep everything.
                Format::Usda | Format::Usdc | Format::Usd | Format::Usdz | Format::Json => {
                    assert_eq!(back, expected, "{name} via {format}")
                }
                // .hair keeps widths and its primvars; OBJ only points.
                Format::Hair => {
                    assert_eq!(back.widths, expected.widths, "{name}");
                    assert_eq!(back.primvars, expected.primvars, "{name}");
                }
                Format::Obj | Format::Tfx | Format::Abc => {}
            }
        }
    }
}

/// A preload result on a real groom: rest points off the f32 grid (every coordinate moved by
/// a third of its f32 spacing and a strand-dependent amount, so no f32 format could hold it),
/// pins at the root and the tip, and a float primvar.
fn with_preload_result(g: &Groom) -> Groom {
    let mut g = common::rounded_to_f32(g);
    let rest: Vec<[f64; 3]> = g
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| p.map(|x| x + (x.abs() + 1.0) * 1e-9 * (1.0 + (i % 7) as f64 / 3.0)))
        .collect();
    assert!(
        rest.iter()
            .any(|p| p.iter().any(|&x| f64::from(x as f32) != x)),
        "the rest points must need f64"
    );
    g.rest_points = Some(rest);
    let mut pinned = vec![false; g.vertex_count()];
    for r in g.strand_ranges() {
        pinned[r.start] = true;
        pinned[r.end - 1] = true;
    }
    g.pinned = Some(pinned);
    let map: Vec<f64> = (0..g.vertex_count())
        .map(|i| f64::from((i % 11) as f32 / 10.0))
        .collect();
    g.primvars.insert("compensation".into(), map);
    g
}

#[test]
fn real_grooms_with_a_preload_result_round_trip_exactly_through_binary_usd_and_usdz() {
    for (name, g) in real_grooms() {
        let g = with_preload_result(&g);
        for format in [Format::Usdc, Format::Usd, Format::Usdz] {
            let bytes = write_bytes(format, &g).unwrap();
            if format != Format::Usdz {
                assert!(bytes.starts_with(b"PXR-USDC"), "{name} via {format}");
            }
            let (back, _) = read_bytes(format, &bytes, &ReadOptions::default())
                .unwrap_or_else(|e| panic!("{name} via {format}: {e}"));
            // f64 rest points bit for bit, pins, primvars, f32 points: all of it.
            assert_eq!(back, g, "{name} via {format}");
        }
    }
}

#[test]
fn real_groom_summaries() {
    for (name, g) in real_grooms() {
        insta::assert_snapshot!(name, g.summary().to_string());
    }
}

#[test]
fn summary_json_keys() {
    let g = read(&common::sintel_tfx()).unwrap();
    let value = serde_json::to_value(g.summary()).unwrap();
    assert_eq!(value["strands"], 228);
    assert_eq!(value["vertices"], 7296);
    assert_eq!(value["points_per_strand"]["median"], 32.0);
    assert_eq!(value["up_axis"], "Y");
    assert_eq!(value["has_pinned"], true);
    assert_eq!(value["pinned_vertices"], 228);
    assert_eq!(value["bbox_min"].as_array().unwrap().len(), 3);
    assert!(value["bbox_max"][1].as_f64().unwrap() > 47.0);
}

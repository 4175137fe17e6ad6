//! `GroomSummary`: its table and JSON for a groom with groups, widths and primvars.

use crate::common;
use preload_groom::{Groom, read};

#[test]
fn summary_of_a_multi_prim_usd_groom() {
    let mut g = read(&common::fixtures().join("two_prims.usda")).unwrap();
    g.rest_points = Some(g.points.clone());
    let summary = g.summary();
    assert_eq!(summary.strands, 3);
    assert_eq!(summary.points_per_strand.median, 3.0);
    assert_eq!(summary.bbox_min, [0.0, -2.0, 9.0]);
    assert_eq!(summary.bbox_max, [5.0, 3.0, 10.0]);
    insta::assert_snapshot!("two_prims", summary.to_string());
    insta::assert_json_snapshot!("two_prims_json", summary);
}

#[test]
fn summary_of_an_empty_groom_does_not_panic() {
    let s = Groom::from_curves(Vec::new(), Vec::new()).summary();
    assert_eq!((s.strands, s.vertices, s.bbox_min), (0, 0, [0.0; 3]));
    assert_eq!(s.strand_length.max, 0.0);
    assert!(s.to_string().starts_with("strands            0\n"));
}

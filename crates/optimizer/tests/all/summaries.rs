//! Snapshots of the report summaries on small mock fixtures (review every change).

use crate::common::*;
use preload_optimizer::{PreloadSettings, format_summary, format_verify_summary, preload, verify};
use preload_settle::Settle;

fn summary(
    groom: &preload_model::Groom,
    settle: &dyn Settle,
    settings: &PreloadSettings,
    map: Option<&[f64]>,
    rows: usize,
) -> String {
    let result = preload(groom, settle, gravity(), settings, map, &|_| {}).unwrap();
    let check = verify(&result.to_groom(groom), settle, gravity(), 1e-5).unwrap();
    format!(
        "{}\n{}",
        format_summary(&result.report, rows),
        format_verify_summary(&check, rows)
    )
}

fn bend_groom() -> preload_model::Groom {
    groom_of(&[
        horizontal([0.0, 0.0, 0.0], 10, 0.1),
        wavy([0.0, 0.0, 0.5], 12, 0.08, 0.3),
        wavy([0.3, 0.0, -0.5], 8, 0.1, 2.0),
    ])
}

#[test]
fn bend_paper() {
    insta::assert_snapshot!(summary(
        &bend_groom(),
        &BendBox::new(0.006, 0.002),
        &PreloadSettings::paper(),
        None,
        10
    ));
}

#[test]
fn bend_fast() {
    insta::assert_snapshot!(summary(
        &bend_groom(),
        &BendBox::new(0.006, 0.002),
        &PreloadSettings::fast(),
        None,
        10
    ));
}

#[test]
fn failsafe_paper_and_fast() {
    let groom = straight_and_wavy(8);
    let paper = summary(&groom, &buckling(), &PreloadSettings::paper(), None, 10);
    let fast = summary(&groom, &buckling(), &PreloadSettings::fast(), None, 10);
    insta::assert_snapshot!(format!("{paper}\n{fast}"));
}

#[test]
fn settle_failures_and_failed_strand() {
    let groom = groom_of(&[horizontal([0.0; 3], 6, 0.1)]);
    let recovering = status_box(2);
    let hopeless = status_box(usize::MAX);
    let a = summary(&groom, &recovering, &PreloadSettings::paper(), None, 10);
    let b = summary(&groom, &hopeless, &PreloadSettings::fast(), None, 10);
    insta::assert_snapshot!(format!("{a}\n{b}"));
}

#[test]
fn artist_map_fast() {
    let groom = two_straight(8, 6);
    let map = [
        0.0, 0.255, 0.3, 0.6, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0,
    ];
    insta::assert_snapshot!(summary(
        &groom,
        &SagBox::new(2e-4),
        &PreloadSettings::fast(),
        Some(&map),
        10
    ));
}

#[test]
fn long_tables_show_the_most_notable_strands() {
    let mut strands: Vec<Vec<V3>> = (0..5)
        .map(|s| horizontal([0.0, 0.0, s as f64], 6, 0.1))
        .collect();
    strands.push(wavy([0.0, 0.0, 9.0], 7, 0.1, 0.2));
    let groom = groom_of(&strands);
    insta::assert_snapshot!(summary(
        &groom,
        &buckling(),
        &PreloadSettings::fast(),
        None,
        2
    ));
}

#[test]
fn verify_without_rest_points() {
    let groom = bend_groom();
    let check = verify(&groom, &SagBox::new(2e-4), gravity(), 1e-5).unwrap();
    insta::assert_snapshot!(format_verify_summary(&check, 10));
}

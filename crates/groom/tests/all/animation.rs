//! Animated outputs: `.usda` with time-sampled points, `.json` with `frames`.

use preload_groom::Groom;
use preload_groom::usda::{Animation, write_string_animated};

/// Two 3-point curves up the y axis, at x = 0 and x = 1.
fn groom() -> Groom {
    let points = (0..2)
        .flat_map(|c| (0..3).map(move |i| [f64::from(c), f64::from(i), 0.0]))
        .collect();
    Groom::from_curves(vec![3, 3], points)
}

fn frames(g: &Groom) -> Vec<Vec<[f64; 3]>> {
    (0..3)
        .map(|f| {
            g.points
                .iter()
                .map(|p| [p[0] + f as f64 * 0.5, p[1], p[2]])
                .collect()
        })
        .collect()
}

#[test]
fn usda_points_are_time_sampled_and_the_file_reads_back() {
    let g = groom();
    let frames = frames(&g);
    let text = write_string_animated(
        &g,
        &Animation {
            frames: &frames,
            fps: 24.0,
            start: 1.0,
        },
    )
    .unwrap();
    assert!(text.contains("timeCodesPerSecond = 24.0"), "{text}");
    assert!(text.contains("startTimeCode = 1.0"), "{text}");
    assert!(text.contains("endTimeCode = 3.0"), "{text}");
    assert!(text.contains("points.timeSamples = {"), "{text}");
    // The last frame's last point of the second curve.
    assert!(text.contains("3.0: [(1.0, 0.0, 0.0)"), "{text}");
    assert!(
        text.contains("extent = [(0.0, 0.0, 0.0), (2.0, 2.0, 0.0)]"),
        "{text}"
    );
    // The reader reads the default points (the groom).
    let back = preload_groom::usda::read_str(&text).unwrap();
    assert_eq!(back.points, g.points);
    // A frame of the wrong size is refused, naming it.
    let mut bad = frames.clone();
    bad[2].pop();
    let err = write_string_animated(
        &g,
        &Animation {
            frames: &bad,
            fps: 24.0,
            start: 1.0,
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("frame 2"), "{err}");
}

#[test]
fn json_frames_are_written_and_the_groom_reads_back() {
    let g = groom();
    let frames = frames(&g);
    let text = preload_groom::json::write_string_with_frames(&g, &frames).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let f = value["frames"].as_array().unwrap();
    assert_eq!(f.len(), 3);
    assert_eq!(f[2][5][0].as_f64(), Some(2.0));
    let back = preload_groom::json::read_str(&text).unwrap();
    assert_eq!(back.points, g.points);
}

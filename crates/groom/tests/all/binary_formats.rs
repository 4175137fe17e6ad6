//! The `.hair` and `.tfx` readers (and the `.hair` writer) on hand-built files.

use crate::common;
use preload_groom::{Format, Groom, GroomError, hair, tfx, unstorable_data};

fn header(strands: u32, points: u32, flags: u32, segments: u32, thickness: f32) -> Vec<u8> {
    let mut b = b"HAIR".to_vec();
    for x in [strands, points, flags, segments] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    for x in [thickness, 0.0, 0.5, 0.5, 0.5] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.resize(128, 0);
    b
}

fn push_f32(b: &mut Vec<u8>, values: &[f32]) {
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
}

const SIX_POINTS: [f32; 18] = [
    0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.5, //
    1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 2.0, 0.5,
];

#[test]
fn hair_round_trip_keeps_widths_transparency_and_colour() {
    let mut g = common::small_full_groom();
    g.primvars.clear();
    g.primvars.insert(hair::TRANSPARENCY.into(), vec![0.25; 7]);
    for (k, name) in hair::COLOR.iter().enumerate() {
        g.primvars.insert(name.to_string(), vec![0.1 * k as f64; 7]);
    }
    let bytes = hair::write_bytes(&g).unwrap();
    assert_eq!(&bytes[..4], b"HAIR");
    assert_eq!(bytes.len(), 128 + 2 * 2 + 7 * (12 + 4 + 4 + 12));
    // Flags: segments | points | thickness | transparency | colour.
    assert_eq!(u32::from_le_bytes(bytes[12..16].try_into().unwrap()), 31);
    let back = hair::read_bytes(&bytes).unwrap();
    let mut expected = common::rounded_to_f32(&g);
    expected.rest_points = None;
    expected.pinned = None;
    assert_eq!(back, expected);
    assert_eq!(
        unstorable_data(Format::Hair, &g),
        vec![
            "width precision beyond f32",
            "precision beyond f32 of primvar 'color_b'",
            "precision beyond f32 of primvar 'color_g'",
            "rest_points",
            "pinned"
        ]
    );
}

#[test]
fn hair_without_segments_array_uses_the_default_count() {
    let mut b = header(2, 6, 2, 2, 0.0);
    push_f32(&mut b, &SIX_POINTS);
    let g = hair::read_bytes(&b).unwrap();
    assert_eq!(g.curve_vertex_counts, vec![3, 3]);
    assert_eq!(g.points[5], [1.0, 2.0, 0.5]);
    // Default thickness 0 reads as no widths.
    assert!(g.widths.is_none() && g.primvars.is_empty());
}

#[test]
fn hair_default_thickness_applies_without_a_thickness_array() {
    let mut b = header(2, 6, 2, 2, 0.125);
    push_f32(&mut b, &SIX_POINTS);
    let g = hair::read_bytes(&b).unwrap();
    assert_eq!(g.widths, Some(vec![0.125; 6]));
}

#[test]
fn hair_partial_colour_is_not_written_and_is_reported() {
    let mut g = common::small_full_groom();
    g.primvars.clear();
    g.primvars.insert("color_r".into(), vec![1.0; 7]);
    let back = hair::read_bytes(&hair::write_bytes(&g).unwrap()).unwrap();
    assert!(back.primvars.is_empty());
    assert!(unstorable_data(Format::Hair, &g).contains(&"primvar 'color_r'".to_string()));
}

#[test]
fn hair_writer_refuses_what_it_cannot_store() {
    let n = 70_000;
    let points: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, 0.0, 0.0]).collect();
    let g = Groom::from_curves(vec![n], points);
    let e = hair::write_bytes(&g).unwrap_err();
    assert!(
        matches!(
            e,
            GroomError::Invalid {
                strand: Some(0),
                ..
            }
        ) && e.to_string().contains("65536"),
        "{e}"
    );
    let mut g = common::small_full_groom();
    g.points[3][0] = 1e300;
    let e = hair::write_bytes(&g).unwrap_err();
    common::assert_invalid_at(&e, Some(1), Some(0));
}

#[test]
fn hair_header_counts_must_match_the_data() {
    // Segments say 3 + 3 points, header says 7.
    let mut b = header(2, 7, 3, 0, 0.0);
    b.extend_from_slice(&[2, 0, 2, 0]);
    push_f32(&mut b, &SIX_POINTS);
    let e = hair::read_bytes(&b).unwrap_err().to_string();
    assert!(e.contains("header says 7 points"), "{e}");
    // One strand fewer in the header than in the data: bytes are left over.
    let mut b = header(1, 3, 2, 2, 0.0);
    push_f32(&mut b, &SIX_POINTS);
    let e = hair::read_bytes(&b).unwrap_err().to_string();
    assert!(
        e.contains("36 bytes after the last array (from byte offset 164)"),
        "{e}"
    );
    // No points array.
    let b = header(1, 3, 1, 2, 0.0);
    let e = hair::read_bytes(&b).unwrap_err().to_string();
    assert!(e.contains("no points array"), "{e}");
}

#[test]
fn hair_truncation_gives_the_byte_offset() {
    let mut b = header(2, 6, 2, 2, 0.0);
    push_f32(&mut b, &SIX_POINTS);
    b.truncate(150);
    let e = hair::read_bytes(&b).unwrap_err();
    assert!(matches!(e, GroomError::Malformed { .. }));
    let text = e.to_string();
    assert!(
        text.contains("truncated")
            && text.contains("byte offset 128")
            && text.contains("ends at byte 150"),
        "{text}"
    );
}

fn tfx_file(
    version: f32,
    strands: u32,
    per_strand: u32,
    offset: u32,
    xyzw: &[[f32; 4]],
) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&version.to_le_bytes());
    for x in [strands, per_strand, offset, 0, 0, 0, 0] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.resize(offset as usize, 0);
    for v in xyzw {
        push_f32(&mut b, v);
    }
    b
}

const TFX_VERTICES: [[f32; 4]; 8] = [
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 2.0, 0.0, 1.0],
    [0.0, 3.0, 0.5, 1.0],
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 1.0],
    [1.0, 2.0, 0.0, 1.0],
    [1.0, 3.0, 0.5, 0.5],
];

#[test]
fn tfx_reads_positions_and_w_zero_as_pinned() {
    let g = tfx::read_bytes(&tfx_file(4.0, 2, 4, 160, &TFX_VERTICES)).unwrap();
    assert_eq!(g.curve_vertex_counts, vec![4, 4]);
    assert_eq!(g.points[7], [1.0, 3.0, 0.5]);
    assert_eq!(
        g.pinned,
        Some(vec![true, true, false, false, true, false, false, false])
    );
    assert_eq!(g.units_per_meter, 1.0);
    // A position offset past the header is honoured.
    let g2 = tfx::read_bytes(&tfx_file(4.0, 2, 4, 256, &TFX_VERTICES)).unwrap();
    assert_eq!(g2, g);
}

#[test]
fn tfx_errors() {
    let e = tfx::read_bytes(&tfx_file(3.0, 2, 4, 160, &TFX_VERTICES))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unsupported TressFX version 3"), "{e}");
    let e = tfx::read_bytes(&tfx_file(4.0, 2, 4, 160, &TFX_VERTICES)[..100])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("160-byte header") && e.contains("ends at byte 100"),
        "{e}"
    );
    let e = tfx::read_bytes(&tfx_file(4.0, 3, 4, 160, &TFX_VERTICES))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("vertex positions") && e.contains("byte offset 160"),
        "{e}"
    );
    let mut b = tfx_file(4.0, 2, 4, 160, &TFX_VERTICES);
    b[12..16].copy_from_slice(&16_u32.to_le_bytes());
    let e = tfx::read_bytes(&b).unwrap_err().to_string();
    assert!(e.contains("points into the 160-byte header"), "{e}");
    let mut v = TFX_VERTICES;
    v[6][3] = f32::NAN;
    let e = tfx::read_bytes(&tfx_file(4.0, 2, 4, 160, &v)).unwrap_err();
    common::assert_invalid_at(&e, Some(1), Some(2));
    let e = tfx::read_bytes(&tfx_file(4.0, u32::MAX, u32::MAX, 160, &v))
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated") || e.contains("overflow"), "{e}");
    let e = tfx::read_bytes(&tfx_file(4.0, 0, 4, 160, &[]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no strands"), "{e}");
}

#[test]
fn absurd_header_counts_fail_before_allocating() {
    // 4 billion strands without a segments array, and 4 billion points: checked against the
    // file size before any array is allocated.
    let b = header(u32::MAX, u32::MAX, 2, 0, 0.0);
    let e = hair::read_bytes(&b).unwrap_err().to_string();
    assert!(e.contains("truncated: the points array"), "{e}");
    let mut b = header(u32::MAX, 6, 2, 0, 0.0);
    push_f32(&mut b, &SIX_POINTS);
    let e = hair::read_bytes(&b).unwrap_err().to_string();
    assert!(e.contains("header says 6 points"), "{e}");
    let b = header(u32::MAX, 6, 3, 0, 0.0);
    let e = hair::read_bytes(&b).unwrap_err().to_string();
    assert!(e.contains("truncated: the segments array"), "{e}");
    let e = tfx::read_bytes(&tfx_file(4.0, u32::MAX, 0, 160, &[]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("strands of 0 vertices"), "{e}");
}

//! The malformed corpus of `fixtures/format_cases/malformed/`: every file gives a clean error (never a
//! panic) of the expected kind, naming the file. The files are produced by [`corpus`]; run
//! `cargo test -p preload-groom --test malformed -- --ignored write_malformed_corpus` to
//! rewrite them after changing it (a test checks the committed files match).

use crate::common;
use std::path::{Path, PathBuf};

use preload_groom::{Format, Groom, GroomError, ReadOptions, read, read_bytes};

/// The error a corpus file must give.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// `GroomError::Malformed` whose message contains the text.
    Malformed(&'static str),
    /// `GroomError::Invalid` at the strand and vertex, with a message containing the text.
    Invalid(Option<usize>, Option<usize>, &'static str),
}

fn dir() -> PathBuf {
    common::fixtures().join("malformed")
}

fn hair_header(strands: u32, points: u32, flags: u32) -> Vec<u8> {
    let mut b = b"HAIR".to_vec();
    for x in [strands, points, flags, 2] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.resize(128, 0);
    b
}

fn f32s(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A valid `.hair` file: two strands of three points, with a segments array.
fn valid_hair() -> Vec<u8> {
    let mut b = hair_header(2, 6, 3);
    b.extend_from_slice(&[2, 0, 2, 0]);
    b.extend(f32s(&[
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.5, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 2.0, 0.5,
    ]));
    b
}

/// A valid TressFX 4.0 file: two strands of four vertices.
fn valid_tfx() -> Vec<u8> {
    let mut b = f32s(&[4.0]);
    for x in [2_u32, 4, 160, 0, 0, 0, 0] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.resize(160, 0);
    for s in 0..2 {
        for i in 0..4 {
            b.extend(f32s(&[
                s as f32,
                i as f32,
                0.1 * (i * i) as f32,
                (i != 0) as u8 as f32,
            ]));
        }
    }
    b
}

const VALID_USDA: &str = r#"#usda 1.0
(
    metersPerUnit = 1
)

def BasisCurves "Hair"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3, 3]
    point3f[] points = [(0, 0, 0), (0, 1, 0), (0, 2, 0.5), (1, 0, 0), (1, 1, 0), (1, 2, 0.5)]
    float[] widths = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1] (interpolation = "vertex")
    float[] primvars:map = [0, 0.5, 1, 0, 0.5, 1] (interpolation = "vertex")
}
"#;

const VALID_JSON: &str = r#"{"format": "preload-groom", "version": 1,
  "curve_vertex_counts": [3, 3],
  "points": [[0, 0, 0], [0, 1, 0], [0, 2, 0.5], [1, 0, 0], [1, 1, 0], [1, 2, 0.5]],
  "widths": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
  "primvars": {"map": [0, 0.5, 1, 0, 0.5, 1]}}
"#;

const VALID_OBJ: &str =
    "v 0 0 0\nv 0 1 0\nv 0 2 0.5\nv 1 0 0\nv 1 1 0\nv 1 2 0.5\nl 1 2 3\nl 4 5 6\n";

/// A valid crate file (`.usdc`): [`VALID_USDA`] as our writer writes it.
fn valid_usdc() -> Vec<u8> {
    let groom = read_bytes(Format::Usda, VALID_USDA.as_bytes(), &ReadOptions::default())
        .unwrap()
        .0;
    preload_groom::write_bytes(Format::Usdc, &groom).unwrap()
}

/// The start of the section `name` of a crate file.
fn usdc_section(bytes: &[u8], name: &str) -> usize {
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    let toc = u64_at(16);
    (0..u64_at(toc))
        .map(|i| toc + 8 + 32 * i)
        .find(|&at| bytes[at..at + 16].split(|&c| c == 0).next() == Some(name.as_bytes()))
        .map(|at| u64_at(at + 16))
        .unwrap()
}

/// The `.usdc` part of the corpus.
fn usdc_corpus() -> Vec<(&'static str, Vec<u8>, Expect)> {
    use Expect::*;
    let usdc = valid_usdc();
    let tokens = usdc_section(&usdc, "TOKENS");
    let mut old = usdc.clone();
    old[8..11].copy_from_slice(&[0, 3, 0]);
    let mut chunked = usdc.clone();
    // TOKENS: count, uncompressed size, compressed size, then the block's chunk count.
    chunked[tokens + 24] = 2;
    let mut absurd = usdc.clone();
    absurd[tokens..tokens + 8].copy_from_slice(&(1_u64 << 60).to_le_bytes());
    let mut toc_past_end = usdc.clone();
    toc_past_end[16..24].copy_from_slice(&(1_u64 << 40).to_le_bytes());
    vec![
        (
            "old_version.usdc",
            old,
            Malformed("crate version 0.3.0 is older than 0.4.0"),
        ),
        ("chunked_lz4.usdc", chunked, Malformed("chunked LZ4")),
        ("absurd_token_count.usdc", absurd, Malformed("absurd")),
        ("toc_past_end.usdc", toc_past_end, Malformed("past the end")),
        (
            "truncated.usdc",
            usdc[..usdc.len() / 2].to_vec(),
            Malformed("past the end"),
        ),
        (
            "text.usdc",
            VALID_USDA.as_bytes().to_vec(),
            Malformed("not a crate file"),
        ),
        ("empty.usdc", vec![], Malformed("needs 8 bytes")),
    ]
}

/// A zip archive of `(name, bytes)` entries, deflated or stored.
fn zip_of(entries: &[(&str, &[u8])], deflate: bool) -> Vec<u8> {
    use std::io::Write as _;
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let method = if deflate {
        zip::CompressionMethod::Deflated
    } else {
        zip::CompressionMethod::Stored
    };
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(method)
        .last_modified_time(zip::DateTime::default());
    for (name, bytes) in entries {
        w.start_file(*name, options).unwrap();
        w.write_all(bytes).unwrap();
    }
    w.finish().unwrap().into_inner()
}

/// The `.usdz` part of the corpus.
fn usdz_corpus() -> Vec<(&'static str, Vec<u8>, Expect)> {
    use Expect::*;
    let usdc = valid_usdc();
    let old = usdc_corpus().remove(0).1;
    vec![
        (
            "deflated_layer.usdz",
            zip_of(&[("groom.usdc", &usdc)], true),
            Malformed("USDZ requires stored (uncompressed) entries"),
        ),
        (
            "no_layer.usdz",
            zip_of(&[("texture.png", b"not a layer")], false),
            Malformed("holds no USD layer"),
        ),
        (
            "nested.usdz",
            zip_of(
                &[("inner.usdz", &zip_of(&[("groom.usdc", &usdc)], false))],
                false,
            ),
            Malformed("nested package"),
        ),
        (
            "old_crate_layer.usdz",
            zip_of(&[("groom.usdc", &old)], false),
            Malformed("layer groom.usdc of the package: USD crate file: crate version 0.3.0"),
        ),
        (
            "damaged_layer.usdz",
            {
                // A byte of the stored layer changed: the entry's CRC-32 no longer matches.
                let mut z = zip_of(&[("groom.usdc", &usdc)], false);
                let at = z.windows(8).position(|w| w == b"PXR-USDC").unwrap() + 200;
                z[at] ^= 0x5a;
                z
            },
            Malformed("is damaged: its CRC-32"),
        ),
        (
            "encrypted_layer.usdz",
            {
                // The encrypted flag (bit 0 of the general purpose flags) set in the local
                // header and the central directory.
                let mut z = zip_of(&[("groom.usdc", &usdc)], false);
                z[6] |= 1;
                let central = z
                    .windows(4)
                    .rposition(|w| w == [0x50, 0x4b, 0x01, 0x02])
                    .unwrap();
                z[central + 8] |= 1;
                z
            },
            Malformed("is encrypted"),
        ),
        ("not_zip.usdz", usdc, Malformed("not a USDZ package")),
    ]
}

/// The `.abc` part of the corpus: the PyAlembic fixture, damaged where the Ogawa container
/// points.
fn abc_corpus() -> Vec<(&'static str, Vec<u8>, Expect)> {
    use Expect::*;
    let abc = std::fs::read(common::fixtures().join("alembic/two_objects.abc")).unwrap();
    let u64_at = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let root = u64_at(&abc, 8) as usize;
    // Root group children: 2 is the top object's group, 5 the indexed metadata's data.
    let top = u64_at(&abc, root + 8 + 8 * 2) as usize;
    let metadata = (u64_at(&abc, root + 8 + 8 * 5) & !(1 << 63)) as usize;
    let mut looping = abc.clone();
    // The top object's first child object is the top object itself.
    looping[top + 8 + 8..top + 16 + 8].copy_from_slice(&(top as u64).to_le_bytes());
    let mut past_end = abc.clone();
    past_end[metadata..metadata + 8].copy_from_slice(&(1_u64 << 62).to_le_bytes());
    let mut absurd = abc.clone();
    absurd[root..root + 8].copy_from_slice(&(1_u64 << 60).to_le_bytes());
    let mut not_frozen = abc.clone();
    not_frozen[5] = 0;
    let mut hdf5 = b"\x89HDF\r\n\x1a\n".to_vec();
    hdf5.resize(64, 0);
    vec![
        (
            "empty.abc",
            vec![],
            Malformed("shorter than the 16-byte header"),
        ),
        ("hdf5.abc", hdf5, Malformed("no Ogawa header")),
        ("not_frozen.abc", not_frozen, Malformed("not frozen")),
        (
            "truncated.abc",
            abc[..abc.len() / 2].to_vec(),
            Malformed("past the end of the file"),
        ),
        (
            "looping_groups.abc",
            looping,
            Malformed("group offsets loop"),
        ),
        (
            "size_past_end.abc",
            past_end,
            Malformed("claims 4611686018427387904 bytes"),
        ),
        (
            "absurd_count.abc",
            absurd,
            Malformed("claims 1152921504606846976 children"),
        ),
    ]
}

/// Every corpus file: name, bytes, expected error.
fn corpus() -> Vec<(&'static str, Vec<u8>, Expect)> {
    let mut all = corpus_of_text_and_legacy_formats();
    all.extend(usdc_corpus());
    all.extend(usdz_corpus());
    all.extend(abc_corpus());
    all
}

fn corpus_of_text_and_legacy_formats() -> Vec<(&'static str, Vec<u8>, Expect)> {
    use Expect::*;
    let hair = valid_hair();
    let tfx = valid_tfx();
    let mut wrong_counts_hair = hair.clone();
    wrong_counts_hair[8..12].copy_from_slice(&7_u32.to_le_bytes());
    let mut trailing_hair = hair.clone();
    trailing_hair.extend_from_slice(&[0; 12]);
    let mut bad_magic = hair.clone();
    bad_magic[..4].copy_from_slice(b"HAIX");
    vec![
        ("empty.hair", vec![], Malformed("empty file")),
        ("empty.tfx", vec![], Malformed("empty file")),
        ("empty.usda", vec![], Malformed("empty file")),
        ("empty.json", vec![], Malformed("empty file")),
        ("empty.obj", vec![], Malformed("no polylines")),
        ("bad_magic.hair", bad_magic, Malformed("bad magic \"HAIX\"")),
        (
            "hair_renamed.tfx",
            hair.clone(),
            Malformed("unsupported TressFX version"),
        ),
        (
            "truncated_header.hair",
            hair[..70].to_vec(),
            Malformed("truncated: the 128-byte header"),
        ),
        (
            "truncated_points.hair",
            hair[..150].to_vec(),
            Malformed("truncated: the points array needs 72 bytes at byte offset 132"),
        ),
        (
            "wrong_counts.hair",
            wrong_counts_hair,
            Malformed("header says 7 points"),
        ),
        (
            "trailing_bytes.hair",
            trailing_hair,
            Malformed("12 bytes after the last array"),
        ),
        (
            "truncated_header.tfx",
            tfx[..100].to_vec(),
            Malformed("truncated: the 160-byte header"),
        ),
        (
            "truncated_positions.tfx",
            tfx[..200].to_vec(),
            Malformed("truncated: the vertex positions"),
        ),
        (
            "nan.obj",
            VALID_OBJ.replace("v 0 1 0", "v 0 NaN 0").into_bytes(),
            Invalid(Some(0), Some(1), "non-finite point"),
        ),
        (
            "nan.json",
            VALID_JSON.replace("[0, 1, 0]", "[0, NaN, 0]").into_bytes(),
            Malformed("line 3"),
        ),
        (
            "nan.usda",
            VALID_USDA.replace("(1, 1, 0)", "(1, nan, 0)").into_bytes(),
            Invalid(Some(1), Some(1), "non-finite point"),
        ),
        (
            "inf_width.usda",
            VALID_USDA
                .replace("[0.1, 0.1, 0.1, 0.1", "[0.1, 0.1, inf, 0.1")
                .into_bytes(),
            Invalid(Some(0), Some(2), "non-finite width"),
        ),
        (
            "wrong_counts.obj",
            VALID_OBJ.replace("l 4 5 6", "l 4 5 7").into_bytes(),
            Malformed("line 8: vertex index 7 is out of range"),
        ),
        (
            "wrong_counts.json",
            VALID_JSON.replace("[3, 3]", "[3, 4]").into_bytes(),
            Invalid(None, None, "sum to 7 but there are 6 points"),
        ),
        (
            "wrong_counts.usda",
            VALID_USDA.replace("[3, 3]", "[3, 2]").into_bytes(),
            Invalid(None, None, "sum to 5 but there are 6 points"),
        ),
        (
            "primvar_wrong_length.usda",
            VALID_USDA
                .replace("[0, 0.5, 1, 0, 0.5, 1]", "[0, 0.5, 1, 0, 0.5]")
                .into_bytes(),
            Invalid(
                None,
                None,
                "primvars:map has 5 values, but vertex interpolation needs 6",
            ),
        ),
        (
            "primvar_wrong_length.json",
            VALID_JSON
                .replace("[0, 0.5, 1, 0, 0.5, 1]", "[0, 0.5, 1, 0, 0.5]")
                .into_bytes(),
            Invalid(None, None, "primvar 'map' has 5 values"),
        ),
        (
            "negative_width.json",
            VALID_JSON
                .replace("[0.1, 0.1, 0.1", "[0.1, -0.1, 0.1")
                .into_bytes(),
            Invalid(Some(0), Some(1), "negative width"),
        ),
        (
            "zero_length_segment.json",
            VALID_JSON.replace("[0, 2, 0.5]", "[0, 1, 0]").into_bytes(),
            Invalid(
                Some(0),
                Some(2),
                "zero-length segment between vertices 1 and 2",
            ),
        ),
        (
            "short_strand.obj",
            VALID_OBJ.replace("l 4 5 6", "l 4 5").into_bytes(),
            Invalid(Some(1), None, "only 2 points"),
        ),
        (
            "bad_version.json",
            VALID_JSON
                .replace("\"version\": 1", "\"version\": 2")
                .into_bytes(),
            Malformed("unsupported preload-groom version 2"),
        ),
        (
            "other_format.json",
            VALID_JSON
                .replace("preload-groom", "some-groom")
                .into_bytes(),
            Malformed("unknown format \"some-groom\""),
        ),
        (
            "not_json.json",
            b"HAIR this is not JSON".to_vec(),
            Malformed("invalid"),
        ),
        (
            "cubic.usda",
            VALID_USDA.replace("linear", "cubic").into_bytes(),
            Invalid(None, None, "only linear BasisCurves"),
        ),
        (
            "syntax_error.usda",
            VALID_USDA
                .replace("(1, 2, 0.5)]", "(1, 2, 0.5]")
                .into_bytes(),
            Malformed("USD text parse error at line"),
        ),
        (
            "not_utf8.usda",
            [b"#usda 1.0\n".as_slice(), &[0xff, 0xfe, 0x00]].concat(),
            Malformed("not UTF-8"),
        ),
        ("binary.obj", tfx.clone(), Malformed("not UTF-8")),
    ]
}

#[test]
fn corpus_sources_are_valid_before_breaking() {
    let options = ReadOptions::default();
    read_bytes(Format::Hair, &valid_hair(), &options).unwrap();
    read_bytes(Format::Tfx, &valid_tfx(), &options).unwrap();
    read_bytes(Format::Usda, VALID_USDA.as_bytes(), &options).unwrap();
    read_bytes(Format::Json, VALID_JSON.as_bytes(), &options).unwrap();
    read_bytes(Format::Obj, VALID_OBJ.as_bytes(), &options).unwrap();
    read_bytes(Format::Usdc, &valid_usdc(), &options).unwrap();
}

#[test]
fn every_damaged_byte_of_a_crate_file_is_caught_before_openusd_reads_it() {
    // Each byte of a valid .usdc set to a few values: the read succeeds or fails cleanly, and
    // never by a panic inside openusd (which the reader would report as "openusd panicked"):
    // the guard refuses every such file first.
    let pxr = std::fs::read(common::fixtures().join("usd_core/pxr_curves.usdc")).unwrap();
    for usdc in [valid_usdc(), pxr] {
        damage_every_byte(&usdc);
    }
}

fn damage_every_byte(usdc: &[u8]) {
    let options = ReadOptions::default();
    read_bytes(Format::Usdc, usdc, &options).unwrap();
    let (mut failed, mut read) = (0, 0);
    for i in 0..usdc.len() {
        // Every 17th value, all bits, and the neighbours of the byte's own value (every value
        // of every byte of both files was run once by hand: 17 s, all clean).
        let own = usdc[i];
        let values =
            (0..=255u8)
                .step_by(17)
                .chain([0xff, own ^ 1, own.wrapping_add(1), own ^ 0x80]);
        for value in values {
            if value == usdc[i] {
                continue;
            }
            let mut b = usdc.to_vec();
            b[i] = value;
            match read_bytes(Format::Usdc, &b, &options) {
                Ok(_) => read += 1,
                Err(e) => {
                    let text = e.to_string();
                    assert!(
                        !text.contains("panicked"),
                        "byte {i} set to {value:#04x}: {text}"
                    );
                    assert!(
                        matches!(e, GroomError::Malformed { .. } | GroomError::Invalid { .. }),
                        "byte {i} set to {value:#04x}: {text}"
                    );
                    failed += 1;
                }
            }
        }
    }
    assert!(failed > 100 && read > 0, "{failed} failed, {read} read");
    for len in 0..usdc.len() {
        let e = read_bytes(Format::Usdc, &usdc[..len], &options).unwrap_err();
        assert!(!e.to_string().contains("panicked"), "cut at {len}: {e}");
    }
}

#[test]
fn every_corpus_file_gives_its_error_naming_the_file() {
    let mut committed: Vec<String> = std::fs::read_dir(dir())
        .expect("fixtures/format_cases/malformed exists")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "README.md")
        .collect();
    committed.sort();
    let mut listed: Vec<String> = corpus().iter().map(|(n, _, _)| n.to_string()).collect();
    listed.sort();
    assert_eq!(
        committed, listed,
        "the committed corpus and corpus() disagree"
    );

    for (name, bytes, expect) in corpus() {
        let path = dir().join(name);
        assert_eq!(
            std::fs::read(&path).unwrap(),
            bytes,
            "{name} differs from corpus()"
        );
        let err = read(&path).expect_err(name);
        let text = err.to_string();
        assert!(
            text.starts_with(&path.display().to_string()),
            "{name}: {text}"
        );
        match (expect, &err) {
            (Expect::Malformed(fragment), GroomError::Malformed { message, .. }) => {
                assert!(
                    message.contains(fragment),
                    "{name}: '{fragment}' not in: {text}"
                );
            }
            (
                Expect::Invalid(strand, vertex, fragment),
                GroomError::Invalid {
                    strand: s,
                    vertex: v,
                    message,
                    ..
                },
            ) => {
                assert_eq!((*s, *v), (strand, vertex), "{name}: {text}");
                assert!(
                    message.contains(fragment),
                    "{name}: '{fragment}' not in: {text}"
                );
            }
            _ => panic!("{name}: expected {expect:?}, got {err:?}"),
        }
    }
}

/// Read `bytes` as `format` from the file `case.<ext>` in `dir` (overwritten each call), so
/// that an error must name it.
fn read_as(dir: &Path, format: Format, bytes: &[u8]) -> (PathBuf, Result<Groom, GroomError>) {
    let path = dir.join(format!("case.{}", format.extension()));
    std::fs::write(&path, bytes).unwrap();
    let result = read(&path);
    (path, result)
}

/// A bad-input error (malformed or invalid, never I/O or format) whose message names `path`.
fn assert_clean_error(path: &Path, result: Result<Groom, GroomError>, case: &str) -> GroomError {
    let err = result.expect_err(case);
    let text = err.to_string();
    assert!(
        matches!(
            err,
            GroomError::Malformed { .. } | GroomError::Invalid { .. }
        ),
        "{case}: {err:?}"
    );
    assert!(
        text.starts_with(&path.display().to_string()),
        "{case}: the error does not name the file: {text}"
    );
    err
}

/// The outcome a damaged input must have.
#[derive(Debug, Clone, Copy)]
enum Outcome {
    /// Read as the undamaged groom, exactly.
    Same,
    /// Read with the undamaged groom's curves and points (other data may change).
    SamePoints,
    /// An error of this kind (naming the file) whose message contains the text.
    Fails(Expect),
}

/// Check `result` against `outcome`, with `valid` the undamaged groom.
fn check_outcome(
    path: &Path,
    result: Result<Groom, GroomError>,
    outcome: Outcome,
    valid: &Groom,
    case: &str,
) {
    match outcome {
        Outcome::Same => assert_eq!(&result.expect(case), valid, "{case}"),
        Outcome::SamePoints => {
            let groom = result.expect(case);
            assert_eq!(
                (&groom.curve_vertex_counts, &groom.points),
                (&valid.curve_vertex_counts, &valid.points),
                "{case}"
            );
        }
        Outcome::Fails(expect) => {
            let err = assert_clean_error(path, result, case);
            let (GroomError::Malformed { message, .. } | GroomError::Invalid { message, .. }) =
                &err
            else {
                unreachable!("assert_clean_error admits these two only")
            };
            let fragment = match expect {
                Expect::Malformed(f) => {
                    assert!(matches!(err, GroomError::Malformed { .. }), "{case}: {err}");
                    f
                }
                Expect::Invalid(strand, vertex, f) => {
                    let GroomError::Invalid {
                        strand: s,
                        vertex: v,
                        ..
                    } = &err
                    else {
                        panic!("{case}: expected an invalid groom, got {err}")
                    };
                    assert_eq!((*s, *v), (strand, vertex), "{case}: {err}");
                    f
                }
            };
            assert!(
                message.contains(fragment),
                "{case}: '{fragment}' not in: {err}"
            );
        }
    }
}

#[test]
fn every_reader_survives_every_corpus_file() {
    // Read each file as every format: a clean error naming the file, except the two files whose
    // bytes are a valid groom of another format.
    let dir = tempfile::tempdir().unwrap();
    let options = ReadOptions::default();
    let valid_hair = read_bytes(Format::Hair, &valid_hair(), &options).unwrap().0;
    let valid_tfx = read_bytes(Format::Tfx, &valid_tfx(), &options).unwrap().0;
    for (name, bytes, _) in corpus() {
        for format in Format::ALL {
            let case = format!("{name} read as {format}");
            let (path, result) = read_as(dir.path(), format, &bytes);
            match (name, format) {
                ("hair_renamed.tfx", Format::Hair) => assert_eq!(result.unwrap(), valid_hair),
                ("binary.obj", Format::Tfx) => assert_eq!(result.unwrap(), valid_tfx),
                ("text.usdc", Format::Usda | Format::Usd)
                | ("not_zip.usdz", Format::Usdc | Format::Usd) => {
                    result.unwrap();
                }
                _ => {
                    assert_clean_error(&path, result, &case);
                }
            }
        }
    }
}

#[test]
fn every_truncation_of_a_valid_file_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReadOptions::default();
    for (format, bytes) in [(Format::Hair, valid_hair()), (Format::Tfx, valid_tfx())] {
        for len in 0..bytes.len() {
            let (path, result) = read_as(dir.path(), format, &bytes[..len]);
            let e = assert_clean_error(&path, result, &format!("{format} cut at {len}"));
            assert!(
                matches!(e, GroomError::Malformed { .. }),
                "{format} cut at {len}: {e}"
            );
        }
    }
    for (format, text) in [
        (Format::Usda, VALID_USDA),
        (Format::Json, VALID_JSON),
        (Format::Obj, VALID_OBJ),
    ] {
        let valid = read_bytes(format, text.as_bytes(), &options).unwrap().0;
        let first_strand = (vec![3], valid.strand_points(0).to_vec());
        // A cut that drops only the final newline is still the whole groom; an OBJ cut right
        // after the first polyline (with or without its newline) is a valid one-strand groom.
        // Every other cut fails.
        let first_line_end = VALID_OBJ.find("l 1 2 3").unwrap() + "l 1 2 3".len();
        for len in (0..text.len()).filter(|&l| text.is_char_boundary(l)) {
            let case = format!("{format} cut at {len} of {}", text.len());
            let (path, result) = read_as(dir.path(), format, &text.as_bytes()[..len]);
            if len == text.len() - 1 {
                assert_eq!(result.expect(&case), valid, "{case}");
            } else if format == Format::Obj && (len == first_line_end || len == first_line_end + 1)
            {
                let groom = result.expect(&case);
                assert_eq!(
                    (groom.curve_vertex_counts, groom.points),
                    first_strand,
                    "{case}"
                );
            } else {
                assert_clean_error(&path, result, &case);
            }
        }
    }
}

/// The outcome of a file with one header byte (index) set to a value different from its own.
type HeaderOutcome = fn(usize, u8) -> Outcome;

/// What a `.hair` file must give with header byte `i` set to `value` (a changed byte).
fn hair_header_outcome(i: usize, value: u8) -> Outcome {
    use Expect::*;
    use Outcome::*;
    match i {
        0..4 => Fails(Malformed("bad magic")),
        4 if value == 0 => Fails(Malformed("segments add up to 0 points")),
        4..8 => Fails(Malformed("truncated: the segments array")),
        8..12 => Fails(Malformed("the header says")),
        12 if value == 0 => Fails(Malformed("no points array")),
        // More arrays flagged than the file holds.
        12 => Fails(Malformed("truncated: the thickness array")),
        // The default thickness becomes the widths: the sign bit makes them negative.
        23 if value >= 0x80 => Fails(Invalid(Some(0), Some(0), "negative width")),
        20..24 => SamePoints,
        // Undefined flag bits, the default segment count (the file has a segments array), the
        // default transparency and colour (not read into a groom), the info text.
        _ => Same,
    }
}

/// What a `.tfx` file must give with header byte `i` set to `value` (a changed byte).
fn tfx_header_outcome(i: usize, value: u8) -> Outcome {
    use Expect::*;
    use Outcome::*;
    match i {
        // The low mantissa bytes of the f32 version 4.0: still a 4.x file.
        0 | 1 => Same,
        2 | 3 => Fails(Malformed("unsupported TressFX version")),
        4 if value == 0 => Fails(Invalid(None, None, "contains no strands")),
        8 if value == 0 => Fails(Malformed("strands of 0 vertices")),
        4..12 => Fails(Malformed("truncated: the vertex positions")),
        // The positions offset (160): below it points into the header, above it past the end.
        12 if value < 160 => Fails(Malformed("points into the 160-byte header")),
        12..16 => Fails(Malformed("truncated: the vertex positions")),
        // Offsets and counts of arrays this reader does not read, and padding.
        _ => Same,
    }
}

#[test]
fn corrupted_header_bytes_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReadOptions::default();
    let cases: [(Format, Vec<u8>, usize, HeaderOutcome); 2] = [
        (Format::Hair, valid_hair(), 128, hair_header_outcome),
        (Format::Tfx, valid_tfx(), 160, tfx_header_outcome),
    ];
    for (format, bytes, header, outcome) in cases {
        let valid = read_bytes(format, &bytes, &options).unwrap().0;
        for i in 0..header {
            for value in [0x00, 0x7f, 0xff] {
                let mut b = bytes.clone();
                b[i] = value;
                let expected = if value == bytes[i] {
                    Outcome::Same
                } else {
                    outcome(i, value)
                };
                let (path, result) = read_as(dir.path(), format, &b);
                let case = format!("{format} header byte {i} set to {value:#04x}");
                check_outcome(&path, result, expected, &valid, &case);
            }
        }
    }
}

#[test]
#[ignore = "rewrites fixtures/format_cases/malformed from corpus(); run after changing it"]
fn write_malformed_corpus() {
    std::fs::create_dir_all(dir()).unwrap();
    for (name, bytes, _) in corpus() {
        std::fs::write(dir().join(name), bytes).unwrap();
    }
}

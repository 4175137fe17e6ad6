//! The rest-points and pinned property names are configurable ([`UsdNames`]); files written
//! under other names read back the same, found by their `customData` marker.

use crate::common;
use preload_groom::{Format, ReadOptions, UsdNames, read_bytes, write_bytes_with_names};

fn names(rest: &str, pinned: &str) -> UsdNames {
    UsdNames {
        rest_points: rest.into(),
        pinned: pinned.into(),
    }
}

#[test]
fn a_result_written_under_other_names_reads_back_the_same() {
    let g = common::rounded_to_f32(&common::small_full_groom());
    for n in [
        names("primvars:rest", "primvars:preload:pinned"),
        names("primvars:__Pref", "primvars:pinned"),
        names("restShapePoints", "primvars:preload:pinned"),
        UsdNames::default(),
    ] {
        for format in [Format::Usda, Format::Usdc, Format::Usdz] {
            let bytes = write_bytes_with_names(format, &g, &n).unwrap();
            let back = read_bytes(format, &bytes, &ReadOptions::default())
                .unwrap_or_else(|e| panic!("{n:?} via {format}: {e}"))
                .0;
            assert_eq!(back, g, "{n:?} via {format}");
        }
        let text =
            String::from_utf8(write_bytes_with_names(Format::Usda, &g, &n).unwrap()).unwrap();
        assert!(
            text.contains(&format!("point3d[] {} = [", n.rest_points)),
            "{n:?}: {text}"
        );
        assert!(text.contains(&format!("bool[] {} = [", n.pinned)), "{n:?}");
        assert_eq!(
            text.contains("preload = \"restPoints\""),
            n.rest_points != UsdNames::default().rest_points,
            "{n:?}: the marker is written for other names only"
        );
    }
}

#[test]
fn unusable_names_are_refused() {
    let g = common::small_full_groom();
    for n in [
        names("points", "primvars:preload:pinned"),
        names("primvars:rest", "primvars:rest"),
        names("primvars:rest:indices", "primvars:pinned"),
        names("primvars:a b", "primvars:pinned"),
        names("", "primvars:pinned"),
    ] {
        let e = write_bytes_with_names(Format::Usdc, &g, &n).unwrap_err();
        assert!(e.to_string().contains("_name"), "{n:?}: {e}");
    }
    // A primvar of the groom may not take a name the result is written under.
    let mut g = common::small_full_groom();
    g.primvars
        .insert("rest".into(), vec![0.0; g.vertex_count()]);
    let e = write_bytes_with_names(Format::Usda, &g, &names("primvars:rest", "primvars:pinned"))
        .unwrap_err();
    assert!(e.to_string().contains("collides"), "{e}");
}

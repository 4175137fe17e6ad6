//! The pipeline's public API: error texts (the CLI prints them), the backend builder, the
//! preload settings and the residual.

use preload_groom::{GenerateParams, Groom, Style};
use preload_optimizer::Method;
use preload_pipeline::{
    BackendKind, BackendSpec, Config, PipelineError, PreloadOverrides, SimContext, fmt_num,
    residuals,
};
use preload_sim::{Material, ModelKind};
use std::path::Path;

fn cantilever() -> Groom {
    let mut g = preload_groom::generate(&GenerateParams {
        points: 11,
        length: 0.05,
        ..GenerateParams::for_style(Style::Cantilever)
    })
    .unwrap();
    g.widths = None;
    g
}

#[test]
fn config_errors_name_the_item_and_the_key() {
    let message = |set: &str| Config::load(None, &[set.into()]).unwrap_err().to_string();
    assert_eq!(
        message("nokey"),
        "--set nokey: expected key=value, e.g. material.model=mass-spring"
    );
    assert_eq!(message("a..b=1"), "--set a..b=1: empty key segment");
    assert_eq!(
        message("settle.max_iterations=0"),
        "settle.max_iterations must be at least 1"
    );
    assert!(message("material.radius=-1").starts_with("material.radius "));
    assert_eq!(message("material.colour=3"), "--set: invalid configuration");
}

#[test]
fn newton_with_colliders_is_an_error_naming_the_scene() {
    let mut groom = cantilever();
    let err = SimContext::new(Config::default(), Some(Path::new("head.toml")), &mut groom)
        .err()
        .unwrap();
    assert!(matches!(err, PipelineError::CollidersNeedQp { .. }));
    assert_eq!(
        err.to_string(),
        "head.toml: colliders need the qp backend (--backend qp)"
    );
}

#[test]
fn the_context_applies_units_and_settles_with_either_backend() {
    for backend in [BackendKind::Newton, BackendKind::Qp] {
        let mut config = Config::load(None, &["scene.units_per_meter=100".into()]).unwrap();
        config.settle.backend = backend;
        let mut groom = cantilever();
        let ctx = SimContext::new(config, None, &mut groom).unwrap();
        assert_eq!(groom.units_per_meter, 100.0);
        assert_eq!(ctx.load.gravity, [0.0, -9.81, 0.0]);
        let settled = ctx
            .backend
            .settle(
                &ctx.physical_view(&groom),
                &ctx.load,
                &preload_settle::Pins::none(1),
                None,
            )
            .unwrap();
        assert!(settled.strands[0].report.status.is_converged());
    }
}

#[test]
fn backend_settings_are_validated() {
    let material = Material {
        radius: -1.0,
        ..Default::default()
    };
    let err = BackendSpec::newton(ModelKind::Der, material)
        .build()
        .err()
        .unwrap();
    assert!(err.to_string().contains("material.radius"), "{err}");
    assert!(
        BackendSpec::newton(ModelKind::MassSpring, Material::default())
            .build()
            .is_ok()
    );
}

#[test]
fn preload_overrides_replace_the_configured_values_and_are_validated() {
    let config = Config::default();
    let settings = config
        .preload_settings(&PreloadOverrides {
            method: Some(Method::Fast),
            steps: Some(7),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(settings.method, Method::Fast);
    assert_eq!(settings.steps, 7);
    assert_eq!(settings.tolerance, config.preload.tolerance);
    let err = config
        .preload_settings(&PreloadOverrides {
            step_size: Some(0.0),
            ..Default::default()
        })
        .unwrap_err();
    assert!(err.to_string().contains("step_size"), "{err}");
}

#[test]
fn residuals_are_distances_over_strand_length() {
    let goal = cantilever();
    assert!(residuals(&goal, &goal).unwrap().iter().all(|&r| r == 0.0));
    let mut moved = goal.clone();
    let tip = moved.points.len() - 1;
    moved.points[tip][1] -= 0.005;
    let r = residuals(&moved, &goal).unwrap();
    assert!((r[tip] - 0.1).abs() < 1e-12, "{}", r[tip]);
    let mut other = goal.clone();
    other.remove_strands(&[0]);
    assert!(matches!(
        residuals(&other, &goal),
        Err(PipelineError::ReferenceMismatch)
    ));
}

#[test]
fn numbers_format_for_captions() {
    assert_eq!(fmt_num(0.0), "0");
    assert_eq!(fmt_num(1.5), "1.5");
    assert_eq!(fmt_num(2e-7), "2.000e-7");
}

/// A shard is validated like any input: a result edited and signed again (a compensation of
/// 7, a rest point of 1e300, a converged strand with a residual of 0.9) is refused, and parts
/// computed against different collider meshes do not agree.
#[test]
fn shards_are_validated_and_compared_by_every_file_they_depend_on() {
    use preload_pipeline::shard::{FileDigest, Shard};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus/shard/run_part.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let shard = Shard::from_text(&text, "part.json").unwrap();
    let resigned = |edit: &dyn Fn(&mut Shard)| {
        let mut s = shard.clone();
        edit(&mut s);
        let bytes = s.encode().unwrap();
        Shard::from_text(std::str::from_utf8(&bytes).unwrap(), "edited.json")
    };
    let refused = |edit: &dyn Fn(&mut Shard), expected: &str| {
        let e = resigned(edit).expect_err(expected).to_string();
        assert!(e.contains(expected), "{e}");
    };
    refused(
        &|s| s.preload.as_mut().unwrap().compensation[3] = 7.0,
        "outside [0, 1]",
    );
    refused(
        &|s| s.preload.as_mut().unwrap().rest_points[2][1] = 1e300,
        "not a finite position",
    );
    refused(
        &|s| s.preload.as_mut().unwrap().report.strands[0].residual = 0.9,
        "above the tolerance",
    );
    refused(
        &|s| s.preload.as_mut().unwrap().report.strands[1].consistency = Some(0.2),
        "second-start difference",
    );
    refused(
        &|s| {
            s.preload.as_mut().unwrap().report.strands[0].failure =
                Some(preload_optimizer::StrandFailure::Inconsistent)
        },
        "disagree",
    );
    // Unsigned edits are refused by the digest.
    let edited = text.replacen("\"converged\": true", "\"converged\": false", 1);
    assert_ne!(edited, text);
    let e = Shard::from_text(&edited, "edited.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("do not match its digest"), "{e}");
    // Another collider mesh: the parts are not of one result.
    let mut other = resigned(&|_| {}).unwrap();
    assert_eq!(shard.agrees_with(&other), None);
    other.collider_meshes.push(FileDigest {
        path: "/meshes/head.obj".into(),
        digest: "fnv1a64:0000000000000000:0".into(),
    });
    assert_eq!(shard.agrees_with(&other), Some("collider meshes"));
}

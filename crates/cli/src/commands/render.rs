//! `preload render`: grooms drawn to a PNG.

use crate::files::{Files, Output};
use crate::output::{Outcome, Verbosity, fmt_num, outln};
use anyhow::{Context, Result, bail};
use preload_groom::Groom;
use preload_pipeline::max_residual;
use std::path::{Path, PathBuf};

use super::*;

/// How `preload render` colours strands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ColourBy {
    /// One colour.
    Uniform,
    /// Per-vertex distance to `--reference`, relative to strand length.
    Residual,
    /// Pinned vertices in red.
    Pinned,
}

/// The image of `preload render` and `preload figure`.
#[derive(Debug, clap::Args)]
pub struct ImageArgs {
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Camera.
    #[arg(long, default_value = "front")]
    pub view: preload_render::View,
    /// Whole image size, WxH pixels (default 600 per panel by 720: 1800x720 for `figure`).
    #[arg(long)]
    pub size: Option<String>,
}

impl ImageArgs {
    /// The whole image size for `panels` panels in one row (`--size`, else the default),
    /// checked that the panels fit, so that a bad size is refused before any work.
    pub(crate) fn checked_size(&self, panels: usize) -> Result<(u32, u32)> {
        let (w, h) = match self.size.as_deref() {
            Some(s) => preload_render::parse_size(s)?,
            None => preload_render::default_size(panels),
        };
        preload_render::Layout::new(w, h, panels)?;
        Ok((w, h))
    }
}

/// Arguments of `preload render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Grooms to draw, one panel each.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub image: ImageArgs,
    /// Colouring.
    #[arg(long, value_enum, default_value_t = ColourBy::Uniform)]
    pub colour: ColourBy,
    /// Goal groom the residual colouring measures against (same strands and vertices).
    #[arg(long, value_name = "FILE")]
    pub reference: Option<PathBuf>,
    /// Colour by this per-vertex primvar, in [0, 1] (the artist map, or `preload:compensation`
    /// of a preloaded file: how much gravity each vertex compensates); instead of `--colour`.
    #[arg(long, value_name = "NAME")]
    pub map: Option<String>,
    /// Collider scene to draw (TOML, groom units).
    #[arg(long, value_name = "FILE")]
    pub colliders: Option<PathBuf>,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// Draw `panels` as `image` says (size by panel count unless given), with the collider scene
/// file `colliders` behind the strands. Returns the image size.
pub(crate) fn draw(
    panels: Vec<preload_render::Panel<'_>>,
    (w, h): (u32, u32),
    image: &ImageArgs,
    colliders: Option<&preload_qp::Scene>,
) -> Result<(Vec<u8>, u32, u32)> {
    let mut figure = preload_render::Figure::new(panels, w, h);
    figure.view = image.view;
    if let Some(scene) = colliders {
        figure.colliders = preload_pipeline::collider_shapes(scene);
    }
    Ok((preload_render::render_png(&figure)?, w, h))
}

/// The collider scene at `path`, its meshes registered with the command's `files` (and
/// checked against its outputs) before anything is drawn.
pub(crate) fn load_scene(
    path: Option<&Path>,
    files: &mut Files,
) -> Result<Option<preload_qp::Scene>> {
    let Some(path) = path else {
        return Ok(None);
    };
    let scene = preload_qp::Scene::load(path)?;
    files.add_collider_meshes(&scene.mesh_files)?;
    Ok(Some(scene))
}

/// `preload render`.
pub fn render(args: &RenderArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut files = Files::new();
    for file in &args.files {
        files.read("input", Some(file));
    }
    files
        .read("reference", args.reference.as_deref())
        .read("collider scene", args.colliders.as_deref())
        .write("image", Some(&args.image.output), Output::Image)
        .check()?;
    let size = args.image.checked_size(args.files.len())?;
    let scene = load_scene(args.colliders.as_deref(), &mut files)?;
    let grooms: Vec<Groom> = args
        .files
        .iter()
        .map(|f| load_groom(f, args.read, verbosity))
        .collect::<Result<_>>()?;
    let reference = match (&args.reference, args.colour) {
        (Some(path), _) => Some(load_groom(path, args.read, verbosity)?),
        (None, ColourBy::Residual) => bail!("--colour residual needs --reference GOAL"),
        (None, _) => None,
    };
    if args.map.is_some() && args.colour != ColourBy::Uniform {
        bail!("--map colours by the map: it cannot be combined with --colour");
    }
    let mut panels = Vec::new();
    let mut scale = 0.0f64;
    let mut all_residuals = Vec::new();
    for (groom, file) in grooms.iter().zip(&args.files) {
        let r = match &reference {
            Some(reference) => Some(
                preload_pipeline::residuals(groom, reference)
                    .with_context(|| format!("{}", file.display()))?,
            ),
            None => None,
        };
        if let Some(r) = &r {
            scale = scale.max(max_residual(r));
        }
        all_residuals.push(r);
    }
    for ((groom, file), r) in grooms.iter().zip(&args.files).zip(all_residuals) {
        let mut panel = preload_render::Panel::new(file_name(file), groom);
        if let Some(r) = r {
            panel = panel.with_caption(format!("max residual {} L", fmt_num(max_residual(&r))));
            if args.colour == ColourBy::Residual {
                panel = panel.with_colouring(preload_render::Colouring::ByResidual {
                    values: r,
                    scale_max: Some(scale),
                });
            }
        }
        if let Some(name) = &args.map {
            // A preload that compensated everything writes no compensation primvar: all 1.
            let all_compensated;
            let values = if name == preload_optimizer::COMPENSATION_PRIMVAR
                && !groom.primvars.contains_key(name)
            {
                all_compensated = vec![1.0; groom.vertex_count()];
                &all_compensated[..]
            } else {
                preload_pipeline::primvar(groom, name)
                    .with_context(|| file.display().to_string())?
            };
            let (lo, hi) = values
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            for (s, range) in groom.strand_ranges().into_iter().enumerate() {
                let start = range.start;
                if let Some(i) = range.clone().find(|&i| !(0.0..=1.0).contains(&values[i])) {
                    bail!(
                        "{}: --map {name}: strand {s}, vertex {}: {} is not in [0, 1]",
                        file.display(),
                        i - start,
                        values[i]
                    );
                }
            }
            panel = panel
                .with_colouring(preload_render::Colouring::ByResidual {
                    values: values.to_vec(),
                    scale_max: Some(1.0),
                })
                .with_caption(format!("{name}: {} to {}", fmt_num(lo), fmt_num(hi)));
        }
        if args.colour == ColourBy::Pinned {
            let pinned = groom
                .pinned
                .as_ref()
                .map(|p| p.iter().filter(|&&b| b).count())
                .unwrap_or(0);
            panel = panel
                .with_colouring(preload_render::Colouring::ByPinned)
                .with_caption(format!("{pinned} pinned vertices"));
        }
        panels.push(panel);
    }
    let count = panels.len();
    let (png, w, h) = draw(panels, size, &args.image, scene.as_ref())?;
    crate::output::write_bytes_atomic(&png, &args.image.output)?;
    if verbosity.normal() {
        outln!(
            "render  {count} panel(s)  ->  {} ({w}x{h}, {} view)",
            args.image.output.display(),
            args.image.view.name()
        );
    }
    Ok(Outcome::Success)
}

/// The file name of `path` (empty when it has none), as a panel title.
pub(crate) fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default()
}

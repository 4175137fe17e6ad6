//! `verify`: settle a preloaded groom under the full load, from the groom and from the
//! certificate's second start, and judge each strand's residual against a tolerance.

use super::*;

/// Where a verify settle starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerifyStart {
    /// From the groom's `points`, as a simulation starts from the groomed pose: passes when the
    /// groom is a stable equilibrium of the rest shape (a saddle is escaped and fails).
    #[default]
    Groom,
    /// From the rest shape (a cold start): stricter, it also asks that the groom is the
    /// equilibrium Newton reaches from the rest shape; strands with several equilibria under full
    /// load (e.g. pinned upright strands) may settle on another one.
    Rest,
}

/// Per vertex of one strand, the distance of `settled` from `goal` over the goal's polyline
/// length: the residual [`verify`] judges (a strand's residual is the largest of them) and
/// figures colour by. Dividing each distance by the length gives the same largest value, bit for
/// bit, as dividing the largest distance (rounding is monotone).
pub fn strand_residuals<'a>(
    goal: &'a [[f64; 3]],
    settled: &'a [[f64; 3]],
) -> impl Iterator<Item = f64> + 'a {
    let length = preload_model::polyline_length(goal);
    goal.iter()
        .zip(settled)
        .map(move |(a, b)| preload_math::vec3::distance(*a, *b) / length)
}

/// How [`verify_with`] settles a groom and judges its strands.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VerifySettings {
    /// Largest vertex distance from the goal over strand length that passes. Default
    /// [`VERIFY_TOLERANCE`] (1e-5).
    pub tolerance: f64,
    /// Where the settle starts. Default [`VerifyStart::Groom`].
    pub start: VerifyStart,
    /// Settle once, in the configuration the optimizer converged in: the map's frozen vertices
    /// (compensation below 1, see [`COMPENSATION_PRIMVAR`]) before a strand's last fully
    /// compensated vertex held at the goal; for debugging. Default false: the main settle
    /// releases them, as a simulation does, and reports each partial strand's sag, and a second
    /// settle in the optimizer's configuration judges its fully compensated part.
    pub hold_map: bool,
}

impl Default for VerifySettings {
    fn default() -> Self {
        VerifySettings {
            tolerance: VERIFY_TOLERANCE,
            start: VerifyStart::Groom,
            hold_map: false,
        }
    }
}

/// Settle `groom`'s rest shape (`rest_points`, or `points` when absent) under `load` with its
/// `pinned` flags held at `points`, clamped at `points`, starting from the groom's points (see
/// [`VerifyStart::Groom`]), and compare with `points`: per strand the largest vertex distance over
/// the strand length, passed when at most `tolerance` and the settle converged. Strands the
/// artist map left partly compensated are released and reported as partial (see
/// [`VerifySettings::hold_map`]).
pub fn verify(
    groom: &Groom,
    settle: &dyn Settle,
    load: Load,
    tolerance: f64,
) -> Result<VerifyReport, PreloadError> {
    verify_from(groom, settle, load, tolerance, VerifyStart::Groom)
}

/// [`verify`] with a chosen starting point.
pub fn verify_from(
    groom: &Groom,
    settle: &dyn Settle,
    load: Load,
    tolerance: f64,
    from: VerifyStart,
) -> Result<VerifyReport, PreloadError> {
    let settings = VerifySettings {
        tolerance,
        start: from,
        ..VerifySettings::default()
    };
    verify_with(groom, settle, load, &settings)
}

/// The groom's [`COMPENSATION_PRIMVAR`], checked (one value per vertex in [0, 1]); `None` when
/// the groom has none (every vertex fully compensated).
fn compensation(groom: &Groom) -> Result<Option<&[f64]>, PreloadError> {
    let Some(values) = groom.primvars.get(COMPENSATION_PRIMVAR) else {
        return Ok(None);
    };
    let bad = |strand, vertex, message: String| PreloadError::InvalidGroom {
        strand,
        vertex,
        message: format!("primvar {COMPENSATION_PRIMVAR}: {message}"),
    };
    if values.len() != groom.vertex_count() {
        return Err(bad(
            None,
            None,
            format!(
                "has {} values but the groom has {} vertices",
                values.len(),
                groom.vertex_count()
            ),
        ));
    }
    for (s, range) in groom.strand_ranges().into_iter().enumerate() {
        for (v, &c) in values[range].iter().enumerate() {
            if !(0.0..=1.0).contains(&c) {
                return Err(bad(Some(s), Some(v), format!("value {c} is not in [0, 1]")));
            }
        }
    }
    Ok(Some(values))
}

/// The largest of `residuals` (0 when empty). NaN must not hide behind `max()`: one NaN makes
/// the result NaN.
fn largest(residuals: impl Iterator<Item = f64>) -> f64 {
    residuals.fold(0.0, |worst: f64, r| {
        if r.is_nan() || worst.is_nan() {
            f64::NAN
        } else {
            worst.max(r)
        }
    })
}

/// `settle` on `groom`, checked for the shape of its answer (one state per strand, one position
/// per vertex): a backend that breaks it is an error, not a verdict.
fn checked_settle(
    settle: &dyn Settle,
    groom: &Groom,
    load: &Load,
    pins: &Pins,
    warm: Option<&preload_settle::Settled>,
) -> Result<preload_settle::Settled, PreloadError> {
    let settled = settle.settle(groom, load, pins, warm)?;
    let ranges = groom.strand_ranges();
    if settled.strands.len() != ranges.len() {
        return Err(PreloadError::Backend {
            strand: settled.strands.len().min(ranges.len()),
            message: format!(
                "returned {} strands for a groom of {}",
                settled.strands.len(),
                ranges.len()
            ),
        });
    }
    for (s, (range, result)) in ranges.iter().zip(&settled.strands).enumerate() {
        if result.state.positions.len() != range.len() {
            return Err(PreloadError::Backend {
                strand: s,
                message: format!(
                    "returned {} positions for a strand of {} vertices",
                    result.state.positions.len(),
                    range.len()
                ),
            });
        }
    }
    Ok(settled)
}

/// [`verify`] with every setting chosen.
pub fn verify_with(
    groom: &Groom,
    settle: &dyn Settle,
    load: Load,
    settings: &VerifySettings,
) -> Result<VerifyReport, PreloadError> {
    let start = Instant::now();
    let (tolerance, from) = (settings.tolerance, settings.start);
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(PreloadError::InvalidSettings {
            field: "verify.tolerance",
            message: "must be positive and finite".into(),
        });
    }
    validate_load(&load)?;
    input::validate_groom(groom, true)?;
    let compensation = compensation(groom)?;
    let partly_compensated = |i: usize| compensation.is_some_and(|c| c[i] < 1.0);
    let ranges = groom.strand_ranges();
    // Per strand, the last vertex after the root the map left fully compensated (0: none). The
    // optimizer held the map's vertices before it and let those beyond it hang (see
    // `run::StrandRun::evaluate`); the root's value does not count (the clamp holds it).
    let last_full: Vec<usize> = ranges
        .iter()
        .map(|r| {
            (1..r.len())
                .rev()
                .find(|&local| !partly_compensated(r.start + local))
                .unwrap_or(0)
        })
        .collect();
    let released_pins = Pins::from_groom_flags(groom);
    // The optimizer's final configuration: the fail-safe pins and the map's frozen vertices
    // before the last fully compensated one.
    let mut held_pins = released_pins.clone();
    if compensation.is_some() {
        for (s, range) in ranges.iter().enumerate() {
            let strand_pins = &mut held_pins.per_strand[s];
            for (local, global) in range.clone().enumerate().take(last_full[s]).skip(1) {
                if partly_compensated(global) && !strand_pins.iter().any(|p| p.vertex == local) {
                    strand_pins.push(preload_settle::Pin {
                        vertex: local,
                        position: groom.points[global],
                    });
                }
            }
            strand_pins.sort_by_key(|p| p.vertex);
        }
    }
    let warm = match from {
        VerifyStart::Rest => None,
        VerifyStart::Groom => Some(preload_settle::Settled {
            strands: groom
                .strand_ranges()
                .into_iter()
                .map(|r| preload_settle::StrandSettled {
                    state: preload_settle::StrandState {
                        positions: groom.points[r].to_vec(),
                        internal: Vec::new(),
                    },
                    report: Default::default(),
                })
                .collect(),
        }),
    };
    let pins = if settings.hold_map {
        &held_pins
    } else {
        &released_pins
    };
    let settled = checked_settle(settle, groom, &load, pins, warm.as_ref())?;
    // A strand the map froze is judged in the configuration the optimizer converged in (its
    // fully compensated part must sit on the goal there); the main settle gives its sag.
    // Where the optimizer held nothing the main settle released (a map that only froze tips),
    // that configuration is the main settle's: no second settle.
    let in_optimizer_configuration = if !settings.hold_map && held_pins != released_pins {
        Some(checked_settle(
            settle,
            groom,
            &load,
            &held_pins,
            warm.as_ref(),
        )?)
    } else {
        None
    };
    let judged_settle = in_optimizer_configuration.as_ref().unwrap_or(&settled);
    // The certificate's second settle: the same rest shape and pins as the settle the verdict
    // comes from (the optimizer's configuration for partial strands), from the second start
    // (see `certificate`); its answer must agree with that settle's.
    let certified_pins = if in_optimizer_configuration.is_some() {
        &held_pins
    } else {
        pins
    };
    let rest = groom.rest_or_points();
    let second_start = preload_settle::Settled {
        strands: ranges
            .iter()
            .enumerate()
            .map(|(s, r)| {
                let goal = &groom.points[r.clone()];
                let held = certified_pins.per_strand[s].last().map_or(0, |p| p.vertex);
                let tangent =
                    preload_settle::Clamp::of_polyline(goal).map_or([1.0, 0.0, 0.0], |c| c.tangent);
                preload_settle::StrandSettled {
                    state: preload_settle::StrandState {
                        positions: certificate::second_start(goal, &rest[r.clone()], held, tangent),
                        internal: Vec::new(),
                    },
                    report: Default::default(),
                }
            })
            .collect(),
    };
    let from_second_start =
        checked_settle(settle, groom, &load, certified_pins, Some(&second_start))?;
    let mut strands = Vec::with_capacity(ranges.len());
    let mut solver_iterations = 0;
    for (s, (range, result)) in ranges.iter().zip(&settled.strands).enumerate() {
        let goal = &groom.points[range.clone()];
        let x = &result.state.positions;
        let length = preload_model::polyline_length(goal);
        let residual = largest(strand_residuals(goal, x));
        let status = result.report.status;
        solver_iterations += u64::from(result.report.solver_iterations);
        let second = &from_second_start.strands[s];
        solver_iterations += u64::from(second.report.solver_iterations);
        // Held at every vertex by fail-safe pins (the map's holds are the artist's).
        let fully_pinned = released_pins.per_strand[s].len() + 1 >= range.len();
        let consistency = (!fully_pinned).then(|| {
            certificate::largest_difference(
                &judged_settle.strands[s].state.positions,
                &second.state.positions,
                length,
            )
        });
        // The map's frozen vertices sag by design (the main settle's residual is their sag):
        // such a strand is judged on its fully compensated part, root to the last fully
        // compensated vertex, in the optimizer's configuration.
        let partial = range.clone().skip(1).any(partly_compensated);
        let (free_residual, judged_converged) = if partial {
            let judged = &judged_settle.strands[s];
            let worst =
                largest(strand_residuals(goal, &judged.state.positions).take(last_full[s] + 1));
            (Some(worst), judged.report.status.is_converged())
        } else {
            (None, true)
        };
        let judged = free_residual.unwrap_or(residual);
        let failure = if !(status.is_converged() && judged_converged) {
            Some(VerifyFailure::NotConverged)
        } else if fully_pinned {
            Some(VerifyFailure::FullyPinned)
        } else if !(second.report.status.is_converged()
            && consistency.is_some_and(|c| certificate::consistent(c, tolerance)))
        {
            Some(VerifyFailure::Inconsistent)
        } else if judged.is_nan() || judged > tolerance {
            Some(VerifyFailure::Residual)
        } else {
            None
        };
        strands.push(StrandVerify {
            strand: s,
            residual,
            length,
            pinned: pins.per_strand[s].len(),
            status,
            partial,
            free_residual,
            passed: failure.is_none(),
            failure,
            consistency,
            certificate_status: (!fully_pinned).then_some(second.report.status),
            box_residual: result.report.residual,
        });
    }
    if let Some(second) = &in_optimizer_configuration {
        solver_iterations += second
            .strands
            .iter()
            .map(|r| u64::from(r.report.solver_iterations))
            .sum::<u64>();
    }
    let mut report = VerifyReport {
        start: from,
        backend: settle.name(),
        load,
        tolerance,
        rest_points_present: groom.rest_points.is_some(),
        passed: false,
        failed_strands: 0,
        pinned_strands: 0,
        pinned_vertices: 0,
        partial_strands: 0,
        max_partial_sag: 0.0,
        hold_map: settings.hold_map && compensation.is_some(),
        inconsistent_strands: 0,
        fully_pinned_strands: 0,
        max_consistency: 0.0,
        max_box_residual: 0.0,
        settles: 2 + u64::from(in_optimizer_configuration.is_some()),
        max_residual: 0.0,
        worst_strand: None,
        solver_iterations,
        strands,
        wall_seconds: start.elapsed().as_secs_f64(),
    };
    report.recount();
    Ok(report)
}

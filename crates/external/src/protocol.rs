//! The messages of the settle protocol, version [`PROTOCOL`], as they go over the wire (one JSON
//! object per line). `docs/settle-protocol.md` is the normative text; this module is its one
//! implementation, used by both ends (the client backend and `preload serve`).

use preload_settle::{SettleError, SettleStatus, StrandReport, StrandSettled, StrandState};

/// The protocol version this build speaks.
pub const PROTOCOL: u32 = 1;

/// The most numbers of opaque `state` a reply may carry per vertex of its strand.
pub const STATE_PER_VERTEX: usize = 64;

/// A message from the client (preload) to the server.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Request {
    /// The handshake, always the first message.
    Hello {
        /// The protocol version the client speaks.
        protocol: u32,
    },
    /// Settle a batch of strands.
    Settle {
        /// The request's number, counted from 1; the reply repeats it.
        batch: u64,
        /// The strands, each settled independently.
        strands: Vec<WireProblem>,
    },
    /// The end of the session: the server exits (status 0) without replying.
    Bye,
}

/// The server's answer to [`Request::Hello`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HelloReply {
    /// The protocol version the server speaks; must equal the client's.
    pub protocol: u32,
    /// The server's name for reports (e.g. `"mysim 2.1 / cosserat"`).
    pub name: String,
    /// Whether a settle request may hold more than one strand; `false`: the client sends one
    /// strand per request.
    pub batch: bool,
    /// The largest batch the server takes (strands per request), when it has a limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_batch: Option<usize>,
}

/// One strand's settle problem on the wire: the owned problem of the settle interface, whose
/// serde form is the protocol's (`id`, `rest`, `units_per_meter`, `clamp`, `pins`, `load`,
/// `radii`, `warm` with `positions` and `state`).
pub type WireProblem = preload_settle::OwnedProblem;

/// The server's answer to [`Request::Settle`]: one entry per strand, in request order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SettleReply {
    /// The request's number.
    pub batch: u64,
    /// A server-level error beside the reply: the reply is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// One entry per strand of the request, in its order.
    pub strands: Vec<WireSettled>,
}

/// One strand's answer: either a settled state (`positions`, `state`, `status`, `report`) or
/// an `error` (the problem is bad input for this server).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct WireSettled {
    /// The strand's id from the request.
    pub id: usize,
    /// Settled positions (the last iterate when not converged); `null` coordinates stand for
    /// non-finite values and are allowed only with the status `non_finite`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub positions: Option<Vec<[Option<f64>; 3]>>,
    /// The opaque state to hand back with the strand's next problem (`null` entries as for
    /// `positions`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub state: Vec<Option<f64>>,
    /// One of [`SettleStatus`]'s labels (`converged`, `iteration_cap`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<String>,
    /// Counts for the client's report; every field optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report: Option<WireReport>,
    /// The problem is bad input for the server (an error, not a status).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<WireError>,
}

/// A strand's bad input as the server reports it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WireError {
    /// What is wrong.
    pub message: String,
    /// The vertex concerned, where it applies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertex: Option<usize>,
}

/// The counts of [`StrandReport`] on the wire; missing fields are 0 (`residual`: NaN).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct WireReport {
    /// Iterations of the server's nonlinear solver.
    pub solver_iterations: u32,
    /// Numeric factorisations.
    pub factorizations: u32,
    /// Line-search step reductions.
    pub line_search_steps: u32,
    /// Regularised retries.
    pub regularizations: u32,
    /// Saddle escapes.
    pub saddle_escapes: u32,
    /// Final force residual (inf-norm over the strand's weight); `null` when not finite.
    pub residual: Option<f64>,
    /// Vertices in contact with a collider.
    pub contacts: u32,
    /// Largest contact force, N.
    pub max_contact_force: f64,
    /// Smallest contact force multiplier, N.
    pub min_contact_force: f64,
}

/// A message that is an error instead of a reply: the server gives up (it exits after it).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorReply {
    /// What went wrong.
    pub error: String,
}

/// The status named `label`, if it is one of [`SettleStatus`]'s.
pub fn status_of_label(label: &str) -> Option<SettleStatus> {
    [
        SettleStatus::Converged,
        SettleStatus::IterationCap,
        SettleStatus::LineSearchStalled,
        SettleStatus::FactorizationFailed,
        SettleStatus::NonFinite,
        SettleStatus::Unstable,
    ]
    .into_iter()
    .find(|s| s.label() == label)
}

fn finite_or_null(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl WireSettled {
    /// The wire form of one strand's outcome (server side).
    pub fn of(id: usize, outcome: Result<StrandSettled, SettleError>) -> WireSettled {
        match outcome {
            Ok(settled) => {
                let r = &settled.report;
                WireSettled {
                    id,
                    positions: Some(
                        settled
                            .state
                            .positions
                            .iter()
                            .map(|p| p.map(finite_or_null))
                            .collect(),
                    ),
                    state: settled
                        .state
                        .internal
                        .iter()
                        .map(|&v| finite_or_null(v))
                        .collect(),
                    status: Some(r.status.label().to_string()),
                    report: Some(WireReport {
                        solver_iterations: r.solver_iterations,
                        factorizations: r.factorizations,
                        line_search_steps: r.line_search_steps,
                        regularizations: r.regularizations,
                        saddle_escapes: r.saddle_escapes,
                        residual: finite_or_null(r.residual),
                        contacts: r.contacts,
                        max_contact_force: r.max_contact_force,
                        min_contact_force: r.min_contact_force,
                    }),
                    error: None,
                }
            }
            Err(e) => {
                let (message, vertex) = match e {
                    SettleError::InvalidInput {
                        vertex, message, ..
                    } => (message, vertex),
                    other => (other.to_string(), None),
                };
                WireSettled {
                    id,
                    error: Some(WireError { message, vertex }),
                    ..Default::default()
                }
            }
        }
    }

    /// This entry as the answer to a problem of `vertices` vertices (client side): the settled
    /// state, the strand's bad input, or what breaks the protocol (the `Err` of the outer
    /// result, a message without the server's name).
    pub fn decode(self, vertices: usize) -> Result<Result<StrandSettled, SettleError>, String> {
        let id = self.id;
        if let Some(error) = self.error {
            return Ok(Err(SettleError::InvalidInput {
                strand: id,
                vertex: error.vertex,
                message: cut(&error.message, 500),
            }));
        }
        let label = self
            .status
            .ok_or_else(|| format!("strand {id}: the reply has neither `status` nor `error`"))?;
        let status = status_of_label(&label).ok_or_else(|| {
            format!(
                "strand {id}: unknown status `{}` (known: converged, iteration_cap, \
                 line_search_stalled, factorization_failed, non_finite, unstable)",
                cut(&label, 100)
            )
        })?;
        let positions = self
            .positions
            .ok_or_else(|| format!("strand {id}: the reply has no `positions`"))?;
        if positions.len() != vertices {
            return Err(format!(
                "strand {id}: {} positions for a strand of {vertices} vertices",
                positions.len()
            ));
        }
        let lenient = status == SettleStatus::NonFinite;
        let number = |v: Option<f64>, what: &dyn Fn() -> String| -> Result<f64, String> {
            match v {
                Some(x) if x.is_finite() => Ok(x),
                _ if lenient => Ok(v.unwrap_or(f64::NAN)),
                _ => Err(format!(
                    "strand {id}: {} is not a finite number (only status `non_finite` may \
                     carry null)",
                    what()
                )),
            }
        };
        let mut points = Vec::with_capacity(vertices);
        for (j, p) in positions.into_iter().enumerate() {
            let mut q = [0.0; 3];
            for (k, v) in p.into_iter().enumerate() {
                q[k] = number(v, &|| format!("position {j}, coordinate {k}"))?;
            }
            points.push(q);
        }
        let most = STATE_PER_VERTEX * vertices;
        if self.state.len() > most {
            return Err(format!(
                "strand {id}: a state of {} numbers, more than {STATE_PER_VERTEX} per vertex \
                 ({most} for {vertices} vertices)",
                self.state.len()
            ));
        }
        let internal = self
            .state
            .into_iter()
            .enumerate()
            .map(|(i, v)| number(v, &|| format!("state entry {i}")))
            .collect::<Result<Vec<_>, _>>()?;
        let r = self.report.unwrap_or_default();
        Ok(Ok(StrandSettled {
            state: StrandState {
                positions: points,
                internal,
            },
            report: StrandReport {
                status,
                solver_iterations: r.solver_iterations,
                factorizations: r.factorizations,
                line_search_steps: r.line_search_steps,
                regularizations: r.regularizations,
                saddle_escapes: r.saddle_escapes,
                residual: r.residual.unwrap_or(f64::NAN),
                contacts: r.contacts,
                max_contact_force: r.max_contact_force,
                min_contact_force: r.min_contact_force,
            },
        }))
    }
}

/// One message as a line (no newline), f64 values in shortest round-trip form.
pub fn encode<T: serde::Serialize>(message: &T) -> String {
    // Serialising these types cannot fail: string keys, no maps with non-string keys.
    serde_json::to_string(message).unwrap_or_else(|e| {
        serde_json::to_string(&ErrorReply {
            error: format!("cannot encode a message: {e}"),
        })
        .unwrap_or_default()
    })
}

/// Text from the server made safe for a terminal: control characters (escape sequences, NUL,
/// line breaks) become `?`.
pub(crate) fn sanitize(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() && c != '\t' { '?' } else { c })
        .collect()
}

/// At most `max` characters of server text, sanitised.
pub(crate) fn cut(text: &str, max: usize) -> String {
    let clean = sanitize(text);
    match clean.char_indices().nth(max) {
        Some((end, _)) => format!("{}… ({} bytes)", &clean[..end], text.len()),
        None => clean,
    }
}

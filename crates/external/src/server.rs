//! The server end: answer the protocol on a reader and a writer with any [`Settle`] backend
//! (`preload serve` puts this project's own backends behind it).

use crate::protocol::{
    ErrorReply, HelloReply, PROTOCOL, Request, SettleReply, WireSettled, encode,
};
use preload_settle::Settle;
use std::io::{BufRead, Read, Write};

/// The longest request line a server reads, bytes (4 GiB: a million-vertex groom's round is
/// about 200 MB).
pub const MAX_REQUEST: usize = 1 << 32;

/// Why a session ended other than by `bye` or the end of its input.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A line that is not a request of this protocol (the client was told, then the server
    /// stopped).
    #[error("request {line}: {message}")]
    BadRequest {
        /// The line number (1-based) of the request.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Reading requests or writing replies failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// How a session ended well.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEnd {
    /// The client said `bye`.
    Bye,
    /// The input ended (the client went away).
    EndOfInput,
}

/// Counts of a session, for the server's log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SessionCounts {
    /// Settle requests answered.
    pub requests: u64,
    /// Strands settled.
    pub strands: u64,
}

/// Serve `backend` (announced as `name`, taking batches of any size) on `input` and `output`
/// until `bye` or the end of the input. A malformed request is answered with an error message
/// (`{"error": ...}`) and ends the session with [`ServeError::BadRequest`]; a strand's bad input
/// is that strand's `error` entry, and the session goes on.
pub fn serve(
    backend: &dyn Settle,
    name: &str,
    input: impl BufRead,
    mut output: impl Write,
    counts: &mut SessionCounts,
) -> Result<SessionEnd, ServeError> {
    let mut greeted = false;
    let mut input = input;
    let mut bytes = Vec::new();
    for number in 1.. {
        bytes.clear();
        // A bounded line: a client cannot make the server hold more than MAX_REQUEST bytes.
        let n = (&mut input)
            .take(MAX_REQUEST as u64 + 1)
            .read_until(b'\n', &mut bytes)?;
        if n == 0 {
            break;
        }
        let bad = |output: &mut dyn Write, message: String| -> ServeError {
            let _ = writeln!(
                output,
                "{}",
                encode(&ErrorReply {
                    error: message.clone()
                })
            );
            let _ = output.flush();
            ServeError::BadRequest {
                line: number,
                message,
            }
        };
        if bytes.len() > MAX_REQUEST {
            return Err(bad(
                &mut output,
                format!("a request line longer than {MAX_REQUEST} bytes"),
            ));
        }
        let Ok(line) = std::str::from_utf8(&bytes) else {
            return Err(bad(&mut output, "a request line that is not UTF-8".into()));
        };
        if line.trim().is_empty() {
            continue;
        }
        let request: Request = match serde_json::from_str(line) {
            Ok(r) => r,
            Err(e) => {
                return Err(bad(
                    &mut output,
                    format!("not a request of protocol {PROTOCOL}: {e}"),
                ));
            }
        };
        match request {
            Request::Hello { protocol } => {
                if protocol != PROTOCOL {
                    return Err(bad(
                        &mut output,
                        format!("this server speaks protocol {PROTOCOL}, the client {protocol}"),
                    ));
                }
                greeted = true;
                let hello = HelloReply {
                    protocol: PROTOCOL,
                    name: name.to_string(),
                    batch: true,
                    max_batch: None,
                };
                writeln!(output, "{}", encode(&hello))?;
                output.flush()?;
            }
            Request::Settle { batch, strands } => {
                if !greeted {
                    return Err(bad(&mut output, "a settle request before the hello".into()));
                }
                let entries: Vec<_> = strands.iter().map(|p| p.entry()).collect();
                let results = backend.settle_batch(&entries);
                let reply = SettleReply {
                    batch,
                    error: None,
                    strands: strands
                        .iter()
                        .zip(results)
                        .map(|(p, r)| WireSettled::of(p.strand, r))
                        .collect(),
                };
                writeln!(output, "{}", encode(&reply))?;
                output.flush()?;
                counts.requests += 1;
                counts.strands += strands.len() as u64;
            }
            Request::Bye => return Ok(SessionEnd::Bye),
        }
    }
    Ok(SessionEnd::EndOfInput)
}

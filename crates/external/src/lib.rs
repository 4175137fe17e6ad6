//! Any simulator as the closed box: the external settle protocol.
//!
//! A settle server is any program that reads requests on its stdin and writes replies on its
//! stdout, one JSON object per line (`docs/settle-protocol.md` is the normative text).
//! [`ExternalSettle`] is the client: a [`preload_settle::Settle`] backend that starts the server
//! once, keeps it for the whole job and drives it in lock-step batches; [`serve`] is the server
//! loop `preload serve` runs around this project's own backends. The crate sees the closed box
//! only (the settle crate), never a simulator.

mod client;
pub mod protocol;
mod server;

pub use client::{ExternalSettings, ExternalSettle, MAX_TIMEOUT, end_all_servers};
pub use protocol::{PROTOCOL, STATE_PER_VERTEX};
pub use server::{ServeError, SessionCounts, SessionEnd, serve};

//! The client end: a [`Settle`] backend that runs a settle server as a child process and speaks
//! the protocol with it on its stdin and stdout.
//!
//! Nothing here can hang or leave a process behind: every read waits at most the timeout (a
//! reader thread feeds a channel), writes go through a writer thread (a server that stops reading
//! cannot block the client), the server runs in its own process group, and that group is killed
//! when the backend is dropped, when a fault ends the session, and (through
//! [`end_all_servers`]) when the CLI is interrupted.

use crate::protocol::{
    ErrorReply, HelloReply, PROTOCOL, Request, STATE_PER_VERTEX, SettleReply, WireProblem,
    WireSettled, cut, encode, sanitize,
};
use preload_settle::{BatchEntry, BatchSettle, SettleError, StrandSettled};
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::CommandExt;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Settings of the external backend (`settle.command`, `settle.timeout`).
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalSettings {
    /// The server's command line, split like a shell does (quotes and backslashes; no shell
    /// runs, so no globbing, pipes or variables). Required.
    pub command: String,
    /// Seconds the server may take for one request (the handshake included) before the job
    /// fails; default 600. Longer than any settle round of a groom this machine handles (Ratboy,
    /// 2,219 strands, settles a round in about 2 s), short enough that a hung server is noticed.
    pub timeout: f64,
    /// How many of the server's last stderr lines an error shows; default 20.
    pub stderr_lines: usize,
}

impl ExternalSettings {
    /// Settings for `command` with the default timeout and stderr tail.
    pub fn new(command: impl Into<String>) -> ExternalSettings {
        ExternalSettings {
            command: command.into(),
            timeout: 600.0,
            stderr_lines: 20,
        }
    }

    /// Check the settings: `Err((key, message))`, the config key and what is wrong with it.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.timeout.is_finite() && self.timeout > 0.0 && self.timeout <= MAX_TIMEOUT) {
            return Err((
                "settle.timeout",
                format!(
                    "must be a number of seconds above 0 and at most {MAX_TIMEOUT:e} (about four \
                     months), got {:e}",
                    self.timeout
                ),
            ));
        }
        self.argv().map(|_| ()).map_err(|m| ("settle.command", m))
    }

    fn argv(&self) -> Result<Vec<String>, String> {
        let argv = shlex::split(&self.command).ok_or_else(|| {
            format!(
                "`{}` has an unclosed quote or a trailing backslash",
                self.command
            )
        })?;
        if argv.is_empty() {
            return Err(
                "is empty: the external backend needs the server's command line (--settle-cmd \
                 \"CMD ARGS...\")"
                    .into(),
            );
        }
        Ok(argv)
    }
}

/// The longest `settle.timeout` accepted, seconds (a `Duration` and a deadline must hold it).
pub const MAX_TIMEOUT: f64 = 1e7;

/// The process groups of the servers running now, for [`end_all_servers`].
static SERVERS: Mutex<Vec<i32>> = Mutex::new(Vec::new());

/// Kill every settle server this process runs (with its process group) at once: for a signal
/// handler that is about to exit the process (destructors do not run then).
pub fn end_all_servers() {
    let groups = SERVERS
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone();
    for group in groups {
        kill_group(group);
    }
}

fn kill_group(group: i32) {
    if let Some(pid) = rustix::process::Pid::from_raw(group) {
        // The group may be gone already; nothing to do then.
        let _ = rustix::process::kill_process_group(pid, rustix::process::Signal::KILL);
    }
}

/// What the reader and writer threads tell the session.
enum Event {
    Line(String),
    /// Stdout ended; the bytes of an unfinished last line, if any.
    Eof(usize),
    TooLong(usize),
    ReadFailed(std::io::Error),
    WriteFailed(std::io::Error),
}

struct Session {
    child: Child,
    group: i32,
    requests: Option<Sender<Vec<u8>>>,
    events: Receiver<Event>,
    /// Bytes a reply line may have before it is refused (set per request).
    line_limit: Arc<AtomicUsize>,
    /// Bytes of the line the reader has begun and not finished.
    partial: Arc<AtomicUsize>,
    next_batch: u64,
    /// The fault that ended the session, repeated to every later call.
    broken: Option<String>,
}

/// A settle server in another process, as a closed box. See `docs/settle-protocol.md`.
pub struct ExternalSettle {
    settings: ExternalSettings,
    hello: HelloReply,
    stderr: Arc<Mutex<StderrTail>>,
    stderr_done: Arc<AtomicUsize>,
    session: Mutex<Session>,
}

/// What the handshake needs room for: a hello reply is short.
const HELLO_LINE_LIMIT: usize = 1 << 20;

impl ExternalSettle {
    /// Start the server and shake hands. Errors (bad command, the server does not start, does
    /// not answer the handshake within the timeout, speaks another protocol version) name the
    /// command and show its last stderr lines.
    pub fn start(settings: ExternalSettings) -> Result<ExternalSettle, SettleError> {
        settings
            .validate()
            .map_err(|(key, m)| SettleError::Unsupported(format!("{key} {m}")))?;
        let argv = settings
            .argv()
            .map_err(|m| SettleError::Unsupported(format!("settle.command {m}")))?;
        let mut child = Command::new(&argv[0])
            .args(&argv[1..])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            // Its own process group: a server that starts helpers (a shell script, a Python
            // launcher) ends with all of them.
            .process_group(0)
            .spawn()
            .map_err(|e| {
                SettleError::Unsupported(format!(
                    "settle server `{}`: cannot start `{}`: {e}",
                    settings.command, argv[0]
                ))
            })?;
        let group = child.id() as i32;
        SERVERS
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(group);
        let (events_tx, events) = channel();
        let line_limit = Arc::new(AtomicUsize::new(HELLO_LINE_LIMIT));
        let partial = Arc::new(AtomicUsize::new(0));
        let stderr = Arc::new(Mutex::new(StderrTail::default()));
        let stderr_done = Arc::new(AtomicUsize::new(0));
        // take(): the pipes exist, they were asked for above.
        let stdout = child.stdout.take();
        let stdin = child.stdin.take();
        let child_stderr = child.stderr.take();
        if let Some(stdout) = stdout {
            let tx = events_tx.clone();
            let limit = Arc::clone(&line_limit);
            let begun = Arc::clone(&partial);
            std::thread::spawn(move || read_lines(stdout, &limit, &begun, &tx));
        }
        if let Some(err) = child_stderr {
            let tail = Arc::clone(&stderr);
            let done = Arc::clone(&stderr_done);
            let keep = settings.stderr_lines;
            std::thread::spawn(move || {
                keep_tail(err, &tail, keep);
                done.store(1, Ordering::Release);
            });
        } else {
            stderr_done.store(1, Ordering::Release);
        }
        let requests = stdin.map(|stdin| {
            let (tx, rx) = channel::<Vec<u8>>();
            let events = events_tx.clone();
            std::thread::spawn(move || write_requests(stdin, &rx, &events));
            tx
        });
        let mut backend = ExternalSettle {
            settings,
            hello: HelloReply {
                protocol: PROTOCOL,
                name: String::new(),
                batch: false,
                max_batch: None,
            },
            stderr,
            stderr_done,
            session: Mutex::new(Session {
                child,
                group,
                requests,
                events,
                line_limit,
                partial,
                next_batch: 1,
                broken: None,
            }),
        };
        backend.hello = backend.handshake()?;
        Ok(backend)
    }

    /// The server's handshake reply.
    pub fn hello(&self) -> &HelloReply {
        &self.hello
    }

    fn handshake(&self) -> Result<HelloReply, SettleError> {
        let mut session = self.lock();
        let line = self.exchange(
            &mut session,
            &Request::Hello { protocol: PROTOCOL },
            HELLO_LINE_LIMIT,
        )?;
        let reply: HelloReply = match serde_json::from_str(&line) {
            Ok(reply) => reply,
            Err(e) => {
                let what = match serde_json::from_str::<ErrorReply>(&line) {
                    Ok(err) => format!("refused the handshake: {}", cut(&err.error, STDERR_LINE)),
                    Err(_) => format!(
                        "answered the handshake with `{}`, which is not a hello reply ({e})",
                        cut(&line, 200)
                    ),
                };
                return Err(self.fail(&mut session, &what));
            }
        };
        if reply.protocol != PROTOCOL {
            let what = format!(
                "speaks protocol {}, this preload speaks {PROTOCOL}",
                reply.protocol
            );
            return Err(self.fail(&mut session, &what));
        }
        let mut reply = reply;
        reply.name = cut(&reply.name, 100);
        if reply.max_batch == Some(0) {
            return Err(self.fail(&mut session, "announced max_batch 0"));
        }
        Ok(reply)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Session> {
        self.session.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Send `request` and wait (at most the timeout) for the reply line.
    fn exchange(
        &self,
        session: &mut Session,
        request: &Request,
        line_limit: usize,
    ) -> Result<String, SettleError> {
        if let Some(fault) = &session.broken {
            return Err(SettleError::Backend(fault.clone()));
        }
        session.line_limit.store(line_limit, Ordering::Relaxed);
        let mut bytes = encode(request).into_bytes();
        bytes.push(b'\n');
        let sent = session
            .requests
            .as_ref()
            .is_some_and(|tx| tx.send(bytes).is_ok());
        if !sent {
            return Err(self.fail(session, "closed its standard input"));
        }
        // validate() bounds the timeout, so both always succeed; a day is the fallback.
        let timeout = Duration::try_from_secs_f64(self.settings.timeout)
            .unwrap_or(Duration::from_secs(86_400));
        let now = Instant::now();
        let deadline = now
            .checked_add(timeout)
            .unwrap_or(now + Duration::from_secs(86_400));
        // The server's exit is watched too, not only its stdout: a helper it started may hold
        // the pipe open after it died.
        let mut exited: Option<Instant> = None;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let slice = left.min(Duration::from_millis(50));
            let what = match session.events.recv_timeout(slice) {
                Ok(Event::Line(line)) => return Ok(line),
                Ok(Event::WriteFailed(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                    // The server closed stdin (usually: it exited); its stdout says more.
                    continue;
                }
                Ok(Event::WriteFailed(e)) => format!("cannot be written to: {e}"),
                Ok(Event::ReadFailed(e)) => format!("cannot be read from: {e}"),
                Ok(Event::TooLong(n)) => {
                    format!("wrote a line of more than {n} bytes, far more than the reply can need")
                }
                Ok(Event::Eof(0)) | Err(RecvTimeoutError::Disconnected) => {
                    format!("exited before answering ({})", self.exit_status(session))
                }
                Ok(Event::Eof(partial)) => format!(
                    "exited in the middle of a line ({partial} bytes without a newline; {})",
                    self.exit_status(session)
                ),
                Err(RecvTimeoutError::Timeout) if left > slice => {
                    // A reply written just before the exit may still be on its way: give the
                    // reader 200 ms after the exit is seen.
                    match exited {
                        None => {
                            if let Ok(Some(_)) = session.child.try_wait() {
                                exited = Some(Instant::now());
                            }
                            continue;
                        }
                        Some(at) if at.elapsed() < Duration::from_millis(200) => continue,
                        Some(_) => match session.partial.load(Ordering::Relaxed) {
                            0 => format!("exited before answering ({})", self.exit_status(session)),
                            bytes => format!(
                                "exited in the middle of a line ({bytes} bytes without a \
                                 newline; {})",
                                self.exit_status(session)
                            ),
                        },
                    }
                }
                Err(RecvTimeoutError::Timeout) => format!(
                    "did not answer within {} s (settle.timeout)",
                    self.settings.timeout
                ),
            };
            return Err(self.fail(session, &what));
        }
    }

    /// How the child ended, waiting a moment for it (its stdout has closed).
    fn exit_status(&self, session: &mut Session) -> String {
        let until = Instant::now() + Duration::from_secs(2);
        loop {
            match session.child.try_wait() {
                Ok(Some(status)) => return status.to_string(),
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(10)),
                Ok(None) => return "still running, its stdout closed".into(),
                Err(e) => return format!("status unknown: {e}"),
            }
        }
    }

    /// End the session after a fault: kill the server, keep the message for later calls, and
    /// return the error (the command, what went wrong, the server's last stderr lines).
    fn fail(&self, session: &mut Session, what: &str) -> SettleError {
        end_session(session);
        // Its stderr may still be draining: give the reader a moment to reach the end.
        let until = Instant::now() + Duration::from_secs(1);
        while self.stderr_done.load(Ordering::Acquire) == 0 && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        let tail = self
            .stderr
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .lines();
        let mut message = format!("settle server `{}` {what}", self.settings.command);
        if tail.is_empty() {
            message.push_str(" (it wrote nothing to stderr)");
        } else {
            message.push_str("; its last stderr lines:");
            for line in tail.iter() {
                message.push_str("\n  | ");
                message.push_str(line);
            }
        }
        session.broken = Some(message.clone());
        SettleError::Backend(message)
    }

    /// Settle one request's worth of entries.
    fn settle_request(
        &self,
        session: &mut Session,
        entries: &[BatchEntry<'_>],
    ) -> Result<Vec<Result<StrandSettled, SettleError>>, SettleError> {
        let batch = session.next_batch;
        session.next_batch += 1;
        let strands: Vec<WireProblem> = entries.iter().map(WireProblem::of).collect();
        let vertices: usize = entries.iter().map(|e| e.problem.rest.len()).sum();
        let state: usize = entries
            .iter()
            .map(|e| e.warm.map_or(0, |w| w.internal.len()))
            .sum();
        // Room for every number in its longest form (about 25 bytes), with keys and a report
        // per strand, and a state of up to STATE_PER_VERTEX numbers per vertex.
        let limit = (vertices * (3 + STATE_PER_VERTEX) + state) * 32
            + entries.len() * 4096
            + HELLO_LINE_LIMIT;
        let line = self.exchange(session, &Request::Settle { batch, strands }, limit)?;
        let reply: SettleReply = match serde_json::from_str(&line) {
            Ok(reply) => reply,
            Err(e) => {
                let what = match serde_json::from_str::<ErrorReply>(&line) {
                    Ok(err) => format!(
                        "answered request {batch} with an error: {}",
                        cut(&err.error, STDERR_LINE)
                    ),
                    Err(_) => format!(
                        "answered request {batch} with `{}`, which is not a settle reply ({e})",
                        cut(&line, 200)
                    ),
                };
                return Err(self.fail(session, &what));
            }
        };
        if let Some(error) = &reply.error {
            let what = format!(
                "answered request {batch} with an error: {}",
                cut(error, STDERR_LINE)
            );
            return Err(self.fail(session, &what));
        }
        if reply.batch != batch {
            let what = format!("answered request {} when {batch} was asked", reply.batch);
            return Err(self.fail(session, &what));
        }
        if reply.strands.len() != entries.len() {
            let what = format!(
                "answered request {batch} with {} strands, {} were asked",
                reply.strands.len(),
                entries.len()
            );
            return Err(self.fail(session, &what));
        }
        let mut out = Vec::with_capacity(entries.len());
        for (entry, answer) in entries.iter().zip(reply.strands) {
            let asked = entry.problem.strand;
            if answer.id != asked {
                let what = format!(
                    "answered request {batch} out of order: strand {} where strand {asked} was \
                     asked",
                    answer.id
                );
                return Err(self.fail(session, &what));
            }
            match WireSettled::decode(answer, entry.problem.rest.len()) {
                Ok(result) => out.push(result),
                Err(what) => {
                    let what = format!("broke the protocol in request {batch}: {what}");
                    return Err(self.fail(session, &what));
                }
            }
        }
        Ok(out)
    }
}

impl BatchSettle for ExternalSettle {
    fn name(&self) -> String {
        format!("external/{}", self.hello.name)
    }

    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        let mut session = self.lock();
        let size = if self.hello.batch {
            self.hello.max_batch.unwrap_or(usize::MAX)
        } else {
            1
        };
        let mut out = Vec::with_capacity(batch.len());
        for chunk in batch.chunks(size.max(1)) {
            match self.settle_request(&mut session, chunk) {
                Ok(results) => {
                    // A strand the server refused as bad input ends the job at once, every
                    // strand it refused in this reply named: the first in the error's place,
                    // the others in its message.
                    if let Some(refused) = refusals(&results) {
                        return vec![Err(refused); batch.len()];
                    }
                    out.extend(results)
                }
                Err(e) => return vec![Err(e); batch.len()],
            }
        }
        out
    }
}

/// The strands of one reply the server refused as bad input, as one error: the first refusal
/// (its strand and vertex), the others listed in its message; `None` when it refused none.
fn refusals(results: &[Result<StrandSettled, SettleError>]) -> Option<SettleError> {
    let refused: Vec<&SettleError> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    let (first, others) = refused.split_first()?;
    let SettleError::InvalidInput {
        strand,
        vertex,
        message,
    } = first
    else {
        return Some((*first).clone());
    };
    let mut message = message.clone();
    if !others.is_empty() {
        let listed: Vec<String> = others.iter().map(|e| e.to_string()).collect();
        message = format!(
            "{message} (the server refused {} strands of the request; also {})",
            refused.len(),
            listed.join("; ")
        );
    }
    Some(SettleError::InvalidInput {
        strand: *strand,
        vertex: *vertex,
        message,
    })
}

impl Drop for ExternalSettle {
    fn drop(&mut self) {
        let mut session = self.lock();
        if session.broken.is_none() {
            // A polite end: `bye`, then a moment for the server to exit on its own.
            let mut bye = encode(&Request::Bye).into_bytes();
            bye.push(b'\n');
            if let Some(tx) = &session.requests {
                let _ = tx.send(bye);
            }
            // Closing the channel ends the writer thread, which closes the server's stdin.
            session.requests = None;
            let until = Instant::now() + Duration::from_secs(2);
            while Instant::now() < until {
                if let Ok(Some(_)) = session.child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        end_session(&mut session);
    }
}

/// Kill the server's process group, reap it, and forget it.
fn end_session(session: &mut Session) {
    session.requests = None;
    kill_group(session.group);
    let _ = session.child.kill();
    let _ = session.child.wait();
    SERVERS
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .retain(|&g| g != session.group);
}

/// The reader thread: stdout lines to the channel, each at most `limit` bytes.
fn read_lines(
    stdout: impl Read,
    limit: &AtomicUsize,
    partial: &AtomicUsize,
    events: &Sender<Event>,
) {
    let mut reader = BufReader::with_capacity(1 << 16, stdout);
    let mut line: Vec<u8> = Vec::new();
    loop {
        let buffer = match reader.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                let _ = events.send(Event::ReadFailed(e));
                return;
            }
        };
        if buffer.is_empty() {
            let _ = events.send(Event::Eof(line.len()));
            return;
        }
        let (take, complete) = match buffer.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (buffer.len(), false),
        };
        let max = limit.load(Ordering::Relaxed);
        if line.len() + take > max {
            let _ = events.send(Event::TooLong(max));
            return;
        }
        line.extend_from_slice(&buffer[..take]);
        reader.consume(take);
        partial.store(if complete { 0 } else { line.len() }, Ordering::Relaxed);
        if complete {
            line.pop();
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            let text = String::from_utf8_lossy(&line).into_owned();
            line.clear();
            if events.send(Event::Line(text)).is_err() {
                return;
            }
        }
    }
}

/// The longest stderr line kept, bytes (the rest of the line is dropped).
const STDERR_LINE: usize = 500;

/// What the stderr thread keeps: the last whole lines and the one being written.
#[derive(Default)]
struct StderrTail {
    lines: VecDeque<String>,
    current: Vec<u8>,
    /// The current line was longer than [`STDERR_LINE`].
    cut: bool,
}

impl StderrTail {
    fn text(bytes: &[u8], cut: bool) -> String {
        let mut text = sanitize(&String::from_utf8_lossy(bytes));
        if cut {
            text.push('…');
        }
        text
    }

    /// The kept lines, the unfinished one last.
    fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self.lines.iter().cloned().collect();
        if !self.current.is_empty() {
            out.push(Self::text(&self.current, self.cut));
        }
        out
    }
}

/// The stderr thread: keep the last `keep` lines, each cut to [`STDERR_LINE`] bytes, whatever
/// the server writes (a progress bar redrawn with `\r`, megabytes without a newline): memory
/// stays bounded.
fn keep_tail(mut stderr: impl Read, tail: &Mutex<StderrTail>, keep: usize) {
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        let n = match stderr.read(&mut buffer) {
            Ok(0) => return,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => return,
        };
        let mut tail = tail.lock().unwrap_or_else(PoisonError::into_inner);
        for &byte in &buffer[..n] {
            if byte == b'\n' || byte == b'\r' {
                if !tail.current.is_empty() {
                    let line = StderrTail::text(&tail.current, tail.cut);
                    tail.lines.push_back(line);
                    while tail.lines.len() > keep {
                        tail.lines.pop_front();
                    }
                }
                tail.current.clear();
                tail.cut = false;
            } else if tail.current.len() < STDERR_LINE {
                tail.current.push(byte);
            } else {
                tail.cut = true;
            }
        }
    }
}

/// The writer thread: requests to the server's stdin until the channel closes.
fn write_requests(mut stdin: ChildStdin, requests: &Receiver<Vec<u8>>, events: &Sender<Event>) {
    while let Ok(bytes) = requests.recv() {
        if let Err(e) = stdin.write_all(&bytes).and_then(|()| stdin.flush()) {
            let _ = events.send(Event::WriteFailed(e));
            return;
        }
    }
}

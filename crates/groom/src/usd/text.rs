//! The `.usda` text syntax: the nesting guard before the parser, the escape of UTF-8
//! identifiers the parser cannot take, and text in and out of a layer.

use super::names::UsdNames;
use super::read::decode_data;
use super::write::{Animation, check_animation, encode_data};
use crate::binary::malformed;
use crate::error::{GroomError, Result};
use crate::io::{Format, ReadOptions, check_writable, finish_read};
use crate::model::Groom;
use openusd::sdf::{self};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The deepest nesting of `{`, `(` and `[` (counted together) a `.usda` file may have; deeper
/// files are refused before parsing with an error naming the line. The USD text parser recurses
/// once per level (prims, dictionaries, metadata, arrays), so 10,000 nested prims overflowed the
/// stack and aborted the process; a real groom needs about 6 levels
/// (`def Xform` ancestors, the curves prim, its points array of tuples).
pub const MAX_NESTING: usize = 200;

/// The most elements a group name (prim path) may have for the writer: each element nests one
/// prim (`def Xform "Groom" { ... }`), and a curves prim nests at most 3 levels more (an
/// attribute's metadata, an array, a tuple), so every file the writer makes stays within
/// [`MAX_NESTING`] and reads back. Without it a 20 KB JSON groom whose group was named
/// `/a/a/.../a` (10,000 elements) was written as a 600 MB `.usda` (every prim repeats its full
/// path) that no reader could read.
pub const MAX_PRIM_DEPTH: usize = MAX_NESTING - 10;

/// Read a groom from `.usda` text with the default [`ReadOptions`] (parse and validate).
pub fn read_str(text: &str) -> Result<Groom> {
    finish_read(decode(text)?.0, Format::Usda, &ReadOptions::default()).map(|(g, _)| g)
}

/// Encode a groom as `.usda` text (validates first).
pub fn write_string(groom: &Groom) -> Result<String> {
    check_writable(groom)?;
    encode(groom, &UsdNames::default())
}

/// Encode a groom as `.usda` text with time-sampled `points` (validates first): the layer sets
/// `timeCodesPerSecond`, `framesPerSecond`, `startTimeCode` and `endTimeCode`, and each
/// curves prim's `points` keeps the groom's points as its default and gets one time sample
/// (`point3f[]`) per frame. Every frame must have one finite position per point.
pub fn write_string_animated(groom: &Groom, animation: &Animation<'_>) -> Result<String> {
    check_animation(groom, animation)?;
    encode_text(groom, &UsdNames::default(), Some(animation))
}

/// Parse without validation of values (the read pipeline validates).
pub(crate) fn decode(text: &str) -> Result<(Groom, Vec<String>)> {
    if text.trim().is_empty() {
        return Err(malformed("empty file: no USD layer"));
    }
    check_nesting(text)?;
    // The tokenizer takes ASCII identifiers only; usd-core writes UTF-8 ones (`crème`). They
    // are read through an ASCII spelling and given back their own afterwards.
    let escaped = escape_utf8_identifiers(text);
    let text = escaped.as_deref().unwrap_or(text);
    let parsed = catch_unwind(AssertUnwindSafe(|| {
        let mut parser = openusd::usda::parser::Parser::new(text);
        match parser.parse() {
            Ok(specs) => Ok(specs),
            Err(e) => Err(match parser.last_error_highlight() {
                Some(h) => format!("line {}, column {}: {e:#}", h.line, h.column),
                None => format!("{e:#}"),
            }),
        }
    }));
    let specs = match parsed {
        Ok(Ok(specs)) => specs,
        Ok(Err(message)) => return Err(malformed(format!("USD text parse error at {message}"))),
        Err(_) => return Err(malformed("the USD text parser failed (openusd panicked)")),
    };
    let (mut groom, mut notes) = decode_data(&sdf::Data::from_specs(specs))?;
    if escaped.is_some() {
        for note in &mut notes {
            *note = unescape_utf8_identifiers(note);
        }
        groom.primvars = std::mem::take(&mut groom.primvars)
            .into_iter()
            .map(|(name, values)| (unescape_utf8_identifiers(&name), values))
            .collect();
        for group in &mut groom.groups {
            group.name = unescape_utf8_identifiers(&group.name);
        }
    }
    Ok((groom, notes))
}

/// How a non-ASCII character of an identifier is spelt for the tokenizer: `__utf8x` and its
/// code point in hex, then `__`.
pub(super) const UTF8_ESCAPE: &str = "__utf8x";

/// `text` with every non-ASCII character outside strings, asset paths and comments spelt as
/// [`UTF8_ESCAPE`] says, or `None` when there is none (or the text already holds the escape,
/// which could not then be told apart).
pub(super) fn escape_utf8_identifiers(text: &str) -> Option<String> {
    if text.is_ascii() || text.contains(UTF8_ESCAPE) {
        return None;
    }
    let mut out = String::with_capacity(text.len() + 64);
    let mut escaped = false;
    let mut rest = text;
    // Regions copied as they are: (opening, closing, backslash escapes inside).
    const VERBATIM: [(&str, &str, bool); 8] = [
        ("\"\"\"", "\"\"\"", false),
        ("'''", "'''", false),
        ("\"", "\"", true),
        ("'", "'", true),
        ("@@@", "@@@", false),
        ("@", "@", false),
        ("#", "\n", false),
        ("/*", "*/", false),
    ];
    'scan: while let Some(c) = rest.chars().next() {
        for (open, close, backslash) in VERBATIM {
            if let Some(after) = rest.strip_prefix(open) {
                let mut end = 0;
                let bytes = after.as_bytes();
                loop {
                    match after[end..].find(close) {
                        // Unterminated: the parser reports it; copy the rest.
                        None => {
                            end = after.len();
                            break;
                        }
                        Some(at) => {
                            let at = end + at;
                            let backslashes = bytes[..at]
                                .iter()
                                .rev()
                                .take_while(|&&b| b == b'\\')
                                .count();
                            end = at + close.len();
                            if !(backslash && backslashes % 2 == 1) {
                                break;
                            }
                        }
                    }
                }
                let taken = open.len() + end;
                out.push_str(&rest[..taken]);
                rest = &rest[taken..];
                continue 'scan;
            }
        }
        if c.is_ascii() {
            out.push(c);
        } else {
            out.push_str(&format!("{UTF8_ESCAPE}{:x}__", u32::from(c)));
            escaped = true;
        }
        rest = &rest[c.len_utf8()..];
    }
    escaped.then_some(out)
}

/// The name `name` read through [`escape_utf8_identifiers`], with its own characters back.
pub(super) fn unescape_utf8_identifiers(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut rest = name;
    while let Some(at) = rest.find(UTF8_ESCAPE) {
        out.push_str(&rest[..at]);
        let after = &rest[at + UTF8_ESCAPE.len()..];
        let decoded = after.find("__").and_then(|end| {
            u32::from_str_radix(&after[..end], 16)
                .ok()
                .and_then(char::from_u32)
                .map(|c| (c, end + 2))
        });
        match decoded {
            Some((c, used)) => {
                out.push(c);
                rest = &after[used..];
            }
            None => {
                out.push_str(UTF8_ESCAPE);
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Refuse `.usda` text nested deeper than [`MAX_NESTING`] levels of `{`, `(` and `[`, before
/// the recursive parser sees it. A cheap scan that follows the tokenizer's rules for what is not
/// code: strings (`"..."` and `'...'` with backslash escapes, `"""..."""` and `'''...'''`),
/// asset paths (`@...@`, `@@@...@@@`), `#` line comments (the `#usda` header is one) and
/// `/* */` block comments; brackets inside them do not count. Closing brackets are not matched
/// against their openers (the parser reports mismatches); the depth never goes below 0. An
/// unterminated string or comment ends the scan: the tokenizer fails there too, so the parser
/// never recurses past it.
pub(super) fn check_nesting(text: &str) -> Result<()> {
    let bytes = text.as_bytes();
    let mut depth = 0usize;
    let mut line = 1usize;
    let mut i = 0usize;
    // Skip to just after the first occurrence of `end` at or after `from`, counting lines;
    // `None` if it does not occur.
    let skip_to = |from: usize, end: &[u8], line: &mut usize| -> Option<usize> {
        let rest = bytes.get(from..)?;
        let at = rest.windows(end.len()).position(|w| w == end)?;
        *line += rest[..at + end.len()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        Some(from + at + end.len())
    };
    while i < bytes.len() {
        let b = bytes[i];
        let next = match b {
            b'\n' => {
                line += 1;
                Some(i + 1)
            }
            b'#' => Some(
                bytes[i..]
                    .iter()
                    .position(|&c| c == b'\n' || c == b'\r')
                    .map_or(bytes.len(), |n| i + n),
            ),
            b'/' if bytes.get(i + 1) == Some(&b'*') => skip_to(i + 2, b"*/", &mut line),
            b'"' | b'\'' => {
                let triple = [b, b, b];
                if bytes[i..].starts_with(&triple) {
                    skip_to(i + 3, &triple, &mut line)
                } else {
                    // Backslash escapes; the tokenizer lets such a string span lines.
                    let mut j = i + 1;
                    loop {
                        match bytes.get(j) {
                            None => break None,
                            Some(&c) if c == b => break Some(j + 1),
                            Some(b'\\') => {
                                if bytes.get(j + 1) == Some(&b'\n') {
                                    line += 1;
                                }
                                j += 2;
                            }
                            Some(b'\n') => {
                                line += 1;
                                j += 1;
                            }
                            Some(_) => j += 1,
                        }
                    }
                }
            }
            b'@' => {
                if bytes[i..].starts_with(b"@@@") {
                    skip_to(i + 3, b"@@@", &mut line)
                } else {
                    skip_to(i + 1, b"@", &mut line)
                }
            }
            b'{' | b'(' | b'[' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(malformed(format!(
                        "line {line}: `{}` nests deeper than {MAX_NESTING} levels of {{, ( and [ \
                         (this reader's limit; a groom needs a handful): refused before parsing",
                        char::from(b)
                    )));
                }
                Some(i + 1)
            }
            b'}' | b')' | b']' => {
                depth = depth.saturating_sub(1);
                Some(i + 1)
            }
            _ => Some(i + 1),
        };
        match next {
            Some(n) => i = n,
            None => break,
        }
    }
    Ok(())
}

/// Encode an already validated groom.
pub(crate) fn encode(groom: &Groom, names: &UsdNames) -> Result<String> {
    encode_text(groom, names, None)
}

/// [`encode`], with the points time-sampled when `animation` is given.
pub(super) fn encode_text(
    groom: &Groom,
    names: &UsdNames,
    animation: Option<&Animation<'_>>,
) -> Result<String> {
    let data = encode_data(groom, names, animation)?;
    openusd::usda::TextWriter::write_to_string(&data)
        .map_err(|e| GroomError::invalid(None, None, format!("USD text writer failed: {e:#}")))
}

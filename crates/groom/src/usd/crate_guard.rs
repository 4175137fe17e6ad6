//! The guard in front of `openusd`'s crate reader: a `.usdc` file checked from its bytes alone.
//!
//! `openusd` 0.6.0's crate reader trusts the file: it hits `todo!()` on crate versions before
//! 0.4.0 and on chunked LZ4 blocks, allocates whatever a count in the file says (a 100-byte file
//! could ask for terabytes, and a failed allocation aborts the process), indexes tables
//! without bounds checks and decodes the path tree without checking that its jumps form a
//! tree. So every file is checked by [`check`] first, from the bytes alone and in time and
//! memory proportional to the file (each LZ4 block is decompressed into at most
//! 255 × its compressed size, the format's own bound):
//! - the header: magic `PXR-USDC`, version 0.4.0 to 0.12.0 (older: "re-save it with a newer
//!   USD"; newer: "not supported by this reader"), the table of contents and its 1 to 63
//!   sections inside the file;
//! - the structural sections (TOKENS, STRINGS, FIELDS, FIELDSETS, PATHS, SPECS) exactly as the
//!   reader will read them: every size inside the file, every LZ4 block unchunked (a chunked
//!   block, which USD writes for blocks over about 2 GB, is an error saying so), every count
//!   consistent with the data that holds it, every index into the tokens, strings, fields,
//!   fieldsets and paths in range, and the path tree's jumps visiting every entry once;
//! - every field value: arrays (plain or integer/float compressed) whose element counts fit
//!   the bytes after them, token, string and path vectors, time samples (times and values,
//!   recursively), dictionaries (nested at most [`MAX_VALUE_DEPTH`] deep), list ops of tokens,
//!   strings, paths and integers, variant selections. Fields of any other value type
//!   (references, payloads, splines, relocates, ...) are not checked; this reader never reads
//!   their values, and if the groom reader asks for one, the read is refused naming the field.
//!

use std::collections::BTreeSet;

use super::usdc::MAGIC;
use crate::binary::malformed;
use crate::error::{GroomError, Result};

/// The deepest nesting of values (time samples, dictionaries) the guard accepts; `openusd`
/// recurses once per level.
pub const MAX_VALUE_DEPTH: usize = 16;

/// What [`check`] found besides "safe to open".
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CrateCheck {
    /// The crate version (major, minor, patch).
    pub version: (u8, u8, u8),
    /// Names of fields with at least one value of a type the guard does not check.
    pub unchecked_fields: BTreeSet<String>,
}

/// LZ4's largest expansion: one compressed byte gives at most 255 bytes.
const LZ4_MAX_RATIO: usize = 255;

/// A bounds-checked little-endian reader over the file's bytes.
pub(super) struct Bytes<'a> {
    data: &'a [u8],
    pub(super) pos: usize,
}

impl<'a> Bytes<'a> {
    pub(super) fn at(data: &'a [u8], pos: u64, what: &str) -> Result<Self> {
        let pos = usize::try_from(pos)
            .ok()
            .filter(|&p| p <= data.len())
            .ok_or_else(|| {
                bad(format!(
                    "{what} at offset {pos} is past the end of the file"
                ))
            })?;
        Ok(Bytes { data, pos })
    }

    pub(super) fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    pub(super) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        if n > self.remaining() {
            return Err(bad(format!(
                "{what} needs {n} bytes at offset {} but the file has {} left",
                self.pos,
                self.remaining()
            )));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    pub(super) fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.take(1, what)?[0])
    }

    pub(super) fn u32(&mut self, what: &str) -> Result<u32> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub(super) fn u64(&mut self, what: &str) -> Result<u64> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    /// A u64 count whose `element_size`-byte elements must fit in the rest of the file.
    pub(super) fn count(&mut self, element_size: usize, what: &str) -> Result<usize> {
        let n = self.u64(what)?;
        let fits = usize::try_from(n)
            .ok()
            .and_then(|n| n.checked_mul(element_size.max(1)))
            .is_some_and(|bytes| bytes <= self.remaining());
        if !fits {
            return Err(bad(format!(
                "{what} is {n}, more than the {} bytes after it can hold",
                self.remaining()
            )));
        }
        Ok(n as usize)
    }

    /// A u64 count that `read_compressed` allocates `estimate(count)` bytes for; bounded by
    /// what any LZ4 block in the rest of the file can decompress to.
    pub(super) fn bounded_count(&mut self, what: &str) -> Result<usize> {
        let n = self.u64(what)?;
        let limit = self.remaining().saturating_mul(4 * LZ4_MAX_RATIO) + 64;
        usize::try_from(n)
            .ok()
            .filter(|&n| n <= limit)
            .ok_or_else(|| bad(format!("{what} is {n}: absurd for a file of this size")))
    }

    /// One `read_compressed` block: u64 compressed size, then an LZ4 block whose first byte is
    /// the chunk count. `estimate` is the buffer `openusd` allocates (it must be bounded:
    /// checked here against the largest output the block can have); returns the decompressed
    /// bytes.
    pub(super) fn lz4_block(&mut self, estimate: usize, what: &str) -> Result<Vec<u8>> {
        let size = self.count(1, &format!("{what}: compressed size"))?;
        let block = self.take(size, what)?;
        let (&chunks, body) = block
            .split_first()
            .ok_or_else(|| bad(format!("{what}: empty LZ4 block")))?;
        if chunks != 0 {
            return Err(GroomError::Malformed {
                path: Default::default(),
                message: format!(
                    "USD crate file: {what} is a chunked LZ4 block ({chunks} chunks), which \
                     openusd 0.6.0 cannot read (USD writes them only for blocks over about 2 GB)"
                ),
            });
        }
        let capacity = estimate.min(body.len().saturating_mul(LZ4_MAX_RATIO) + 64);
        let mut out = vec![0u8; capacity];
        let n = lz4_flex::block::decompress_into(body, &mut out)
            .map_err(|e| bad(format!("{what}: corrupt LZ4 block ({e})")))?;
        out.truncate(n);
        Ok(out)
    }

    /// `read_encoded_ints(count)`: an LZ4 block of USD's integer coding. The values are the
    /// running sums; the caller truncates them to the integer type `openusd` decodes into.
    pub(super) fn encoded_ints(
        &mut self,
        count: usize,
        wide: bool,
        what: &str,
    ) -> Result<Vec<i64>> {
        let estimate = encoded_buffer_size(count);
        let buffer = self.lz4_block(estimate, what)?;
        decode_ints(&buffer, count, wide).ok_or_else(|| {
            bad(format!(
                "{what}: {count} encoded integers do not fit in {} decoded bytes",
                buffer.len()
            ))
        })
    }
}

fn bad(message: impl std::fmt::Display) -> GroomError {
    malformed(format!("USD crate file: {message}"))
}

/// `openusd`'s buffer estimate for `count` encoded 32-bit integers.
fn encoded_buffer_size(count: usize) -> usize {
    if count == 0 {
        0
    } else {
        4usize
            .saturating_add((count.saturating_mul(2)).div_ceil(8))
            .saturating_add(count.saturating_mul(4))
    }
}

/// USD's integer coding (`Usd_IntegerCompression`): a common delta, 2-bit codes (4 per byte),
/// then the other deltas at 1/2/4 (or 2/4/8 when `wide`) bytes; values are running sums.
/// `None` when the data is too short.
fn decode_ints(data: &[u8], count: usize, wide: bool) -> Option<Vec<i64>> {
    if count == 0 {
        return Some(Vec::new());
    }
    let word: usize = if wide { 8 } else { 4 };
    let code_bytes = count.checked_mul(2)?.div_ceil(8);
    let codes = data.get(word..word.checked_add(code_bytes)?)?;
    let common = if wide {
        i64::from_le_bytes(data.get(..8)?.try_into().ok()?)
    } else {
        i64::from(i32::from_le_bytes(data.get(..4)?.try_into().ok()?))
    };
    let mut rest = data.get(word + code_bytes..)?;
    let mut take = |n: usize| -> Option<i64> {
        let (head, tail) = rest.split_at_checked(n)?;
        rest = tail;
        Some(match n {
            1 => i64::from(head[0] as i8),
            2 => i64::from(i16::from_le_bytes([head[0], head[1]])),
            4 => i64::from(i32::from_le_bytes(head.try_into().ok()?)),
            _ => i64::from_le_bytes(head.try_into().ok()?),
        })
    };
    let mut out = Vec::with_capacity(count);
    let mut prev = 0i64;
    'codes: for &code in codes {
        for slot in 0..4 {
            if out.len() == count {
                break 'codes;
            }
            let delta = match ((code >> (2 * slot)) & 3, wide) {
                (0, _) => common,
                (1, false) => take(1)?,
                (1, true) => take(2)?,
                (2, false) => take(2)?,
                (2, true) => take(4)?,
                (_, false) => take(4)?,
                (_, true) => take(8)?,
            };
            prev = prev.wrapping_add(delta);
            out.push(prev);
        }
    }
    Some(out)
}

/// Crate value types (`usdc` `Type` numbers) the guard knows.
pub(super) mod ty {
    pub const BOOL: u8 = 1;
    pub const UCHAR: u8 = 2;
    pub const INT: u8 = 3;
    pub const UINT: u8 = 4;
    pub const INT64: u8 = 5;
    pub const UINT64: u8 = 6;
    pub const HALF: u8 = 7;
    pub const FLOAT: u8 = 8;
    pub const DOUBLE: u8 = 9;
    pub const STRING: u8 = 10;
    pub const TOKEN: u8 = 11;
    pub const ASSET_PATH: u8 = 12;
    pub const DICTIONARY: u8 = 31;
    pub const TOKEN_LIST_OP: u8 = 32;
    pub const STRING_LIST_OP: u8 = 33;
    pub const PATH_LIST_OP: u8 = 34;
    pub const INT_LIST_OP: u8 = 36;
    pub const INT64_LIST_OP: u8 = 37;
    pub const UINT_LIST_OP: u8 = 38;
    pub const UINT64_LIST_OP: u8 = 39;
    pub const PATH_VECTOR: u8 = 40;
    pub const TOKEN_VECTOR: u8 = 41;
    pub const SPECIFIER: u8 = 42;
    pub const PERMISSION: u8 = 43;
    pub const VARIABILITY: u8 = 44;
    pub const VARIANT_SELECTION_MAP: u8 = 45;
    pub const TIME_SAMPLES: u8 = 46;
    pub const DOUBLE_VECTOR: u8 = 48;
    pub const STRING_VECTOR: u8 = 50;
    pub const VALUE_BLOCK: u8 = 51;
    pub const VALUE: u8 = 52;
    pub const TIME_CODE: u8 = 56;
    pub const PATH_EXPRESSION: u8 = 57;
    pub const LAST: u8 = 58;
}

/// The on-disk size of one array element of a crate type, for the plainly stored arrays.
fn element_size(t: u8) -> Option<usize> {
    Some(match t {
        ty::BOOL | ty::UCHAR => 1,
        ty::INT | ty::UINT | ty::FLOAT | ty::TOKEN => 4,
        ty::INT64 | ty::UINT64 | ty::DOUBLE | ty::TIME_CODE => 8,
        ty::HALF => 2,
        16 => 32,  // Quatd
        17 => 16,  // Quatf
        18 => 8,   // Quath
        19 => 16,  // Vec2d
        20 => 8,   // Vec2f
        21 => 4,   // Vec2h
        22 => 8,   // Vec2i
        23 => 24,  // Vec3d
        24 => 12,  // Vec3f
        25 => 6,   // Vec3h
        26 => 12,  // Vec3i
        27 => 32,  // Vec4d
        28 => 16,  // Vec4f
        29 => 8,   // Vec4h
        30 => 16,  // Vec4i
        13 => 32,  // Matrix2d
        14 => 72,  // Matrix3d
        15 => 128, // Matrix4d
        _ => return None,
    })
}

/// The tables a value check needs.
struct Tables {
    version: (u8, u8, u8),
    tokens: usize,
    strings: Vec<u32>,
    paths: usize,
    /// How many more values may be checked: a file's values are a tree of at most one value
    /// per 8 bytes, so this bounds the work on files whose offsets make a graph of them.
    budget: std::cell::Cell<usize>,
}

impl Tables {
    fn at_least(&self, minor: u8) -> bool {
        self.version.0 > 0 || self.version.1 >= minor
    }

    fn token(&self, i: u64, what: &str) -> Result<()> {
        if i >= self.tokens as u64 {
            return Err(bad(format!(
                "{what}: token index {i} out of range ({} tokens)",
                self.tokens
            )));
        }
        Ok(())
    }

    fn string(&self, i: u64, what: &str) -> Result<()> {
        match self.strings.get(i as usize) {
            Some(&t) if i <= u32::MAX as u64 => self.token(u64::from(t), what),
            _ => Err(bad(format!(
                "{what}: string index {i} out of range ({} strings)",
                self.strings.len()
            ))),
        }
    }

    fn path(&self, i: u64, what: &str) -> Result<()> {
        if i >= self.paths as u64 {
            return Err(bad(format!(
                "{what}: path index {i} out of range ({} paths)",
                self.paths
            )));
        }
        Ok(())
    }
}

pub(super) const ARRAY_BIT: u64 = 1 << 63;
pub(super) const INLINED_BIT: u64 = 1 << 62;
pub(super) const COMPRESSED_BIT: u64 = 1 << 61;
pub(super) const PAYLOAD_MASK: u64 = (1 << 48) - 1;

/// Check one value as `openusd`'s `CrateFile::value` will read it. `Ok(false)`: a type this
/// guard does not check (the value must not be read).
fn check_value(data: &[u8], t: &Tables, rep: u64, depth: usize, what: &str) -> Result<bool> {
    if depth > MAX_VALUE_DEPTH {
        return Err(bad(format!(
            "{what}: values nested deeper than {MAX_VALUE_DEPTH}"
        )));
    }
    let budget = t.budget.get();
    if budget == 0 {
        return Err(bad(format!(
            "{what}: the values refer to each other more often than a file of this size can"
        )));
    }
    t.budget.set(budget - 1);
    let kind = ((rep >> 48) & 0xFF) as u8;
    let array = rep & ARRAY_BIT != 0;
    let inlined = rep & INLINED_BIT != 0;
    let compressed = rep & COMPRESSED_BIT != 0;
    let payload = rep & PAYLOAD_MASK;
    if kind == 0 || kind > ty::LAST {
        return Err(bad(format!("{what}: invalid value type {kind}")));
    }
    if inlined && array {
        return Err(bad(format!("{what}: an array marked as inlined")));
    }
    if compressed && !(array && matches!(kind, ty::INT..=ty::DOUBLE | ty::TIME_CODE)) {
        return Err(bad(format!(
            "{what}: a value of type {kind} marked as compressed (only int and float arrays \
             can be)"
        )));
    }
    if inlined {
        return match kind {
            ty::TOKEN | ty::ASSET_PATH | ty::PATH_EXPRESSION => {
                t.token(payload & 0xFFFF_FFFF, what).map(|_| true)
            }
            ty::STRING => t.string(payload & 0xFFFF_FFFF, what).map(|_| true),
            // Scalars held in the rep itself, and an empty dictionary.
            ty::BOOL..=ty::DOUBLE
            | 13..=30
            | ty::DICTIONARY
            | ty::SPECIFIER
            | ty::PERMISSION
            | ty::VARIABILITY
            | ty::VALUE_BLOCK
            | ty::VALUE
            | ty::TIME_CODE => Ok(true),
            // Anything else `openusd` would read from the payload as an offset.
            _ => Ok(false),
        };
    }
    let mut b = Bytes::at(data, payload, what)?;
    if array && matches!(kind, ty::STRING | ty::ASSET_PATH) || kind == ty::STRING_VECTOR {
        return index_vector(&mut b, what, |i| t.string(i, what));
    }
    if kind == ty::TOKEN_VECTOR {
        return index_vector(&mut b, what, |i| t.token(i, what));
    }
    if kind == ty::PATH_VECTOR {
        return index_vector(&mut b, what, |i| t.path(i, what));
    }
    if array || kind == ty::DOUBLE_VECTOR {
        let kind = if kind == ty::DOUBLE_VECTOR {
            ty::DOUBLE
        } else {
            kind
        };
        let Some(size) = element_size(kind) else {
            return Ok(false);
        };
        if payload == 0 {
            return Ok(true);
        }
        if !t.at_least(5) {
            b.u32(what)?;
        }
        let count = if t.at_least(7) {
            b.u64(what)?
        } else {
            u64::from(b.u32(what)?)
        };
        let ints = matches!(kind, ty::INT | ty::UINT | ty::INT64 | ty::UINT64);
        let floats = matches!(kind, ty::HALF | ty::FLOAT | ty::DOUBLE | ty::TIME_CODE);
        let wide = matches!(kind, ty::INT64 | ty::UINT64);
        let packed =
            compressed && count >= 4 && ((ints && t.at_least(5)) || (floats && t.at_least(6)));
        let limit = (b.remaining() as u64).saturating_mul(4 * LZ4_MAX_RATIO as u64) + 64;
        if packed {
            if count > limit {
                return Err(bad(format!("{what}: array of {count} elements: absurd")));
            }
            let count = count as usize;
            let code = if floats { b.u8(what)? } else { b'i' };
            match code {
                b'i' => {
                    b.encoded_ints(count, wide, what)?;
                }
                b't' => {
                    let lut = b.u32(what)? as usize;
                    b.take(lut.saturating_mul(size), what)?;
                    let indices = b.encoded_ints(count, false, what)?;
                    if indices.iter().any(|&i| i as u32 as usize >= lut) {
                        return Err(bad(format!("{what}: lookup index out of range")));
                    }
                }
                other => {
                    return Err(bad(format!(
                        "{what}: invalid compressed array code {other}"
                    )));
                }
            }
        } else {
            let fits = usize::try_from(count)
                .ok()
                .and_then(|c| c.checked_mul(size))
                .is_some_and(|n| n <= b.remaining());
            if !fits {
                return Err(bad(format!(
                    "{what}: array of {count} elements does not fit in the {} bytes after it",
                    b.remaining()
                )));
            }
            if kind == ty::TOKEN {
                for _ in 0..count {
                    let i = b.u32(what)?;
                    t.token(u64::from(i), what)?;
                }
            }
        }
        return Ok(true);
    }
    match kind {
        ty::TOKEN => {
            let i = b.u64(what)?;
            t.token(i, what).map(|_| true)
        }
        ty::ASSET_PATH => {
            let i = b.u32(what)?;
            t.string(u64::from(i), what).map(|_| true)
        }
        ty::STRING => {
            let i = b.u32(what)?;
            t.string(u64::from(i), what).map(|_| true)
        }
        ty::TIME_SAMPLES => {
            let times_at = jump(&mut b, what)?;
            let mut tb = Bytes::at(data, times_at as u64, what)?;
            let times = tb.u64(what)?;
            let times_kind = ((times >> 48) & 0xFF) as u8;
            let times_array = times & ARRAY_BIT != 0;
            if !(times_kind == ty::DOUBLE_VECTOR || times_kind == ty::DOUBLE && times_array) {
                return Err(bad(format!("{what}: time samples without double times")));
            }
            if !check_value(data, t, times, depth + 1, what)? {
                return Ok(false);
            }
            let values_at = jump(&mut tb, what)?;
            let mut vb = Bytes::at(data, values_at as u64, what)?;
            let count = vb.count(8, what)?;
            let mut all = true;
            for _ in 0..count {
                let v = vb.u64(what)?;
                all &= check_value(data, t, v, depth + 1, what)?;
            }
            Ok(all)
        }
        ty::DICTIONARY => {
            let count = b.count(12, what)?;
            let mut all = true;
            for _ in 0..count {
                let key = b.u32(what)?;
                t.string(u64::from(key), what)?;
                let at = jump(&mut b, what)?;
                let mut vb = Bytes::at(data, at as u64, what)?;
                let v = vb.u64(what)?;
                all &= check_value(data, t, v, depth + 1, what)?;
                b = vb;
            }
            Ok(all)
        }
        ty::TOKEN_LIST_OP
        | ty::STRING_LIST_OP
        | ty::PATH_LIST_OP
        | ty::INT_LIST_OP
        | ty::INT64_LIST_OP
        | ty::UINT_LIST_OP
        | ty::UINT64_LIST_OP => {
            let header = b.u8(what)?;
            // explicit, added, prepended, appended, deleted, ordered item lists
            let lists = [1u8 << 1, 1 << 2, 1 << 5, 1 << 6, 1 << 3, 1 << 4]
                .iter()
                .filter(|&&bit| header & bit != 0)
                .count();
            for _ in 0..lists {
                match kind {
                    ty::TOKEN_LIST_OP => {
                        index_vector(&mut b, what, |i| t.token(i, what))?;
                    }
                    ty::STRING_LIST_OP => {
                        index_vector(&mut b, what, |i| t.string(i, what))?;
                    }
                    ty::PATH_LIST_OP => {
                        index_vector(&mut b, what, |i| t.path(i, what))?;
                    }
                    ty::INT_LIST_OP | ty::UINT_LIST_OP => {
                        let n = b.count(4, what)?;
                        b.take(n * 4, what)?;
                    }
                    _ => {
                        let n = b.count(8, what)?;
                        b.take(n * 8, what)?;
                    }
                }
            }
            Ok(true)
        }
        ty::VARIANT_SELECTION_MAP => {
            let n = b.count(8, what)?;
            for _ in 0..2 * n {
                let i = b.u32(what)?;
                t.string(u64::from(i), what)?;
            }
            Ok(true)
        }
        ty::VALUE_BLOCK | ty::VALUE | ty::SPECIFIER | ty::PERMISSION | ty::VARIABILITY => Ok(true),
        k if element_size(k).is_some() => Ok(true), // a scalar read in place: bounded
        _ => Ok(false),
    }
}

/// A relative jump (i64, from the position before it) as `openusd` applies it.
fn jump(b: &mut Bytes<'_>, what: &str) -> Result<usize> {
    let from = b.pos;
    let offset = b.u64(what)? as i64;
    (from as i64)
        .checked_add(offset)
        .and_then(|p| usize::try_from(p).ok())
        .filter(|&p| p <= b.data.len())
        .ok_or_else(|| bad(format!("{what}: a value offset points outside the file")))
}

/// A u64 count then that many u32 indices, each checked.
fn index_vector(b: &mut Bytes<'_>, what: &str, check: impl Fn(u64) -> Result<()>) -> Result<bool> {
    let n = b.count(4, what)?;
    for _ in 0..n {
        check(u64::from(b.u32(what)?))?;
    }
    Ok(true)
}

/// Check a crate file before `openusd` reads it (see the module documentation). Errors are
/// [`GroomError::Malformed`] without a file name.
pub fn check(data: &[u8]) -> Result<CrateCheck> {
    let mut h = Bytes::at(data, 0, "header")?;
    let magic = h.take(8, "the header")?;
    if magic != MAGIC {
        return Err(bad("not a crate file (no PXR-USDC header)"));
    }
    let v = h.take(8, "the header")?;
    let version = (v[0], v[1], v[2]);
    let shown = format!("{}.{}.{}", v[0], v[1], v[2]);
    if v[0] != 0 || v[1] < 4 {
        return Err(bad(format!(
            "crate version {shown} is older than 0.4.0, which openusd 0.6.0 cannot read; \
             re-save the file with a current USD (usdcat in.usd -o out.usdc)"
        )));
    }
    if v[1] > 12 {
        return Err(bad(format!(
            "crate version {shown} is newer than this reader supports (up to 0.12.0)"
        )));
    }
    let toc = h.u64("the table of contents offset")?;
    if toc == 0 {
        return Err(bad("invalid table of contents offset 0"));
    }
    let mut tb = Bytes::at(data, toc, "the table of contents")?;
    let count = tb.count(32, "the section count")?;
    if count == 0 || count >= 64 {
        return Err(bad(format!("{count} sections (1 to 63 expected)")));
    }
    let mut sections = Vec::new();
    for _ in 0..count {
        let name = tb.take(16, "a section")?;
        let end = name.iter().position(|&c| c == 0).unwrap_or(16);
        let name = String::from_utf8_lossy(&name[..end]).into_owned();
        let start = tb.u64("a section start")?;
        let size = tb.u64("a section size")?;
        if start
            .checked_add(size)
            .is_none_or(|e| e > data.len() as u64)
        {
            return Err(bad(format!(
                "section {name} ({size} bytes at {start}) reaches past the end of the file"
            )));
        }
        sections.push((name, start));
    }
    // `openusd` uses the first section of each name.
    let section = |name: &str| {
        sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, start)| start)
    };

    // TOKENS: count, uncompressed size, one block of NUL-terminated names.
    let mut tokens = 0usize;
    if let Some(start) = section("TOKENS") {
        let mut b = Bytes::at(data, start, "TOKENS")?;
        let count = b.bounded_count("the token count")?;
        let size = b.bounded_count("the tokens' size")?;
        let buffer = b.lz4_block(size, "the TOKENS block")?;
        if buffer.len() != size {
            return Err(bad(format!(
                "the TOKENS block decompresses to {} bytes, not the {size} it claims",
                buffer.len()
            )));
        }
        tokens = if buffer.is_empty() {
            0
        } else {
            buffer.iter().filter(|&&c| c == 0).count()
        };
        if tokens != count || buffer.last().is_some_and(|&c| c != 0) {
            return Err(bad(format!(
                "the TOKENS section claims {count} tokens but holds {tokens}"
            )));
        }
    }
    // STRINGS: count, u32 token indices.
    let mut strings = Vec::new();
    if let Some(start) = section("STRINGS") {
        let mut b = Bytes::at(data, start, "STRINGS")?;
        let count = b.count(4, "the string count")?;
        for _ in 0..count {
            let i = b.u32("a string")?;
            if i as usize >= tokens {
                return Err(bad(format!("string token index {i} out of range")));
            }
            strings.push(i);
        }
    }
    // FIELDS: count, encoded token indices, compressed value reps.
    let mut fields: Vec<(usize, u64)> = Vec::new();
    if let Some(start) = section("FIELDS") {
        let mut b = Bytes::at(data, start, "FIELDS")?;
        let count = b.bounded_count("the field count")?;
        let names = b.encoded_ints(count, false, "the field names")?;
        let reps = b.lz4_block(count.saturating_mul(8), "the field values")?;
        for (&name, rep) in names.iter().zip(reps.chunks_exact(8)) {
            let name = name as u32 as usize;
            if name >= tokens {
                return Err(bad(format!("field token index {name} out of range")));
            }
            let mut a = [0u8; 8];
            a.copy_from_slice(rep);
            fields.push((name, u64::from_le_bytes(a)));
        }
    }
    // FIELDSETS: count, encoded field indices (u32::MAX ends a set).
    let mut fieldsets = 0usize;
    if let Some(start) = section("FIELDSETS") {
        let mut b = Bytes::at(data, start, "FIELDSETS")?;
        let count = b.bounded_count("the fieldset count")?;
        let sets = b.encoded_ints(count, false, "the fieldsets")?;
        for &s in &sets {
            let s = s as u32;
            if s != u32::MAX && s as usize >= fields.len() {
                return Err(bad(format!("fieldset field index {s} out of range")));
            }
        }
        fieldsets = sets.len();
    }
    // PATHS: path count, encoded count, then path indices, element tokens, jumps.
    let mut paths = 0usize;
    if let Some(start) = section("PATHS") {
        let mut b = Bytes::at(data, start, "PATHS")?;
        let count = b.bounded_count("the path count")?;
        let encoded = b.bounded_count("the encoded path count")?;
        if encoded > count {
            return Err(bad(format!(
                "{encoded} encoded paths for a table of {count} paths"
            )));
        }
        let u32s = |v: Vec<i64>| {
            v.into_iter()
                .map(|x| i64::from(x as u32))
                .collect::<Vec<_>>()
        };
        let i32s = |v: Vec<i64>| {
            v.into_iter()
                .map(|x| i64::from(x as i32))
                .collect::<Vec<_>>()
        };
        let indices = u32s(b.encoded_ints(encoded, false, "the path indices")?);
        let elements = i32s(b.encoded_ints(encoded, false, "the path elements")?);
        let jumps = i32s(b.encoded_ints(encoded, false, "the path jumps")?);
        check_path_tree(&indices, &elements, &jumps, count, tokens)?;
        paths = count;
    }
    // SPECS: count, encoded path indices, fieldset indices, spec types.
    if let Some(start) = section("SPECS") {
        let mut b = Bytes::at(data, start, "SPECS")?;
        let count = b.bounded_count("the spec count")?;
        let spec_paths = b.encoded_ints(count, false, "the spec paths")?;
        let spec_sets = b.encoded_ints(count, false, "the spec fieldsets")?;
        b.encoded_ints(count, false, "the spec types")?;
        for (&p, &s) in spec_paths.iter().zip(&spec_sets) {
            let (p, s) = (p as u32 as usize, s as u32 as usize);
            if p >= paths || s >= fieldsets.max(1) {
                return Err(bad(format!(
                    "a spec's path ({p}) or fieldset ({s}) index is out of range"
                )));
            }
        }
    }

    let tables = Tables {
        version,
        tokens,
        strings,
        paths,
        budget: std::cell::Cell::new(data.len() / 8 + 1024),
    };
    let names = token_names(data, &sections)?;
    let mut unchecked_fields = BTreeSet::new();
    for &(name, rep) in &fields {
        let field = names.get(name).cloned().unwrap_or_default();
        if !check_value(data, &tables, rep, 0, &format!("field '{field}'"))? {
            // The crate stores `propertyChildren` under the token `properties`.
            if field == "properties" {
                unchecked_fields.insert("propertyChildren".to_string());
            }
            unchecked_fields.insert(field);
        }
    }
    Ok(CrateCheck {
        version,
        unchecked_fields,
    })
}

/// The token strings (for messages and the unchecked field names); the TOKENS section has
/// been checked already.
pub(super) fn token_names(data: &[u8], sections: &[(String, u64)]) -> Result<Vec<String>> {
    let Some(&(_, start)) = sections.iter().find(|(n, _)| n == "TOKENS") else {
        return Ok(Vec::new());
    };
    let mut b = Bytes::at(data, start, "TOKENS")?;
    b.u64("the token count")?;
    let size = b.u64("the tokens' size")? as usize;
    let mut buffer = b.lz4_block(size, "the TOKENS block")?;
    buffer.pop();
    if buffer.is_empty() {
        return Ok(Vec::new());
    }
    Ok(buffer
        .split(|&c| c == 0)
        .map(|s| String::from_utf8_lossy(s).into_owned())
        .collect())
}

/// Replay `openusd`'s path-tree decoding (`build_compressed_paths`) on the indices alone:
/// every entry visited once, every index and token in range. A file that passes decodes in
/// linear time without out-of-range indexing.
fn check_path_tree(
    indices: &[i64],
    elements: &[i64],
    jumps: &[i64],
    paths: usize,
    tokens: usize,
) -> Result<()> {
    let n = indices.len();
    if n == 0 {
        return Ok(());
    }
    let mut seen = vec![false; n];
    // (next entry, whether its parent is the empty path)
    let mut pending = vec![(0usize, true)];
    while let Some((mut current, mut at_root)) = pending.pop() {
        loop {
            let index = current;
            if index >= n || seen[index] {
                return Err(bad(format!(
                    "the path tree's jumps revisit or pass entry {index} of {n}"
                )));
            }
            seen[index] = true;
            current += 1;
            let target = indices[index];
            if target < 0 || target as u64 >= paths as u64 {
                return Err(bad(format!("path index {target} out of range")));
            }
            if !at_root {
                let token = elements[index].unsigned_abs();
                if token >= tokens as u64 {
                    return Err(bad(format!("path element token {token} out of range")));
                }
            }
            at_root = false;
            let jump = jumps[index];
            let has_child = jump > 0 || jump == -1;
            let has_sibling = jump >= 0;
            if has_child && has_sibling {
                let sibling = index
                    .checked_add(jump as usize)
                    .filter(|&s| s < n)
                    .ok_or_else(|| bad("a path sibling jump points past the table"))?;
                pending.push((sibling, false));
            }
            if !has_child && !has_sibling {
                break;
            }
        }
    }
    Ok(())
}

//! Binary USD (crate files: `.usdc`, and `.usd` whose header says so): the same linear
//! `BasisCurves` data and primvars as [`crate::usda`], read and written with `openusd` 0.6.0's
//! crate reader (`usdc::CrateData`) and writer (`usdc::CrateWriter`, crate version 0.12.0).
//!
//! # Reading
//! Every file is first checked by [`check`] (the guard in front of `openusd`, whose crate
//! reader trusts the file; see its documentation for what it checks), from the
//! bytes alone and in time and memory proportional to the file.
//! What passes is then opened with `CrateData::open(.., safe = true)` (its own index checks);
//! any panic still left in `openusd` is caught as a last resort and becomes a
//! [`GroomError::Malformed`] ("openusd panicked"). The layer is then read exactly like a
//! `.usda` layer ([`crate::usda`] documents what is read: the same code reads both).
//!
//! # Writing
//! The layer [`crate::usda`] would write (same prims, attributes, types and metadata; rest
//! points point3d[]) is encoded by `CrateWriter` and written atomically. Pixar's `usd-core`
//! reads these files (`crates/groom/tests/usd_core.rs`).

use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};

use openusd::sdf::{self, AbstractData, DataError, SpecType, Value};

use super::crate_guard::{
    ARRAY_BIT, Bytes, COMPRESSED_BIT, INLINED_BIT, PAYLOAD_MASK, token_names, ty,
};
use super::usda;
use crate::binary::malformed;
use crate::error::{GroomError, Result};
use crate::model::Groom;

/// The first 8 bytes of every crate file.
pub const MAGIC: &[u8; 8] = b"PXR-USDC";

/// Whether `bytes` start like a crate file (as opposed to USD text).
pub fn is_crate(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

/// Parse a crate file without validation of values (the read pipeline validates).
pub(crate) fn decode(bytes: &[u8]) -> Result<(Groom, Vec<String>)> {
    let checked = check(bytes)?;
    let read = catch_unwind(AssertUnwindSafe(|| -> Result<(Groom, Vec<String>)> {
        let data = openusd::usdc::CrateData::open(Cursor::new(bytes), true)
            .map_err(|e| malformed(format!("USD crate file: {e:#}")))?;
        let guarded = Guarded {
            inner: &data,
            unchecked: &checked.unchecked_fields,
            error: RefCell::new(None),
        };
        let groom = usda::decode_data(&guarded);
        if let Some(message) = guarded.error.into_inner() {
            return Err(malformed(format!("USD crate file: {message}")));
        }
        groom
    }));
    match read {
        Ok(r) => r,
        Err(_) => Err(malformed(
            "the USD crate reader failed on this file (openusd panicked); the file is malformed \
             or uses a part of the crate format openusd 0.6.0 does not support",
        )),
    }
}

/// Encode an already validated groom as a crate file.
pub(crate) fn encode(groom: &Groom, names: &usda::UsdNames) -> Result<Vec<u8>> {
    let data = usda::encode_data(groom, names, None)?;
    let mut out = Cursor::new(Vec::new());
    openusd::usdc::CrateWriter::write(&data, &mut out)
        .map_err(|e| GroomError::invalid(None, None, format!("USD crate writer failed: {e:#}")))?;
    retype_children(&out.into_inner())
}

/// Encode a groom as a crate file with time-sampled `points` (validates first), the layer
/// [`usda::write_string_animated`] writes, in binary.
pub fn write_bytes_animated(groom: &Groom, animation: &usda::Animation<'_>) -> Result<Vec<u8>> {
    usda::check_animation(groom, animation)?;
    let data = usda::encode_data(groom, &usda::UsdNames::default(), Some(animation))?;
    let mut out = Cursor::new(Vec::new());
    openusd::usdc::CrateWriter::write(&data, &mut out)
        .map_err(|e| GroomError::invalid(None, None, format!("USD crate writer failed: {e:#}")))?;
    retype_children(&out.into_inner())
}

/// The fields that hold a spec's children: USD requires them to be `TfTokenVector` values.
const CHILDREN_FIELDS: [&str; 4] = [
    "primChildren",
    "properties",
    "variantChildren",
    "variantSetChildren",
];

/// `openusd` 0.6.0's writer stores `primChildren` and `properties` (property children) as
/// token arrays (`token[]`, crate type Token with the array bit), and Pixar's USD refuses such a
/// file ("Invalid children found in primChildren field"): it requires a token vector (crate
/// type TokenVector). Both are stored alike (a u64 count, then u32 token indices), so only the
/// fields' value reps change: this rewrites the FIELDS section with the corrected reps,
/// shifts the sections after it and rewrites the table of contents. Value data (written before
/// every section) does not move.
fn retype_children(bytes: &[u8]) -> Result<Vec<u8>> {
    let internal = |m: &str| GroomError::invalid(None, None, format!("USD crate writer: {m}"));
    let wrong = |e: GroomError| internal(&e.to_string());
    let mut h = Bytes::at(bytes, 16, "header").map_err(wrong)?;
    let toc = h.u64("toc").map_err(wrong)?;
    let mut tb = Bytes::at(bytes, toc, "toc").map_err(wrong)?;
    let count = tb.count(32, "sections").map_err(wrong)?;
    let mut sections = Vec::new();
    for _ in 0..count {
        let name = tb.take(16, "section").map_err(wrong)?.to_vec();
        let start = tb.u64("start").map_err(wrong)?;
        let size = tb.u64("size").map_err(wrong)?;
        sections.push((name, start, size));
    }
    let named = |name: &str| {
        sections
            .iter()
            .find(|(n, _, _)| n.split(|&c| c == 0).next() == Some(name.as_bytes()))
            .map(|&(_, start, size)| (start, size))
    };
    let (fields_start, fields_size) = named("FIELDS").ok_or_else(|| internal("no FIELDS"))?;
    let names = token_names(bytes, &sections_of(&sections)).map_err(wrong)?;
    let mut b = Bytes::at(bytes, fields_start, "FIELDS").map_err(wrong)?;
    let field_count = b.u64("count").map_err(wrong)? as usize;
    let names_from = b.pos;
    let tokens = b
        .encoded_ints(field_count, false, "field names")
        .map_err(wrong)?;
    let names_block = bytes[names_from..b.pos].to_vec();
    let mut reps = b
        .lz4_block(field_count * 8, "field values")
        .map_err(wrong)?;
    let fields_end = fields_start + fields_size;
    if b.pos as u64 != fields_end {
        return Err(internal("unexpected FIELDS layout"));
    }
    let token_array = (u64::from(ty::TOKEN) << 48) | ARRAY_BIT;
    let type_bits = ARRAY_BIT | INLINED_BIT | COMPRESSED_BIT | (0xFF << 48);
    for (i, rep) in reps.chunks_exact_mut(8).enumerate() {
        let mut v = u64::from_le_bytes(rep.try_into().expect("8 bytes"));
        let name = tokens
            .get(i)
            .and_then(|&t| names.get(t as u32 as usize))
            .map(String::as_str);
        if name.is_some_and(|n| CHILDREN_FIELDS.contains(&n)) && v & type_bits == token_array {
            if v & PAYLOAD_MASK >= fields_start {
                return Err(internal("value data after the FIELDS section"));
            }
            v = (v & PAYLOAD_MASK) | (u64::from(ty::TOKEN_VECTOR) << 48);
            rep.copy_from_slice(&v.to_le_bytes());
        }
    }
    let mut block = vec![0u8];
    block.extend(lz4_flex::block::compress(&reps));
    let mut section = (field_count as u64).to_le_bytes().to_vec();
    section.extend_from_slice(&names_block);
    section.extend_from_slice(&(block.len() as u64).to_le_bytes());
    section.extend_from_slice(&block);
    let delta = section.len() as i64 - fields_size as i64;
    let shift = |at: u64| {
        if at >= fields_end {
            (at as i64 + delta) as u64
        } else {
            at
        }
    };
    let mut out = bytes[..fields_start as usize].to_vec();
    out.extend_from_slice(&section);
    out.extend_from_slice(&bytes[fields_end as usize..toc as usize]);
    let new_toc = out.len() as u64;
    out.extend_from_slice(&(count as u64).to_le_bytes());
    for (name, start, size) in &sections {
        out.extend_from_slice(name);
        out.extend_from_slice(&shift(*start).to_le_bytes());
        let size = if *start == fields_start {
            section.len() as u64
        } else {
            *size
        };
        out.extend_from_slice(&size.to_le_bytes());
    }
    out.extend_from_slice(&bytes[tb.pos..]);
    out[16..24].copy_from_slice(&new_toc.to_le_bytes());
    Ok(out)
}

fn sections_of(sections: &[(Vec<u8>, u64, u64)]) -> Vec<(String, u64)> {
    sections
        .iter()
        .map(|(n, start, _)| {
            let end = n.iter().position(|&c| c == 0).unwrap_or(n.len());
            (String::from_utf8_lossy(&n[..end]).into_owned(), *start)
        })
        .collect()
}

/// Forwards to the crate data, refusing the fields whose values the guard did not check and
/// keeping the first read error (the layer reader treats an unreadable field as absent, which
/// for a crate file would hide a broken file).
struct Guarded<'a> {
    inner: &'a dyn AbstractData,
    unchecked: &'a BTreeSet<String>,
    error: RefCell<Option<String>>,
}

impl Guarded<'_> {
    fn keep(&self, message: String) {
        let mut e = self.error.borrow_mut();
        if e.is_none() {
            *e = Some(message);
        }
    }
}

impl AbstractData for Guarded<'_> {
    fn has_spec(&self, path: &sdf::Path) -> bool {
        self.inner.has_spec(path)
    }

    fn has_field(&self, path: &sdf::Path, field: &str) -> bool {
        self.inner.has_field(path, field)
    }

    fn spec_type(&self, path: &sdf::Path) -> Option<SpecType> {
        self.inner.spec_type(path)
    }

    fn try_field(
        &self,
        path: &sdf::Path,
        field: &str,
    ) -> std::result::Result<Option<Cow<'_, Value>>, DataError> {
        if self.unchecked.contains(field) && self.inner.has_field(path, field) {
            self.keep(format!(
                "field '{field}' of {path} has a value type this reader does not check"
            ));
            return Ok(None);
        }
        match self.inner.try_field(path, field) {
            Ok(v) => Ok(v),
            Err(e) => {
                self.keep(format!("field '{field}' of {path} cannot be read: {e}"));
                Ok(None)
            }
        }
    }

    fn list_fields(&self, path: &sdf::Path) -> Option<Vec<String>> {
        self.inner.list_fields(path)
    }

    fn spec_paths(&self) -> Vec<sdf::Path> {
        self.inner.spec_paths()
    }

    // The guarded view is read-only: the reader never writes through it.
    fn create_spec(&mut self, _path: sdf::Path, _ty: SpecType) {}

    fn erase_spec(&mut self, _path: &sdf::Path) {}

    fn set_field(&mut self, _path: &sdf::Path, _field: &str, _value: Value) {}

    fn erase_field(&mut self, _path: &sdf::Path, _field: &str) {}
}

pub use super::crate_guard::{CrateCheck, MAX_VALUE_DEPTH, check};

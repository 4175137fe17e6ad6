//! USDZ packages (`.usdz`): a zip archive, uncompressed and 64-byte aligned, whose first file
//! is the root USD layer.
//!
//! # Reading
//! The archive's directory is read with the `zip` crate; the first entry whose name ends in
//! `.usdc`, `.usda` or `.usd` is the root layer (the USDZ rule: the first file is a USD layer;
//! other files — textures, other layers — are ignored, since the groom is read from the one
//! layer without composition, as for [`crate::usda`]). The entry must be stored uncompressed
//! (the USDZ specification requires it; a compressed entry is refused instead of inflated, so a
//! small archive cannot expand without bound), at most [`MAX_LAYER_BYTES`] long, and is read
//! through the same guarded readers as a loose `.usdc` ([`crate::usdc`]) or `.usda` file. A
//! nested `.usdz` is refused.
//!
//! # Writing
//! One entry, `groom.usdc`: the crate file [`crate::usdc`] writes, stored and aligned by
//! `openusd`'s `usdz::ArchiveWriter`. The package is written atomically like every output.

use std::io::{Cursor, Read};

use crate::binary::malformed;
use crate::error::{GroomError, Result};
use crate::model::Groom;
use crate::{usda, usdc};

/// The largest root layer a package may hold (4 GiB).
pub const MAX_LAYER_BYTES: u64 = 4 << 30;

/// The name of the root layer this writer puts in a package.
pub const LAYER_NAME: &str = "groom.usdc";

/// Parse a `.usdz` package without validation of values (the read pipeline validates).
pub(crate) fn decode(bytes: &[u8]) -> Result<(Groom, Vec<String>)> {
    let layer = root_layer(bytes)?;
    let (name, data) = layer;
    let lower = name.to_ascii_lowercase();
    let in_layer = |e: GroomError| match e {
        GroomError::Malformed { path, message } => GroomError::Malformed {
            path,
            message: format!("layer {name} of the package: {message}"),
        },
        other => other,
    };
    if lower.ends_with(".usdc") || (lower.ends_with(".usd") && usdc::is_crate(&data)) {
        usdc::decode(&data).map_err(in_layer)
    } else {
        let text = std::str::from_utf8(&data).map_err(|e| {
            malformed(format!(
                "layer {name} of the package is neither a crate file nor UTF-8 USD text (byte \
                 offset {})",
                e.valid_up_to()
            ))
        })?;
        usda::decode(text).map_err(in_layer)
    }
}

/// The root layer of a package: its name and bytes.
fn root_layer(bytes: &[u8]) -> Result<(String, Vec<u8>)> {
    let mut archive = zip::ZipArchive::new(Cursor::new(bytes))
        .map_err(|e| malformed(format!("not a USDZ package (zip archive): {e}")))?;
    let mut found = None;
    for i in 0..archive.len() {
        let Some(name) = archive.name_for_index(i) else {
            continue;
        };
        let lower = name.to_ascii_lowercase();
        if lower.ends_with(".usdz") {
            return Err(malformed(format!(
                "the package holds a nested package {name}, which is not supported"
            )));
        }
        if lower.ends_with(".usdc") || lower.ends_with(".usda") || lower.ends_with(".usd") {
            found = Some(i);
            break;
        }
    }
    let index = found.ok_or_else(|| malformed("the package holds no USD layer"))?;
    let mut entry = archive
        .by_index_raw(index)
        .map_err(|e| malformed(format!("the package's root layer cannot be read: {e}")))?;
    let name = entry.name().to_string();
    if entry.encrypted() {
        return Err(malformed(format!(
            "layer {name} of the package is encrypted; USDZ entries are plain"
        )));
    }
    if entry.compression() != zip::CompressionMethod::Stored {
        return Err(malformed(format!(
            "layer {name} of the package is compressed ({}); USDZ requires stored (uncompressed) \
             entries",
            entry.compression()
        )));
    }
    let size = entry.size();
    if size > MAX_LAYER_BYTES || size > bytes.len() as u64 {
        return Err(malformed(format!(
            "layer {name} of the package claims {size} bytes, more than the package holds"
        )));
    }
    let mut data = Vec::with_capacity(size as usize);
    (&mut entry)
        .take(size)
        .read_to_end(&mut data)
        .map_err(|e| malformed(format!("layer {name} of the package cannot be read: {e}")))?;
    if data.len() as u64 != size {
        return Err(malformed(format!(
            "layer {name} of the package is truncated ({} of {size} bytes)",
            data.len()
        )));
    }
    let (stored, found) = (entry.crc32(), crc32fast::hash(&data));
    if stored != found {
        return Err(malformed(format!(
            "layer {name} of the package is damaged: its CRC-32 is {found:08x}, the package \
             says {stored:08x}"
        )));
    }
    Ok((name, data))
}

/// Encode an already validated groom as a package holding one crate layer.
pub(crate) fn encode(groom: &Groom, names: &usda::UsdNames) -> Result<Vec<u8>> {
    let layer = usdc::encode(groom, names)?;
    let fail = |e: String| GroomError::invalid(None, None, format!("USDZ writer: {e}"));
    let mut writer = openusd::usdz::ArchiveWriter::new(Cursor::new(Vec::new()));
    writer
        .add_layer(LAYER_NAME, &layer)
        .map_err(|e| fail(format!("{e:#}")))?;
    let out = writer.finish().map_err(|e| fail(format!("{e:#}")))?;
    Ok(out.into_inner())
}

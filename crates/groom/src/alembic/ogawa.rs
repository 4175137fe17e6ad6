//! The Ogawa container: groups of children that are groups or data, addressed by file offset.
//!
//! Layout relied on (alembic wiki "Ogawa-Specification"; `lib/Alembic/Ogawa/IStreams.cpp`,
//! `IGroup.cpp`, `IData.cpp`), all integers little-endian:
//! - header, 16 bytes: the magic `Ogawa`, a frozen byte (`0xff` once the writer closed the
//!   file; `0` while it was still writing: such a file is incomplete and refused), a big-endian
//!   u16 version (1), then the u64 offset of the root group;
//! - group: u64 child count `n`, then `n` u64 child words. A word with the top bit set is a
//!   data child at the offset in the other 63 bits (offset 0: empty data); otherwise a group
//!   child at that offset (offset 0: the empty group);
//! - data: u64 size, then that many bytes.
//!
//! Every offset and size is checked against the file; a group's children must fit in the file
//! (so a count cannot ask for more memory than the file holds), and the reader above walks the
//! groups as a tree with a depth limit and a budget of group reads proportional to the file
//! size, so group offsets that loop back cannot make it hang.

use std::cell::Cell;

use crate::binary::malformed;
use crate::error::{GroomError, Result};

/// The top bit of a child word: the child is data.
const DATA_BIT: u64 = 1 << 63;

/// An Ogawa file in memory.
pub(crate) struct Archive<'a> {
    bytes: &'a [u8],
    /// Group reads left (see the module documentation).
    budget: Cell<usize>,
}

/// A child of a group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Child {
    /// A group at this offset (0: the empty group).
    Group(u64),
    /// Data at this offset (0: empty data).
    Data(u64),
}

/// A group: its children.
#[derive(Debug, Clone)]
pub(crate) struct Group {
    /// The group's offset (for messages).
    pub offset: u64,
    /// The children in order.
    pub children: Vec<Child>,
}

fn bad(message: impl std::fmt::Display) -> GroomError {
    malformed(format!("Alembic (Ogawa): {message}"))
}

impl<'a> Archive<'a> {
    /// Check the header; the root group's offset is [`Archive::root`].
    pub fn open(bytes: &'a [u8]) -> Result<(Self, u64)> {
        if bytes.len() < 16 {
            return Err(bad(format!(
                "{} bytes: shorter than the 16-byte header",
                bytes.len()
            )));
        }
        if &bytes[..5] != b"Ogawa" {
            return Err(bad(
                "no Ogawa header (an HDF5 Alembic file, from before Alembic 1.5, is not \
                 supported: re-save it as Ogawa with abcconvert -toOgawa)",
            ));
        }
        if bytes[5] != 0xff {
            return Err(bad(
                "the file is not frozen: its writer did not finish it (incomplete file)",
            ));
        }
        let version = u16::from_be_bytes([bytes[6], bytes[7]]);
        if version != 1 {
            return Err(bad(format!("Ogawa version {version} is not supported (1)")));
        }
        let root = u64_at(bytes, 8);
        let archive = Archive {
            bytes,
            budget: Cell::new(bytes.len() / 8 + 64),
        };
        Ok((archive, root))
    }

    /// Read the group at `offset`, counting it against the read budget.
    pub fn group(&self, offset: u64) -> Result<Group> {
        let left = self.budget.get();
        if left == 0 {
            return Err(bad(
                "the groups refer to each other more often than a file of this size can \
                 (looping group offsets)",
            ));
        }
        self.budget.set(left - 1);
        if offset == 0 {
            return Ok(Group {
                offset,
                children: Vec::new(),
            });
        }
        let at = self.position(offset, 8, "a group")?;
        let count = u64_at(self.bytes, at);
        let room = (self.bytes.len() - at - 8) / 8;
        if count > room as u64 {
            return Err(bad(format!(
                "the group at offset {offset} claims {count} children; the file has room for \
                 {room}"
            )));
        }
        let children = (0..count as usize)
            .map(|i| {
                let word = u64_at(self.bytes, at + 8 + 8 * i);
                if word & DATA_BIT != 0 {
                    Child::Data(word & !DATA_BIT)
                } else {
                    Child::Group(word)
                }
            })
            .collect();
        Ok(Group { offset, children })
    }

    /// The bytes of the data at `offset` (empty for offset 0).
    pub fn data(&self, offset: u64) -> Result<&'a [u8]> {
        if offset == 0 {
            return Ok(&[]);
        }
        let at = self.position(offset, 8, "a data block")?;
        let size = u64_at(self.bytes, at);
        let room = (self.bytes.len() - at - 8) as u64;
        if size > room {
            return Err(bad(format!(
                "the data at offset {offset} claims {size} bytes; the file has {room} after it"
            )));
        }
        Ok(&self.bytes[at + 8..at + 8 + size as usize])
    }

    /// Check that `len` bytes at `offset` are inside the file.
    fn position(&self, offset: u64, len: usize, what: &str) -> Result<usize> {
        usize::try_from(offset)
            .ok()
            .filter(|&o| o.checked_add(len).is_some_and(|e| e <= self.bytes.len()))
            .ok_or_else(|| {
                bad(format!(
                    "{what} at offset {offset} is past the end of the file"
                ))
            })
    }
}

impl Group {
    /// Child `i`, which must exist and be a group.
    pub fn group_child(&self, i: usize, what: &str) -> Result<u64> {
        match self.children.get(i) {
            Some(Child::Group(o)) => Ok(*o),
            Some(Child::Data(_)) => Err(bad(format!(
                "{what}: child {i} of the group at offset {} is data, not a group",
                self.offset
            ))),
            None => Err(bad(format!(
                "{what}: the group at offset {} has no child {i}",
                self.offset
            ))),
        }
    }

    /// Child `i`, which must exist and be data.
    pub fn data_child(&self, i: usize, what: &str) -> Result<u64> {
        match self.children.get(i) {
            Some(Child::Data(o)) => Ok(*o),
            Some(Child::Group(_)) => Err(bad(format!(
                "{what}: child {i} of the group at offset {} is a group, not data",
                self.offset
            ))),
            None => Err(bad(format!(
                "{what}: the group at offset {} has no child {i}",
                self.offset
            ))),
        }
    }
}

/// The little-endian u64 at `at` (in range: checked by the caller).
fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(a)
}

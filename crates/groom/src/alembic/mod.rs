//! Alembic (placeholder while building).
use crate::error::Result;
use crate::model::Groom;
pub(crate) fn decode(_bytes: &[u8]) -> Result<Groom> {
    Err(crate::binary::malformed("alembic: not yet"))
}

//! Fuzz the Alembic (.abc, Ogawa) reader through `preload_groom::read_bytes`: every input is a valid
//! groom or an error (no panic, abort, hang or disproportionate allocation).
#![no_main]

use libfuzzer_sys::fuzz_target;
use preload_fuzz::check_groom;
use preload_groom::Format;

fuzz_target!(|data: &[u8]| {
    check_groom(Format::Abc, data);
});

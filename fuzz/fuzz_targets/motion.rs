//! Fuzz target `motion`: see `preload_fuzz::check_motion`. Every input is parsed or an error (no
//! panic, abort, hang or disproportionate allocation).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    preload_fuzz::check_motion(data);
});

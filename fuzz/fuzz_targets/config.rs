//! Fuzz target `config`: see `preload_fuzz::check_config`. Every input is parsed or an error (no
//! panic, abort, hang or disproportionate allocation).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    preload_fuzz::check_config(data);
});

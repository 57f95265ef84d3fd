//! Fuzz target `rules`: see `tdfalcon_fuzz_support::rules`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_fuzz_support::rules(data));

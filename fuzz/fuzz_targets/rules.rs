//! Fuzz target `rules`: see `tdfalcon_cli::fuzz_targets::rules`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_cli::fuzz_targets::rules(data));

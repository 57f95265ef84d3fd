//! Fuzz target `config`: see `tdfalcon_cli::fuzz_targets::config`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_cli::fuzz_targets::config(data));

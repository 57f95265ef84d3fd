//! Fuzz target `config`: see `tdfalcon_fuzz_support::config`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_fuzz_support::config(data));

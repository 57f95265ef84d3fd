//! Fuzz target `agent_json`: see `tdfalcon_fuzz_support::agent_file`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_fuzz_support::agent_file(data));

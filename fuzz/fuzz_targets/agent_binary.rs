//! Fuzz target `agent_binary`: see `tdfalcon_fuzz_support::agent_binary`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_fuzz_support::agent_binary(data));

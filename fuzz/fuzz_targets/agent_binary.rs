//! Fuzz target `agent_binary`: see `tdfalcon_cli::fuzz_targets::agent_binary`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_cli::fuzz_targets::agent_binary(data));

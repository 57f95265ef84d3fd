//! Fuzz target `agent_json`: see `tdfalcon_cli::fuzz_targets::agent_file`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tdfalcon_cli::fuzz_targets::agent_file(data));

//! Fuzz target `config_sim`: the property lives in [`stopgo_fuzz::config_sim`], where the
//! regression tests (`tests/fuzz_regressions.rs`) replay it too.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| stopgo_fuzz::config_sim(data));

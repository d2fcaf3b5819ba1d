//! Fuzz target `scenario_show`: the property lives in [`stopgo_fuzz::scenario_show`], where the
//! regression tests (`tests/fuzz_regressions.rs`) replay it too.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| stopgo_fuzz::scenario_show(data));

//! Fuzz target `state_decode`: the property lives in [`stopgo_fuzz::state_decode`], where the
//! regression tests (`tests/fuzz_regressions.rs`) replay it too.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| stopgo_fuzz::state_decode(data));

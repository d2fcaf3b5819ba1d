//! Fuzz target `fmu_deserialize`: the property lives in [`stopgo_fuzz::fmu_deserialize`], where the
//! regression tests (`tests/fuzz_regressions.rs`) replay it too.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| stopgo_fuzz::fmu_deserialize(data));

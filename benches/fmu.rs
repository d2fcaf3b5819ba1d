//! The cost of the FMU boundary: one `fmi2DoStep` of one tau against the
//! kernel's own `Sim::step`, for the 6 km ring of 200 HVs (experiment 6).
//!
//! `fmi2DoStep` is called through its `extern "C"` entry point on a component
//! made by `fmi2Instantiate`, so everything the importer pays for is measured
//! (NULL and state checks, catch_unwind, the time and step-size checks, the
//! logging decision) except the one indirect call of a dynamically loaded
//! library. After the criterion groups, an interleaved A/B timing prints the
//! ratio: `cargo bench --bench fmu`.

use criterion::{BenchmarkId, Criterion};
use fmi_sys::fmi2::{
    fmi2CallbackFunctions, fmi2Component, fmi2Status_fmi2OK, fmi2Type_fmi2CoSimulation,
};
use std::ffi::CString;
use std::hint::black_box;
use std::time::Instant;
use stopgo_fmu::ffi;
use stopgo_fmu::variables::Param;
use stopgo_kernel::{Config, Sim};

const VEHICLES: usize = 200;
const RING: f64 = 6000.0;
const TAU: f64 = 1.5;
const SEED: u64 = 1;

fn kernel() -> Sim<{ stopgo_fmu::CAPACITY }> {
    Sim::new(&Config::ring(RING, VEHICLES), SEED, 0).expect("valid configuration")
}

/// An initialized FMU instance of the same configuration and its step count.
struct Fmu {
    component: fmi2Component,
    steps: u64,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn new() -> Self {
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        });
        let name = CString::new("bench").unwrap();
        let guid = CString::new(stopgo_fmu::guid()).unwrap();
        // SAFETY: valid NUL-terminated strings and a callbacks struct that
        // outlives the instance (kept in `_callbacks`).
        let component = unsafe {
            ffi::fmi2Instantiate(
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*callbacks,
                0,
                0,
            )
        };
        assert!(!component.is_null(), "fmi2Instantiate failed");
        let ints = [(Param::Road, 1), (Param::Vehicles, VEHICLES as i32)];
        // SAFETY: a live component and one-element arrays.
        unsafe {
            for (p, v) in ints {
                let vr = p.index() as u32;
                assert_eq!(
                    ffi::fmi2SetInteger(component, &vr, 1, &v),
                    fmi2Status_fmi2OK
                );
            }
            let vr = Param::RingLength.index() as u32;
            assert_eq!(
                ffi::fmi2SetReal(component, &vr, 1, &RING),
                fmi2Status_fmi2OK
            );
            assert_eq!(
                ffi::fmi2SetupExperiment(component, 0, 0.0, 0.0, 0, 0.0),
                fmi2Status_fmi2OK
            );
            assert_eq!(
                ffi::fmi2EnterInitializationMode(component),
                fmi2Status_fmi2OK
            );
            assert_eq!(
                ffi::fmi2ExitInitializationMode(component),
                fmi2Status_fmi2OK
            );
        }
        Self {
            component,
            steps: 0,
            _callbacks: callbacks,
        }
    }

    fn do_step(&mut self) {
        let t = self.steps as f64 * TAU;
        // SAFETY: a live, initialized component used by this thread only.
        let status = unsafe { ffi::fmi2DoStep(self.component, t, TAU, 1) };
        assert_eq!(status, fmi2Status_fmi2OK);
        self.steps += 1;
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the component is live and freed exactly once.
        unsafe { ffi::fmi2FreeInstance(self.component) };
    }
}

fn criterion_groups(c: &mut Criterion) {
    let mut group = c.benchmark_group("one step of tau, 6 km ring, 200 HV");
    let mut sim = kernel();
    group.bench_function(BenchmarkId::new("kernel", "Sim::step"), |b| {
        b.iter(|| {
            sim.step();
            black_box(sim.speeds()[0]);
        })
    });
    let mut fmu = Fmu::new();
    group.bench_function(BenchmarkId::new("fmu", "fmi2DoStep"), |b| {
        b.iter(|| {
            fmu.do_step();
        })
    });
    group.finish();
}

/// Interleaved rounds of `STEPS` steps each, so that both sides see the
/// same machine load and comparable traffic states; medians of the rounds.
fn ratio() {
    const ROUNDS: usize = 31;
    const STEPS: u32 = 2000;
    let mut sim = kernel();
    let mut fmu = Fmu::new();
    let (mut kernel_ns, mut fmu_ns) = (Vec::new(), Vec::new());
    for _ in 0..ROUNDS {
        let start = Instant::now();
        for _ in 0..STEPS {
            sim.step();
        }
        black_box(sim.speeds()[0]);
        kernel_ns.push(start.elapsed().as_nanos() as f64 / f64::from(STEPS));
        let start = Instant::now();
        for _ in 0..STEPS {
            fmu.do_step();
        }
        fmu_ns.push(start.elapsed().as_nanos() as f64 / f64::from(STEPS));
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (k, f) = (median(&mut kernel_ns), median(&mut fmu_ns));
    println!(
        "fmu: interleaved medians over {ROUNDS} rounds of {STEPS} steps: Sim::step {k:.0} ns, \
         fmi2DoStep {f:.0} ns, ratio {:.3} (overhead {:+.1} %)",
        f / k,
        (f / k - 1.0) * 100.0
    );
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    criterion_groups(&mut c);
    c.final_summary();
    ratio();
}

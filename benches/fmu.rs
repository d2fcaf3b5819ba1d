//! The cost of the FMU boundary: one `fmi2DoStep` and one `fmi3DoStep` of one
//! tau against the kernel's own `Sim::step`, for the 6 km ring of 200 HVs
//! (experiment 6).
//!
//! Each is called through its `extern "C"` entry point on an instance made by
//! `fmi2Instantiate` or `fmi3InstantiateCoSimulation`, so everything the
//! importer pays for is measured (NULL and state checks, catch_unwind, the
//! time and step-size checks, the logging decision, FMI 3's out-arguments)
//! except the one indirect call of a dynamically loaded library. After the
//! criterion groups, an interleaved timing of the three prints the ratios:
//! `cargo bench --bench fmu`.

use criterion::{BenchmarkId, Criterion};
use fmi_sys::fmi2::{
    fmi2CallbackFunctions, fmi2Component, fmi2Status_fmi2OK, fmi2Type_fmi2CoSimulation,
};
use std::ffi::CString;
use std::hint::black_box;
use std::time::Instant;
use stopgo_fmu::variables::Param;
use stopgo_fmu::{ffi, ffi3};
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

/// The same configuration through the FMI 3 interface.
struct Fmu3 {
    instance: fmi_sys::fmi3::fmi3Instance,
    steps: u64,
}

impl Fmu3 {
    fn new() -> Self {
        let name = CString::new("bench3").unwrap();
        let token = CString::new(stopgo_fmu::instantiation_token()).unwrap();
        // SAFETY: valid NUL-terminated strings, no intermediate variables,
        // no callbacks.
        let instance = unsafe {
            ffi3::fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                None,
                None,
            )
        };
        assert!(!instance.is_null(), "fmi3InstantiateCoSimulation failed");
        let ok = fmi_sys::fmi3::fmi3Status_fmi3OK;
        let (road, vehicles, ring) = (
            Param::Road.index() as u32,
            Param::Vehicles.index() as u32,
            Param::RingLength.index() as u32,
        );
        // SAFETY: a live instance and one-element arrays.
        unsafe {
            assert_eq!(ffi3::fmi3SetInt32(instance, &road, 1, &1, 1), ok);
            let n = VEHICLES as u64;
            assert_eq!(ffi3::fmi3SetUInt64(instance, &vehicles, 1, &n, 1), ok);
            assert_eq!(ffi3::fmi3SetFloat64(instance, &ring, 1, &RING, 1), ok);
            assert_eq!(
                ffi3::fmi3EnterInitializationMode(instance, false, 0.0, 0.0, false, 0.0),
                ok
            );
            assert_eq!(ffi3::fmi3ExitInitializationMode(instance), ok);
        }
        Self { instance, steps: 0 }
    }

    fn do_step(&mut self) {
        let t = self.steps as f64 * TAU;
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: a live, initialized instance used by this thread only;
        // four writable out-arguments.
        let status = unsafe {
            ffi3::fmi3DoStep(
                self.instance,
                t,
                TAU,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        assert_eq!(status, fmi_sys::fmi3::fmi3Status_fmi3OK);
        self.steps += 1;
    }
}

impl Drop for Fmu3 {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed exactly once.
        unsafe { ffi3::fmi3FreeInstance(self.instance) };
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
    let mut fmu3 = Fmu3::new();
    group.bench_function(BenchmarkId::new("fmu", "fmi3DoStep"), |b| {
        b.iter(|| {
            fmu3.do_step();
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
    let mut fmu3 = Fmu3::new();
    let (mut kernel_ns, mut fmu_ns, mut fmu3_ns) = (Vec::new(), Vec::new(), Vec::new());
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
        let start = Instant::now();
        for _ in 0..STEPS {
            fmu3.do_step();
        }
        fmu3_ns.push(start.elapsed().as_nanos() as f64 / f64::from(STEPS));
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (k, f, f3) = (
        median(&mut kernel_ns),
        median(&mut fmu_ns),
        median(&mut fmu3_ns),
    );
    println!(
        "fmu: interleaved medians over {ROUNDS} rounds of {STEPS} steps: Sim::step {k:.0} ns, \
         fmi2DoStep {f:.0} ns, ratio {:.3} (overhead {:+.1} %), fmi3DoStep {f3:.0} ns, ratio \
         {:.3} (overhead {:+.1} %)",
        f / k,
        (f / k - 1.0) * 100.0,
        f3 / k,
        (f3 / k - 1.0) * 100.0
    );
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    criterion_groups(&mut c);
    c.final_summary();
    ratio();
}

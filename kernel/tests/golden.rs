//! Bit-exact golden outputs: the random stream, the normal sampler, and a
//! fixed-seed trajectory of every kind on both roads under every guard mode
//! (exact, conservative, off), each compared through `f64::to_bits` with a
//! file under `kernel/tests/golden/`. The same files must hold in debug and
//! release builds and on every platform.
//!
//! This test lives in the kernel crate and uses only the kernel's own
//! dependencies, so it builds for any target the kernel builds for
//! (`cargo test -p stopgo-kernel --test golden --target wasm32-wasip1`, or
//! aarch64 and s390x under qemu-user). The expected files are compiled in
//! (`include_str!`), so the test reads no file at run time.
//!
//! Regenerate (only when the model is meant to change, with the reason in
//! the commit message), then review `git diff kernel/tests/golden`:
//!
//! ```text
//! STOPGO_BLESS=1 cargo test -p stopgo-kernel --test golden
//! ```
//!
//! A bless run rewrites the files and then fails, so that it can never pass
//! for a test run; run the tests again without `STOPGO_BLESS` to check.

use rand_core::Rng;
use std::fmt::Write as _;
use stopgo_kernel::noise::{Stream, standard_normal, stream_rng};
use stopgo_kernel::{Config, GuardMode, Placement, Sigma, Sim, VehicleKind};

const STEPS: u64 = 300;

/// FNV-1a over 64-bit words: a portable digest of a trajectory's bits.
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, word: u64) {
        for byte in word.to_le_bytes() {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64s(&mut self, values: &[f64]) {
        for v in values {
            self.word(v.to_bits());
        }
    }
}

/// The committed golden files, compiled in.
const GOLDEN: [(&str, &str); 2] = [
    ("streams.txt", include_str!("golden/streams.txt")),
    ("trajectories.txt", include_str!("golden/trajectories.txt")),
];

/// Compares `actual` with the committed file; when blessing, rewrites the
/// file and fails.
fn check(name: &str, actual: &str) {
    if std::env::var_os("STOPGO_BLESS").is_some() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/golden")
            .join(name);
        std::fs::write(&path, actual).unwrap();
        panic!(
            "STOPGO_BLESS is set: rewrote {}; review the diff, then run the test again without \
             STOPGO_BLESS (a bless run never passes)",
            path.display()
        );
    }
    let Some(&(_, expected)) = GOLDEN.iter().find(|(file, _)| *file == name) else {
        panic!("{name} is not a golden file of this test");
    };
    let mut mismatches = 0;
    for (line, (e, a)) in expected.lines().zip(actual.lines()).enumerate() {
        if e != a {
            mismatches += 1;
            eprintln!("{name}:{}:\n  expected {e}\n  actual   {a}", line + 1);
        }
    }
    assert_eq!(
        expected.lines().count(),
        actual.lines().count(),
        "{name}: line count"
    );
    assert_eq!(mismatches, 0, "{name}: {mismatches} lines differ");
}

fn hex(v: f64) -> String {
    format!("{:016x}", v.to_bits())
}

#[test]
fn xoshiro_stream_and_normals() {
    let mut out = String::new();
    for (stream, name) in [(Stream::Noise, "noise"), (Stream::Placement, "placement")] {
        let mut rng = stream_rng(42, 7, stream);
        for _ in 0..4 {
            writeln!(out, "{name} seed=42 run=7 u64={:016x}", rng.next_u64()).unwrap();
        }
    }
    let mut rng = stream_rng(42, 0, Stream::Noise);
    for i in 0..64 {
        let x = standard_normal(&mut rng);
        writeln!(
            out,
            "normal seed=42 run=0 i={i} bits={} value={x:e}",
            hex(x)
        )
        .unwrap();
    }
    check("streams.txt", &out);
}

fn trajectory_line(road: &str, kind: VehicleKind, guard: GuardMode) -> String {
    let mut config = match road {
        // A dense ring (12 m spacing, near jam) makes the guard and, with it
        // off, overlaps happen; the open road is the paper's platoon.
        "ring" => Config::ring(360.0, 30),
        _ => Config::open_road(30),
    };
    config.fleet.kind = kind;
    config.fleet.mpr = 0.2;
    config.fleet.placement = Placement::Random;
    config.params.guard = guard;
    config.params.sigma = Sigma::constant(0.5);
    config.warmup_steps = 100;
    let mut sim = Sim::<32>::new(&config, 20231024, 3).unwrap();
    let mut digest = Digest::new();
    for _ in 0..STEPS {
        sim.step();
        digest.f64s(sim.positions());
        digest.f64s(sim.speeds());
        digest.word(sim.leader_position().to_bits());
    }
    let m = sim.metrics();
    let last = sim.vehicles() - 1;
    format!(
        "road={road} kind={} guard={} steps={STEPS} digest={:016x} x_last={} v_last={} \
         std_last={} min_spacing={} guard_activations={} guard_fallbacks={} overlaps={} \
         stopped={} wave_samples={} wave_speed={}",
        kind.name(),
        guard.name(),
        digest.0,
        hex(sim.positions()[last]),
        hex(sim.speeds()[last]),
        hex(m.speed_std(last)),
        hex(m.min_spacing()),
        m.guard_activations(),
        m.guard_fallbacks(),
        m.overlaps(),
        m.stopped_vehicle_steps(),
        m.wave_samples(),
        m.wave_speed().map_or_else(|| "none".to_string(), hex),
    )
}

#[test]
fn trajectories_of_every_kind() {
    let mut out = String::new();
    for road in ["open", "ring"] {
        for kind in VehicleKind::ALL {
            for guard in GuardMode::ALL {
                writeln!(out, "{}", trajectory_line(road, kind, guard)).unwrap();
            }
        }
    }
    check("trajectories.txt", &out);
}

#[test]
fn replay_is_bitwise_identical() {
    let mut config = Config::ring(2000.0, 80);
    config.fleet.kind = VehicleKind::Mav;
    config.fleet.mpr = 0.1;
    let mut a = Sim::<80>::new(&config, 99, 1).unwrap();
    let mut b = Sim::<80>::new(&config, 99, 1).unwrap();
    for _ in 0..500 {
        a.step();
        b.step();
        for (x, y) in a.speeds().iter().zip(b.speeds()) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
    }
    assert_eq!(a, b);
}

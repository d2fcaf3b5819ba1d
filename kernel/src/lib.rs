//! # stopgo-kernel
//!
//! The model of stopgo: Newell's simplified car-following model with a
//! white-noise perception error (Martínez, IEEE ITSC 2023), on an open road
//! behind an exogenous leader or on a ring, with seven vehicle kinds. It is
//! `no_std`, allocation-free and `#![forbid(unsafe_code)]`; vehicle storage has a fixed
//! capacity set by a const generic ([`Sim<CAP>`](Sim)), and asking for more
//! vehicles than that is an error, never a truncation.
//!
//! Data flows: a [`Config`] (built by the host from a scenario file, or by the
//! FMU from its parameters) is validated by [`Sim::new`], which places the
//! intelligent vehicles and sets the initial state; [`Sim::step`] advances
//! everything by one time gap `tau`; [`Metrics`] accumulate as it goes; the
//! front doors read observables and metrics and turn them into files or FMU
//! outputs.
//!
//! The collision guard ([`GuardMode`], default exact) is resolved inside the
//! step by [`guard`]; the noise intensity is a constant or a `sigma(v)`
//! table ([`Sigma`]); the per-run wave-speed estimate
//! ([`Metrics::wave_speed`]) is defined in [`wave`].
//!
//! ## Determinism
//! A run is fixed by its configuration, a master seed and a run index (see
//! [`noise`] for how those become the noise and placement streams, and for
//! the ziggurat normal sampler). Every operation is IEEE-754 `f64` arithmetic
//! with no fused multiply-add, and all transcendental functions go through
//! `libm`, whose software implementations give the same bits on every target:
//! same seed, same bits, in debug and release, on any platform.
//!
//! ```
//! use stopgo_kernel::{Config, Sim, VehicleKind, Placement};
//!
//! let mut config = Config::ring(2500.0, 100);
//! config.fleet.kind = VehicleKind::Mav;
//! config.fleet.mpr = 0.02;
//! config.fleet.placement = Placement::Random;
//! let mut sim = Sim::<128>::new(&config, 42, 0)?;
//! sim.run(400);
//! assert!(sim.speed_spread() > 0.0);
//! # Ok::<(), stopgo_kernel::ConfigError>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

// The model's bits are defined by IEEE-754 double arithmetic, one rounding
// per operation. x87 floating point (x86 without SSE2, e.g. i586) rounds to
// 80-bit extended precision first and changed 20 of the 28 golden
// trajectories of the time (measured on i586, before the guard modes), so
// such a target is refused rather than silently different.
#[cfg(all(target_arch = "x86", not(target_feature = "sse2")))]
compile_error!(
    "stopgo-kernel supports IEEE double targets only: this x86 target has no SSE2, so f64 \
     arithmetic would run on the x87 unit in extended precision and the same seed would no \
     longer give the same bits. Build for x86_64, or for i686 with SSE2 (the default of \
     i686-unknown-linux-gnu, or RUSTFLAGS=\"-C target-feature=+sse2\")."
);

pub mod config;
pub mod error;
pub mod guard;
mod math;
pub mod metrics;
pub mod noise;
pub mod placement;
pub mod sim;
pub mod state;
pub mod time;
pub mod wave;
mod ziggurat_tables;

#[cfg(test)]
mod model_tests;
#[cfg(test)]
mod tests;

pub use config::{
    Config, Fleet, GroupAggregation, GuardMode, MAX_ANTICIPATION_DEPTH, MAX_EXTENT, MAX_POSITION,
    MAX_SIGMA_POINTS, MAX_SPEED, MAX_STEPS, MAX_TIME_GAP, MIN_TIME_GAP, Params, Placement, Road,
    Sigma, VehicleKind, check_leader_speed,
};
pub use error::{ConfigError, Field, StateError};
pub use metrics::Metrics;
pub use sim::{OVERLAP_TOLERANCE, Sim};
pub use time::{STEP_TOLERANCE, whole_steps};

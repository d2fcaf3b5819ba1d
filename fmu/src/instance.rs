//! One FMU instance, in safe Rust: the FMI 2.0 co-simulation state machine,
//! the get/set dispatch over the variable table, and `fmi2DoStep` as calls of
//! the kernel's own [`Sim::step`](stopgo_kernel::Sim::step).
//!
//! The FFI layer ([`crate::ffi`]) owns one [`Instance`] per `fmi2Component`,
//! checks the allowed-state mask of each function with
//! [`Instance::check_phase`] (as Reference-FMUs' `fmi2Functions.c` does),
//! calls one method here and maps its `Result` to an `fmi2Status`; on an
//! error it calls [`Instance::fail`]. Nothing here is global, so instances
//! are independent.
//!
//! ## Time (docs/model.md §2.3)
//! The kernel's step is `tau` (`time_gap`) and is never sub-stepped: the FMU
//! is a sampled system whose kernel steps fall at the *instants*
//! `startTime + k * tau`. `fmi2DoStep(t, h)`, for any `h > 0`, moves the
//! FMU's time to `t + h` and runs every kernel step whose instant lies in
//! `(t, t + h]`; between instants the outputs hold. The `leader_speed` input
//! is sampled at each instant: a value set at an instant is that instant's,
//! a value set between two instants is taken by the next one.
//!
//! An instant `start + k tau` counts as reached at time `t` when it is at
//! most `slack(t)` after `t`, with
//! `slack(t) = STEP_TOLERANCE * tau + 4 * 2^-52 * (|t| + |startTime|)`: one
//! billionth of a step, relative to `tau`, plus the few ulps that a master's
//! own time arithmetic carries. The same slack is the largest difference
//! accepted between `currentCommunicationPoint` and the FMU's time, and by
//! which a step may pass the stop time.
//!
//! Work is bounded: one `fmi2DoStep` takes at most `max_kernel_steps`
//! kernel steps (a parameter, default 10^7), `time_gap` is at least
//! [`MIN_TIME_GAP`], a run ends at the kernel's [`stopgo_kernel::MAX_STEPS`]
//! (the range over which it guarantees finite, resolved states), and a step
//! that does not advance time in floating point (`t + h == t`) is refused.

use crate::error::{FmuError, echo};
use crate::variables::{
    self, AccessType, Binding, CAPACITY, Causality, Output, Param, PlacementChoice, RoadChoice,
    Value, Variable, VehicleQuantity, decode_choice,
};
use stopgo_kernel::{
    Config, Field, Fleet, GuardMode, MAX_SIGMA_POINTS, Params, Placement, Road, Sigma, Sim,
    VehicleKind, check_leader_speed,
};

/// The kernel instance of the FMU.
pub type FmuSim = Sim<CAPACITY>;

/// Tolerance of the instants, in steps of `tau` (see the module docs): the
/// kernel's tolerance of "a whole number of steps".
pub use stopgo_kernel::STEP_TOLERANCE;

/// Smallest `time_gap`, s: the kernel's bound (`Config::validate` refuses
/// less). With it one second of communication step is at most 1000 kernel
/// steps.
pub use stopgo_kernel::MIN_TIME_GAP;

/// How finely the start time must resolve a step: `4 * 2^-52 * |startTime|`
/// (a few ulps) must be at most this fraction of `tau`.
pub const TIME_RESOLUTION: f64 = 1e-6;

/// The states of an FMI 2.0 co-simulation slave (FMI 2.0 section 4.2.4),
/// as bits so that each function can declare the states it allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated = 1,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode = 2,
    /// Ready for fmi2DoStep.
    StepComplete = 4,
    /// After fmi2Terminate.
    Terminated = 8,
    /// After a call returned fmi2Error: get, state, reset and free only.
    Error = 16,
    /// After a call returned fmi2Fatal: free only.
    Fatal = 32,
}

impl Phase {
    /// Every phase, in bit order.
    pub const ALL: [Self; 6] = [
        Self::Instantiated,
        Self::InitializationMode,
        Self::StepComplete,
        Self::Terminated,
        Self::Error,
        Self::Fatal,
    ];

    /// Name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Instantiated => "instantiated",
            Self::InitializationMode => "initializationMode",
            Self::StepComplete => "stepComplete",
            Self::Terminated => "terminated",
            Self::Error => "error",
            Self::Fatal => "fatal",
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|p| *p as u8 == code)
    }
}

/// Allowed-state masks of the FMI functions, after Reference-FMUs.
pub mod allowed {
    use super::Phase as P;

    const fn mask(phases: &[P]) -> u8 {
        let mut m = 0;
        let mut i = 0;
        while i < phases.len() {
            m |= phases[i] as u8;
            i += 1;
        }
        m
    }

    /// Every state but fatal.
    const LIVE: u8 = mask(&[
        P::Instantiated,
        P::InitializationMode,
        P::StepComplete,
        P::Terminated,
        P::Error,
    ]);
    /// fmi2SetDebugLogging.
    pub const SET_DEBUG_LOGGING: u8 = LIVE;
    /// fmi2SetupExperiment.
    pub const SETUP_EXPERIMENT: u8 = mask(&[P::Instantiated]);
    /// fmi2EnterInitializationMode.
    pub const ENTER_INITIALIZATION_MODE: u8 = mask(&[P::Instantiated]);
    /// fmi2ExitInitializationMode.
    pub const EXIT_INITIALIZATION_MODE: u8 = mask(&[P::InitializationMode]);
    /// fmi2Terminate.
    pub const TERMINATE: u8 = mask(&[P::StepComplete]);
    /// fmi2Reset.
    pub const RESET: u8 = LIVE;
    /// fmi2GetReal, fmi2GetInteger, fmi2GetBoolean, fmi2GetString.
    pub const GET: u8 = mask(&[
        P::InitializationMode,
        P::StepComplete,
        P::Terminated,
        P::Error,
    ]);
    /// The FMI 3 getters: [`GET`] and FMI 3's configuration mode, a
    /// sub-state of instantiated (`ffi3` refuses instantiated outside it).
    pub const GET_FMI3: u8 = GET | mask(&[P::Instantiated]);
    /// fmi2SetReal, fmi2SetInteger, fmi2SetBoolean, fmi2SetString (the
    /// variable's causality and variability are checked as well).
    pub const SET: u8 = mask(&[P::Instantiated, P::InitializationMode, P::StepComplete]);
    /// fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate and the serialization functions.
    pub const FMU_STATE: u8 = LIVE;
    /// fmi2GetDirectionalDerivative.
    pub const GET_DIRECTIONAL_DERIVATIVE: u8 = mask(&[
        P::InitializationMode,
        P::StepComplete,
        P::Terminated,
        P::Error,
    ]);
    /// fmi2SetRealInputDerivatives.
    pub const SET_REAL_INPUT_DERIVATIVES: u8 =
        mask(&[P::Instantiated, P::InitializationMode, P::StepComplete]);
    /// fmi2GetRealOutputDerivatives.
    pub const GET_REAL_OUTPUT_DERIVATIVES: u8 = mask(&[P::StepComplete, P::Terminated, P::Error]);
    /// fmi2DoStep.
    pub const DO_STEP: u8 = mask(&[P::StepComplete]);
    /// fmi2CancelStep.
    pub const CANCEL_STEP: u8 = mask(&[P::StepComplete]);
    /// fmi2GetStatus and its typed variants.
    pub const GET_STATUS: u8 = mask(&[P::StepComplete, P::Terminated, P::Error]);
    /// fmi2FreeInstance.
    pub const FREE_INSTANCE: u8 = LIVE | P::Fatal as u8;
}

/// The parameter values, one per [`Param`], typed as the table declares.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    values: Vec<Value>,
}

impl Default for Parameters {
    /// The table's start values.
    fn default() -> Self {
        Self {
            values: Param::ALL
                .iter()
                .map(|&p| match &variables::parameter(p).start {
                    Some(v) => v.clone(),
                    None => unreachable!("every parameter has a start value"),
                })
                .collect(),
        }
    }
}

impl Parameters {
    /// The value of `param`.
    pub fn get(&self, param: Param) -> &Value {
        &self.values[param.index()]
    }

    /// Sets `param`; the caller checked that the value has the declared
    /// access type. Codes outside a choice parameter's list are refused
    /// here; everything else is checked when a simulation is built.
    pub fn set(&mut self, param: Param, value: Value) -> Result<(), FmuError> {
        let var = variables::parameter(param);
        if let (Some(codes), Value::Integer(v)) = (&var.codes, &value)
            && !codes.contains(*v)
        {
            return Err(FmuError::InvalidParameter {
                name: var.name.clone(),
                value: v.to_string(),
                allowed: codes.listing(),
            });
        }
        self.values[param.index()] = value;
        Ok(())
    }

    fn real(&self, p: Param) -> f64 {
        match self.get(p) {
            Value::Real(v) => *v,
            other => unreachable!("{p:?} holds {other:?}"),
        }
    }

    fn integer(&self, p: Param) -> i32 {
        match self.get(p) {
            Value::Integer(v) => *v,
            other => unreachable!("{p:?} holds {other:?}"),
        }
    }

    fn string(&self, p: Param) -> &str {
        match self.get(p) {
            Value::String(v) => v,
            other => unreachable!("{p:?} holds {other:?}"),
        }
    }

    /// A choice parameter's kernel value (`set` admitted only listed codes).
    fn choice<T: variables::Coded>(&self, p: Param, items: &[variables::CodeItem<T>]) -> T {
        let code = self.integer(p);
        match decode_choice(items, code) {
            Some(v) => v,
            None => unreachable!("{p:?} holds code {code}, which set() refuses"),
        }
    }

    /// A non-negative Integer parameter as `u64`.
    fn count(&self, p: Param) -> Result<u64, FmuError> {
        let v = self.integer(p);
        u64::try_from(v).map_err(|_| FmuError::InvalidParameter {
            name: variables::parameter(p).name.clone(),
            value: v.to_string(),
            allowed: "an integer >= 0".to_owned(),
        })
    }

    /// The 64-bit master seed: `seed_hi` and `seed_lo` as unsigned 32-bit halves.
    pub fn seed(&self) -> u64 {
        let hi = u64::from(self.integer(Param::SeedHi) as u32);
        let lo = u64::from(self.integer(Param::SeedLo) as u32);
        (hi << 32) | lo
    }

    /// The noise intensity: the constant `sigma`, or the first
    /// `sigma_points` pairs of the table (validated by the kernel).
    fn sigma(&self) -> Result<Sigma, FmuError> {
        let points = self.integer(Param::SigmaPoints);
        let n = usize::try_from(points)
            .ok()
            .filter(|&n| n <= MAX_SIGMA_POINTS)
            .ok_or_else(|| FmuError::InvalidParameter {
                name: variables::parameter(Param::SigmaPoints).name.clone(),
                value: points.to_string(),
                allowed: format!("0 (the constant sigma) to {MAX_SIGMA_POINTS}"),
            })?;
        if n == 0 {
            return Ok(Sigma::constant(self.real(Param::Sigma)));
        }
        let table: Vec<(f64, f64)> = (0..n as u8)
            .map(|k| {
                (
                    self.real(Param::SigmaSpeed(k)),
                    self.real(Param::SigmaValue(k)),
                )
            })
            .collect();
        Ok(Sigma::table(&table)?)
    }

    /// The most kernel steps one fmi2DoStep or fmi3DoStep may take (`max_kernel_steps`).
    pub fn max_kernel_steps(&self) -> Result<u64, FmuError> {
        match self.count(Param::MaxSteps)? {
            0 => Err(FmuError::InvalidParameter {
                name: variables::parameter(Param::MaxSteps).name.clone(),
                value: "0".to_owned(),
                allowed: "an integer >= 1".to_owned(),
            }),
            n => Ok(n),
        }
    }

    /// The explicit placement indices, if placement is explicit.
    fn positions(&self) -> Result<Option<Vec<usize>>, FmuError> {
        let text = self.string(Param::Positions);
        let explicit =
            self.choice(Param::Placement, variables::PLACEMENT_CODES) == PlacementChoice::Explicit;
        let invalid = |allowed: &str| FmuError::InvalidParameter {
            name: Field::Positions.name().to_owned(),
            value: format!("'{}'", echo(text)),
            allowed: allowed.to_owned(),
        };
        if !explicit {
            return if text.trim().is_empty() {
                Ok(None)
            } else {
                Err(invalid("empty unless placement = explicit"))
            };
        }
        text.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<usize>())
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
            .map_err(|_| {
                invalid("vehicle indices (non-negative integers) separated by commas or spaces")
            })
    }

    /// Builds the kernel simulation these parameters describe (validated by
    /// [`Sim::new`], so the FMU refuses what the CLI refuses), after the
    /// FMU's own checks: `max_kernel_steps >= 1`, and `anticipation_depth`
    /// only when the road has a MAV.
    pub fn build_sim(&self) -> Result<Box<FmuSim>, FmuError> {
        let positions = self.positions()?;
        let vehicles = self.integer(Param::Vehicles);
        let vehicles = usize::try_from(vehicles).map_err(|_| FmuError::InvalidParameter {
            name: Field::Vehicles.name().to_owned(),
            value: vehicles.to_string(),
            allowed: format!("1 to {CAPACITY}"),
        })?;
        self.max_kernel_steps()?;
        let time_gap = self.real(Param::TimeGap);
        let road = match self.choice(Param::Road, variables::ROAD_CODES) {
            RoadChoice::Open => Road::Open {
                initial_spacing: self.real(Param::InitialSpacing),
            },
            RoadChoice::Ring => Road::Ring {
                length: self.real(Param::RingLength),
            },
        };
        let kind = self.choice(Param::Kind, variables::KIND_CODES);
        let placement = match (
            self.choice(Param::Placement, variables::PLACEMENT_CODES),
            &positions,
        ) {
            (_, Some(indices)) => Placement::Explicit(indices),
            (PlacementChoice::Even, None) => Placement::Even,
            (PlacementChoice::Block, None) => Placement::Block,
            (PlacementChoice::Random | PlacementChoice::Explicit, None) => Placement::Random,
        };
        let fleet = Fleet {
            kind,
            mpr: self.real(Param::Mpr),
            placement,
        };
        let depth = self.integer(Param::AnticipationDepth);
        let has_mav = kind == VehicleKind::Mav && fleet.intelligent_count(vehicles) > 0;
        let anticipation_depth = if has_mav {
            usize::try_from(depth).map_err(|_| FmuError::InvalidParameter {
                name: Field::AnticipationDepth.name().to_owned(),
                value: depth.to_string(),
                allowed: format!("1 to {}", stopgo_kernel::MAX_ANTICIPATION_DEPTH),
            })?
        } else {
            // Unused without a MAV: the kernel gets the deepest depth it
            // accepts for this road, so that no value of an unused
            // parameter can refuse the run (a ring of one vehicle, say).
            let max = match road {
                Road::Ring { .. } => stopgo_kernel::MAX_ANTICIPATION_DEPTH.min(vehicles.max(1)),
                Road::Open { .. } => stopgo_kernel::MAX_ANTICIPATION_DEPTH,
            };
            usize::try_from(depth).unwrap_or(1).clamp(1, max)
        };
        let config = Config {
            road,
            vehicles,
            params: Params {
                free_flow_speed: self.real(Param::FreeFlowSpeed),
                jam_spacing: self.real(Param::JamSpacing),
                time_gap,
                sigma: self.sigma()?,
                guard: self.choice(Param::Guard, variables::GUARD_CODES),
                min_spacing: self.real(Param::MinSpacing),
                anticipation_depth,
                group_aggregation: self
                    .choice(Param::GroupAggregation, variables::GROUP_AGGREGATION_CODES),
            },
            fleet,
            warmup_steps: self.count(Param::WarmupSteps)?,
        };
        let run_index = self.count(Param::RunIndex)?;
        Ok(Box::new(FmuSim::new(&config, self.seed(), run_index)?))
    }
}

/// One FMU instance: parameters, input, time, and the kernel simulation.
///
/// `Clone` is a complete snapshot: `fmi2GetFMUstate` clones it and
/// `fmi2SetFMUstate` clones it back; [`crate::state`] turns it into bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    pub(crate) phase: Phase,
    pub(crate) parameters: Parameters,
    /// The `leader_speed` input: its start value until set. On the open
    /// road the simulation's leader drives at it from the instant that
    /// sampled it.
    pub(crate) leader_speed: f64,
    /// Whether `leader_speed` was set between two instants and waits for the
    /// next one.
    pub(crate) leader_pending: bool,
    pub(crate) start_time: f64,
    pub(crate) stop_time: Option<f64>,
    /// The FMU's time: the end of the last communication step (the start
    /// time before the first).
    pub(crate) time: f64,
    /// The simulation: built on demand in initialization mode (so outputs
    /// can be read there), rebuilt after any parameter change, and fixed
    /// from fmi2ExitInitializationMode on.
    pub(crate) sim: Option<Box<FmuSim>>,
}

impl Default for Instance {
    fn default() -> Self {
        Self::new()
    }
}

impl Instance {
    /// A freshly instantiated FMU: parameters and input at their start values.
    pub fn new() -> Self {
        Self {
            phase: Phase::Instantiated,
            parameters: Parameters::default(),
            leader_speed: variables::default_leader_speed(),
            leader_pending: false,
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            sim: None,
        }
    }

    /// The current state.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The parameter values.
    pub fn parameters(&self) -> &Parameters {
        &self.parameters
    }

    /// The simulation, once built.
    pub fn sim(&self) -> Option<&FmuSim> {
        self.sim.as_deref()
    }

    /// Refuses `function` unless the instance is in one of the `allowed` states.
    pub fn check_phase(&self, function: &'static str, allowed: u8) -> Result<(), FmuError> {
        if allowed & self.phase as u8 != 0 {
            Ok(())
        } else {
            Err(FmuError::IllegalCall {
                function,
                phase: self.phase.name(),
            })
        }
    }

    /// Moves the instance to the error state after a refused call (from
    /// fatal there is no way back but fmi2FreeInstance).
    pub fn fail(&mut self) {
        if self.phase != Phase::Fatal {
            self.phase = Phase::Error;
        }
    }

    /// Moves the instance to the fatal state (a panic was caught).
    pub fn fail_fatally(&mut self) {
        self.phase = Phase::Fatal;
    }

    /// The FMU's time: where the last communication step ended.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The start time given to fmi2SetupExperiment.
    pub fn start_time(&self) -> f64 {
        self.start_time
    }

    /// The time of kernel instant `k`: `startTime + k * tau`, a product,
    /// never a running sum.
    pub fn instant(&self, k: u64, tau: f64) -> f64 {
        self.start_time + k as f64 * tau
    }

    /// How far after a time `t` an instant may lie and still count as
    /// reached at `t` (module docs).
    pub fn slack(&self, t: f64, tau: f64) -> f64 {
        STEP_TOLERANCE * tau + 4.0 * f64::EPSILON * (t.abs() + self.start_time.abs())
    }

    /// The number of instants after the start reached at time `t`, as a
    /// float (it can exceed every integer type): `floor((t + slack - start) / tau)`.
    pub fn instants_reached(&self, t: f64, tau: f64) -> f64 {
        (((t - self.start_time) + self.slack(t, tau)) / tau).floor()
    }

    /// fmi2SetupExperiment (the tolerance is irrelevant: the model is discrete).
    pub fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmuError> {
        if !start_time.is_finite() {
            return Err(FmuError::InvalidTime {
                what: "startTime",
                value: start_time,
            });
        }
        if let Some(stop) = stop_time {
            if !stop.is_finite() {
                return Err(FmuError::InvalidTime {
                    what: "stopTime",
                    value: stop,
                });
            }
            if stop < start_time {
                return Err(FmuError::StopBeforeStart {
                    start: start_time,
                    stop,
                });
            }
        }
        self.start_time = start_time;
        self.stop_time = stop_time;
        self.time = start_time;
        Ok(())
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), FmuError> {
        self.phase = Phase::InitializationMode;
        Ok(())
    }

    /// fmi2ExitInitializationMode: validates every parameter by building the
    /// kernel simulation, and the start time against `time_gap`.
    pub fn exit_initialization_mode(&mut self) -> Result<(), FmuError> {
        let tau = self.current_sim()?.params().time_gap;
        if 4.0 * f64::EPSILON * self.start_time.abs() > TIME_RESOLUTION * tau {
            return Err(FmuError::StartTooLarge {
                start: self.start_time,
                tau,
            });
        }
        self.time = self.start_time;
        self.phase = Phase::StepComplete;
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        self.phase = Phase::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to the state right after fmi2Instantiate.
    pub fn reset(&mut self) -> Result<(), FmuError> {
        *self = Self::new();
        Ok(())
    }

    /// The simulation, building it from the parameters (and the leader
    /// input, on the open road) in initialization mode.
    fn current_sim(&mut self) -> Result<&FmuSim, FmuError> {
        if self.sim.is_none() {
            let mut sim = self.parameters.build_sim()?;
            if let Road::Open { .. } = sim.road() {
                sim.set_leader_speed(self.leader_speed)?;
            }
            self.sim = Some(sim);
        }
        match &self.sim {
            Some(sim) => Ok(sim),
            None => unreachable!("built above"),
        }
    }

    /// The road and the number of simulated vehicles: the length of FMI 3's
    /// per-vehicle arrays (the simulation is built from the parameters in
    /// initialization mode, as for any output).
    pub fn dimensions(&mut self) -> Result<(Road, usize), FmuError> {
        let sim = self.current_sim()?;
        Ok((sim.road(), sim.vehicles()))
    }

    /// `fmi2GetBoolean` on `guard` (the old Boolean): whether a guard is on.
    fn guard_as_boolean(&self, vr: u32, access: AccessType) -> Option<bool> {
        (access == AccessType::Boolean && vr == Param::Guard.index() as u32)
            .then(|| self.parameters.choice(Param::Guard, variables::GUARD_CODES) != GuardMode::Off)
    }

    fn lookup(vr: u32, access: AccessType) -> Result<&'static Variable, FmuError> {
        let var =
            variables::by_value_reference(vr).ok_or(FmuError::UnknownValueReference { vr })?;
        let declared = var.value_type.access();
        if declared != access {
            return Err(FmuError::WrongType {
                name: var.name.clone(),
                declared: declared.name(),
                used: access.name(),
            });
        }
        Ok(var)
    }

    /// Reads the variable with value reference `vr` through the `access` functions.
    pub fn get(&mut self, vr: u32, access: AccessType) -> Result<Value, FmuError> {
        if let Some(on) = self.guard_as_boolean(vr, access) {
            return Ok(Value::Boolean(on));
        }
        let var = Self::lookup(vr, access)?;
        match var.binding {
            Binding::Parameter(p) => Ok(self.parameters.get(p).clone()),
            Binding::LeaderSpeed => Ok(Value::Real(self.leader_speed)),
            Binding::Output(output) => Ok(read_output(self.current_sim()?, output)),
            Binding::Vehicle(quantity, vehicle) => {
                Ok(read_vehicle(self.current_sim()?, quantity, vehicle))
            }
        }
    }

    /// Writes the variable with value reference `vr` (the access type of
    /// `value` selects the set function).
    pub fn set(&mut self, vr: u32, value: Value) -> Result<(), FmuError> {
        let value = match value {
            // The old Boolean guard: true is exact, false is off.
            Value::Boolean(on) if vr == Param::Guard.index() as u32 => {
                Value::Integer(i32::from(GuardMode::from_bool(on).code()))
            }
            other => other,
        };
        let var = Self::lookup(vr, value.access())?;
        let not_settable = |reason| FmuError::NotSettable {
            name: var.name.clone(),
            reason,
        };
        match var.causality {
            Causality::Output | Causality::CalculatedParameter => {
                return Err(not_settable("it is computed by the FMU"));
            }
            Causality::Parameter if self.phase == Phase::StepComplete => {
                return Err(not_settable(
                    "it is a fixed parameter and the FMU is initialized (reset it first)",
                ));
            }
            Causality::Parameter | Causality::Input => {}
        }
        match (var.binding, value) {
            (Binding::Parameter(p), value) => {
                self.parameters.set(p, value)?;
                // Outputs read in initialization mode follow the parameters.
                self.sim = None;
            }
            (Binding::LeaderSpeed, Value::Real(v)) => self.set_leader_speed(v)?,
            (binding, value) => unreachable!("{binding:?} cannot take {value:?}"),
        }
        Ok(())
    }

    /// The `leader_speed` input: checked alike on both roads (ignored on
    /// the ring), and sampled by the current instant if the FMU's time is
    /// at one, else by the next.
    fn set_leader_speed(&mut self, v: f64) -> Result<(), FmuError> {
        check_leader_speed(v)?;
        let stepping = self.phase == Phase::StepComplete;
        let at_instant = match &self.sim {
            Some(sim) if stepping => {
                let tau = sim.params().time_gap;
                self.time - self.instant(sim.steps(), tau) <= self.slack(self.time, tau)
            }
            _ => true,
        };
        if let Some(sim) = self.sim.as_deref_mut()
            && matches!(sim.road(), Road::Open { .. })
        {
            if at_instant {
                sim.set_leader_speed(v)?;
                self.leader_pending = false;
            } else {
                self.leader_pending = true;
            }
        }
        self.leader_speed = v;
        Ok(())
    }

    /// fmi2DoStep: moves the FMU's time from `current_communication_point`
    /// to `current_communication_point + communication_step`, running
    /// every kernel step whose instant it passes (module docs). A refused
    /// step changes nothing.
    pub fn do_step(
        &mut self,
        current_communication_point: f64,
        communication_step: f64,
    ) -> Result<(), FmuError> {
        let (t, h) = (current_communication_point, communication_step);
        let now = self.time;
        let limit = self.parameters.max_kernel_steps()?;
        let Some(sim) = self.sim.as_deref() else {
            unreachable!("a simulation exists in stepComplete")
        };
        let tau = sim.params().time_gap;
        if !(h.is_finite() && h > 0.0) {
            return Err(FmuError::StepSize { step: h });
        }
        let tolerance = self.slack(now, tau);
        // Written so that a NaN point is refused too.
        let on_time = (t - now).abs() <= tolerance;
        if !on_time {
            return Err(FmuError::CommunicationPoint {
                given: t,
                expected: now,
                tolerance,
            });
        }
        let end = t + h;
        if end == t {
            return Err(FmuError::StepTooSmall { time: t, step: h });
        }
        if let Some(stop) = self.stop_time {
            let before_stop = end <= stop + self.slack(stop, tau);
            if !before_stop {
                return Err(FmuError::BeyondStopTime { end, stop });
            }
        }
        let reached = self.instants_reached(end, tau);
        let needed = reached - sim.steps() as f64;
        let within_limit = needed <= limit as f64; // false for NaN and inf too
        if !within_limit {
            return Err(FmuError::TooManySteps { end, needed, limit });
        }
        let within_range = reached <= stopgo_kernel::MAX_STEPS as f64;
        if !within_range {
            return Err(FmuError::BeyondMaxSteps { end, reached });
        }
        // 0 <= needed <= limit < 2^63 (needed is negative only if the
        // master's time went back within the slack: no step then).
        let needed = needed.max(0.0) as u64;
        let pending = self.leader_pending;
        let leader_speed = self.leader_speed;
        let Some(sim) = self.sim.as_deref_mut() else {
            unreachable!("checked above")
        };
        for k in 0..needed {
            sim.step();
            if k == 0 && pending {
                // The first instant after the input was set samples it.
                sim.set_leader_speed(leader_speed)?;
                self.leader_pending = false;
            }
        }
        self.time = end;
        Ok(())
    }
}

fn saturating_i32(v: u64) -> i32 {
    i32::try_from(v).unwrap_or(i32::MAX)
}

fn read_output(sim: &FmuSim, output: Output) -> Value {
    let m = sim.metrics();
    match output {
        Output::MeanSpeed => Value::Real(sim.mean_speed()),
        Output::SpeedSpread => Value::Real(sim.speed_spread()),
        Output::SmallestSpacing => Value::Real(m.min_spacing()),
        Output::StoppedNow => Value::Real(sim.stopped_now()),
        Output::StoppedFraction => Value::Real(m.stopped_fraction()),
        Output::GuardActivations => Value::Integer(saturating_i32(m.guard_activations())),
        Output::Overlaps => Value::Integer(saturating_i32(m.overlaps())),
        Output::Steps => Value::Integer(saturating_i32(sim.steps())),
        Output::GuardFallbacks => Value::Integer(saturating_i32(m.guard_fallbacks())),
        Output::WaveSpeed => Value::Real(m.wave_speed().unwrap_or(f64::NAN)),
        Output::WaveSamples => Value::Integer(saturating_i32(m.wave_samples())),
        Output::LeaderPosition | Output::LeaderSpeedNow => {
            let open = matches!(sim.road(), Road::Open { .. });
            let leader = match output {
                Output::LeaderPosition => sim.leader_position(),
                _ => sim.leader_speed(),
            };
            Value::Real(if open { leader } else { f64::NAN })
        }
    }
}

/// Element `vehicle` (docs/model.md §1 numbering) of a per-vehicle array.
fn read_vehicle(sim: &FmuSim, quantity: VehicleQuantity, vehicle: usize) -> Value {
    let open = matches!(sim.road(), Road::Open { .. });
    // Kernel slot i is follower i + 1 on the open road, vehicle i on the ring.
    let slot = match (open, vehicle) {
        (true, 0) => None,
        (true, k) => Some(k - 1),
        (false, k) => Some(k),
    }
    .filter(|&i| i < sim.vehicles());
    let leader = open && vehicle == 0;
    let real = |v: f64| Value::Real(v);
    match (quantity, slot) {
        (VehicleQuantity::Position, Some(i)) => real(sim.positions()[i]),
        (VehicleQuantity::Speed, Some(i)) => real(sim.speeds()[i]),
        (VehicleQuantity::Spacing, Some(i)) => real(sim.spacings()[i]),
        (VehicleQuantity::SpeedStd, Some(i)) => real(sim.metrics().speed_std(i)),
        (VehicleQuantity::Kind, Some(i)) => Value::Integer(sim.kinds()[i] as i32),
        (VehicleQuantity::Position, None) if leader => real(sim.leader_position()),
        (VehicleQuantity::Speed, None) if leader => real(sim.leader_speed()),
        (VehicleQuantity::Kind, None) => Value::Integer(-1),
        (_, None) => real(f64::NAN),
    }
}

/// Decodes a phase code of a saved state.
pub(crate) fn phase_from_code(code: u8) -> Option<Phase> {
    Phase::from_code(code)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::{VEHICLE_SLOTS, variables, vehicle_vr};

    fn initialized(params: &[(Param, Value)]) -> Instance {
        let mut inst = Instance::new();
        for (p, v) in params {
            inst.set(p.index() as u32, v.clone()).unwrap();
        }
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst
    }

    #[test]
    fn every_declared_variable_can_be_got_with_its_type_and_start() {
        let mut inst = Instance::new();
        inst.enter_initialization_mode().unwrap();
        for var in variables() {
            let got = inst
                .get(var.value_reference, var.value_type.access())
                .unwrap();
            assert_eq!(got.access(), var.value_type.access(), "{}", var.name);
            if let Some(start) = &var.start {
                assert_eq!(&got, start, "{}", var.name);
            }
            for other in [
                AccessType::Real,
                AccessType::Integer,
                AccessType::Boolean,
                AccessType::String,
            ] {
                // guard also answers fmi2GetBoolean (the old Boolean).
                let old_guard =
                    var.binding == Binding::Parameter(Param::Guard) && other == AccessType::Boolean;
                if other != var.value_type.access() && !old_guard {
                    assert!(matches!(
                        inst.get(var.value_reference, other),
                        Err(FmuError::WrongType { .. })
                    ));
                }
            }
        }
    }

    #[test]
    fn guard_is_a_code_and_the_old_boolean_still_works() {
        let guard = Param::Guard.index() as u32;
        let mut inst = Instance::new();
        assert_eq!(
            inst.get(guard, AccessType::Integer).unwrap(),
            Value::Integer(i32::from(GuardMode::Exact.code()))
        );
        inst.set(guard, Value::Boolean(false)).unwrap();
        assert_eq!(
            inst.get(guard, AccessType::Integer).unwrap(),
            Value::Integer(i32::from(GuardMode::Off.code()))
        );
        assert_eq!(
            inst.get(guard, AccessType::Boolean).unwrap(),
            Value::Boolean(false)
        );
        inst.set(guard, Value::Boolean(true)).unwrap();
        assert_eq!(
            inst.get(guard, AccessType::Boolean).unwrap(),
            Value::Boolean(true)
        );
        for mode in GuardMode::ALL {
            inst.set(guard, Value::Integer(i32::from(mode.code())))
                .unwrap();
            inst.enter_initialization_mode().unwrap();
            assert_eq!(inst.current_sim().unwrap().params().guard, mode);
            inst.phase = Phase::Instantiated;
        }
        let e = inst.set(guard, Value::Integer(3)).unwrap_err();
        assert!(
            e.to_string().starts_with(
                "guard = 3 is invalid: allowed is 0 = exact, 1 = conservative, 2 = off"
            ),
            "{e}"
        );
    }

    #[test]
    fn every_guard_mode_and_a_sigma_table_step_as_the_kernel_does() {
        let table = [(0.0, 0.1), (10.0, 0.5), (20.0, 0.3)];
        for mode in GuardMode::ALL {
            let mut params = vec![
                (Param::Road, Value::Integer(1)),
                (Param::Vehicles, Value::Integer(40)),
                (Param::RingLength, Value::Real(600.0)),
                (Param::Kind, Value::Integer(VehicleKind::Pcv as i32)),
                (Param::Mpr, Value::Real(0.1)),
                (Param::Guard, Value::Integer(i32::from(mode.code()))),
                (Param::SigmaPoints, Value::Integer(3)),
            ];
            for (k, &(v, sigma)) in table.iter().enumerate() {
                params.push((Param::SigmaSpeed(k as u8), Value::Real(v)));
                params.push((Param::SigmaValue(k as u8), Value::Real(sigma)));
            }
            let mut inst = initialized(&params);
            let mut config = Config::ring(600.0, 40);
            config.fleet.kind = VehicleKind::Pcv;
            config.fleet.mpr = 0.1;
            config.params.guard = mode;
            config.params.sigma = Sigma::table(&table).unwrap();
            let mut sim = FmuSim::new(&config, variables::DEFAULT_SEED, 0).unwrap();
            inst.do_step(0.0, 300.0).unwrap();
            sim.run(200);
            assert_eq!(inst.sim().unwrap(), &sim, "{}", mode.name());
        }
    }

    #[test]
    fn the_sigma_table_is_a_point_count_and_pairs() {
        let speed = |k: u8| Param::SigmaSpeed(k);
        let value = |k: u8| Param::SigmaValue(k);
        // One point: bit-identical to the constant sigma of the same value.
        let mut one = initialized(&[
            (Param::Road, Value::Integer(1)),
            (Param::SigmaPoints, Value::Integer(1)),
            (value(0), Value::Real(0.4)),
        ]);
        let mut constant = initialized(&[
            (Param::Road, Value::Integer(1)),
            (Param::Sigma, Value::Real(0.4)),
        ]);
        one.do_step(0.0, 30.0).unwrap();
        constant.do_step(0.0, 30.0).unwrap();
        assert_eq!(
            one.sim().unwrap().speeds(),
            constant.sim().unwrap().speeds()
        );
        // Three points: the kernel's table of those pairs, the rest unused.
        let inst = initialized(&[
            (Param::SigmaPoints, Value::Integer(3)),
            (speed(0), Value::Real(0.0)),
            (value(0), Value::Real(0.1)),
            (speed(1), Value::Real(10.0)),
            (value(1), Value::Real(0.25)),
            (speed(2), Value::Real(25.0)),
            (value(2), Value::Real(0.4)),
            (speed(3), Value::Real(-7.0)),
        ]);
        assert_eq!(
            inst.sim().unwrap().params().sigma,
            Sigma::table(&[(0.0, 0.1), (10.0, 0.25), (25.0, 0.4)]).unwrap()
        );
        // The default pairs make a valid table of any length.
        let all = initialized(&[(Param::SigmaPoints, Value::Integer(MAX_SIGMA_POINTS as i32))]);
        assert_eq!(
            all.sim().unwrap().params().sigma.points().len(),
            MAX_SIGMA_POINTS
        );
        for (params, text) in [
            (
                vec![(Param::SigmaPoints, Value::Integer(17))],
                "sigma_points = 17 is invalid: allowed is 0 (the constant sigma) to 16",
            ),
            (
                vec![(Param::SigmaPoints, Value::Integer(-1))],
                "sigma_points = -1 is invalid",
            ),
            (
                vec![
                    (Param::SigmaPoints, Value::Integer(2)),
                    (speed(1), Value::Real(0.0)),
                ],
                "sigma",
            ),
            (
                vec![
                    (Param::SigmaPoints, Value::Integer(2)),
                    (value(1), Value::Real(f64::NAN)),
                ],
                "sigma",
            ),
        ] {
            let mut inst = Instance::new();
            for (p, v) in params {
                inst.set(p.index() as u32, v).unwrap();
            }
            inst.enter_initialization_mode().unwrap();
            let e = inst.exit_initialization_mode().unwrap_err();
            assert!(e.to_string().starts_with(text), "{e}");
        }
    }

    #[test]
    fn fallbacks_and_wave_speed_are_the_kernels() {
        let mut inst = initialized(&[
            (Param::Road, Value::Integer(1)),
            (Param::Vehicles, Value::Integer(100)),
            (Param::RingLength, Value::Real(2500.0)),
            (Param::Sigma, Value::Real(1.0)),
        ]);
        let output = |name: &str| {
            variables::variables()
                .iter()
                .find(|v| v.name == name)
                .unwrap()
                .value_reference
        };
        let wave = inst.get(output("wave_speed"), AccessType::Real).unwrap();
        assert!(
            matches!(wave, Value::Real(v) if v.is_nan()),
            "no wave at the start"
        );
        inst.do_step(0.0, 1800.0).unwrap();
        let m = inst.sim().unwrap().metrics().clone();
        let v = m.wave_speed().expect("a noisy HV ring goes stop-and-go");
        assert_eq!(
            inst.get(output("wave_speed"), AccessType::Real).unwrap(),
            Value::Real(v)
        );
        assert!(v < 0.0, "waves travel upstream: {v}");
        assert_eq!(
            inst.get(output("wave_samples"), AccessType::Integer)
                .unwrap(),
            Value::Integer(m.wave_samples() as i32)
        );
        assert_eq!(
            inst.get(output("guard_fallbacks"), AccessType::Integer)
                .unwrap(),
            Value::Integer(m.guard_fallbacks() as i32)
        );
    }

    #[test]
    fn every_parameter_and_input_can_be_set_and_read_back() {
        let mut inst = Instance::new();
        for var in variables() {
            let value = match (&var.start, var.causality) {
                (Some(start), Causality::Parameter | Causality::Input) => start.clone(),
                _ => {
                    let probe = match var.value_type.access() {
                        AccessType::Real => Value::Real(1.0),
                        AccessType::Integer => Value::Integer(1),
                        AccessType::Boolean => Value::Boolean(true),
                        AccessType::String => Value::String("x".into()),
                    };
                    assert!(matches!(
                        inst.set(var.value_reference, probe),
                        Err(FmuError::NotSettable { .. })
                    ));
                    continue;
                }
            };
            let changed = match value {
                Value::Real(v) => Value::Real(v + 0.5),
                Value::Integer(v) => Value::Integer(if v == 0 { 1 } else { v - 1 }),
                Value::Boolean(v) => Value::Boolean(!v),
                Value::String(_) => Value::String("3, 7".into()),
            };
            inst.set(var.value_reference, changed.clone()).unwrap();
            inst.enter_initialization_mode().unwrap();
            assert_eq!(
                inst.get(var.value_reference, var.value_type.access())
                    .unwrap(),
                changed,
                "{}",
                var.name
            );
            inst.phase = Phase::Instantiated;
        }
    }

    #[test]
    fn fmu_steps_are_the_kernels_steps() {
        let mut inst = initialized(&[
            (Param::Road, Value::Integer(1)),
            (Param::Vehicles, Value::Integer(50)),
            (Param::RingLength, Value::Real(1000.0)),
            (Param::Kind, Value::Integer(2)),
            (Param::Mpr, Value::Real(0.1)),
            (Param::SeedLo, Value::Integer(7)),
            (Param::RunIndex, Value::Integer(3)),
        ]);
        let mut config = Config::ring(1000.0, 50);
        config.fleet.kind = VehicleKind::Mav;
        config.fleet.mpr = 0.1;
        let mut sim = FmuSim::new(&config, 7, 3).unwrap();
        inst.do_step(0.0, 4.5).unwrap();
        sim.run(3);
        assert_eq!(inst.sim().unwrap(), &sim);
        for k in 0..50 {
            let Value::Real(v) = inst
                .get(vehicle_vr(VehicleQuantity::Speed, k), AccessType::Real)
                .unwrap()
            else {
                panic!()
            };
            assert_eq!(v.to_bits(), sim.speeds()[k].to_bits());
        }
        assert_eq!(inst.time(), 4.5);
    }

    #[test]
    fn unused_slots_are_nan_and_minus_one() {
        let mut inst = initialized(&[(Param::Vehicles, Value::Integer(3))]);
        let get = |inst: &mut Instance, q, k, a| inst.get(vehicle_vr(q, k), a).unwrap();
        let Value::Real(x) = get(&mut inst, VehicleQuantity::Position, 4, AccessType::Real) else {
            panic!()
        };
        assert!(x.is_nan());
        let Value::Real(x) = get(&mut inst, VehicleQuantity::Spacing, 0, AccessType::Real) else {
            panic!()
        };
        assert!(x.is_nan(), "the leader has no spacing");
        assert_eq!(
            get(&mut inst, VehicleQuantity::Position, 0, AccessType::Real),
            Value::Real(66.0)
        );
        assert_eq!(
            get(
                &mut inst,
                VehicleQuantity::Kind,
                VEHICLE_SLOTS - 1,
                AccessType::Integer
            ),
            Value::Integer(-1)
        );
        assert_eq!(
            get(&mut inst, VehicleQuantity::Kind, 3, AccessType::Integer),
            Value::Integer(0)
        );
    }

    fn speed(inst: &mut Instance, k: usize) -> f64 {
        match inst
            .get(vehicle_vr(VehicleQuantity::Speed, k), AccessType::Real)
            .unwrap()
        {
            Value::Real(v) => v,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn any_step_runs_the_instants_it_passes() {
        let mut inst = initialized(&[(Param::Vehicles, Value::Integer(10))]);
        let mut sim = FmuSim::new(&Config::open_road(10), 1, 0).unwrap();
        // (t, h, kernel steps the step must run)
        let plan = [
            (0.0, 1.0, 0),
            (1.0, 0.5, 1),
            (1.5, 0.75, 0),
            (2.25, 0.75, 1),
            (3.0, 7.5, 5),
            (10.5, 0.1, 0),
        ];
        for (t, h, steps) in plan {
            let before = inst.sim().unwrap().clone();
            inst.do_step(t, h).unwrap();
            assert_eq!(inst.time(), t + h);
            sim.run(steps);
            assert_eq!(inst.sim().unwrap(), &sim, "doStep({t}, {h})");
            if steps == 0 {
                assert_eq!(
                    inst.sim().unwrap(),
                    &before,
                    "outputs hold between instants"
                );
            }
        }
        assert_eq!(inst.sim().unwrap().steps(), 7);
    }

    #[test]
    fn the_instant_tolerance_is_relative_to_tau() {
        for tau in [1.5, 0.01, 10.0] {
            let mut inst = initialized(&[(Param::TimeGap, Value::Real(tau))]);
            // Within a billionth of a step before the instant: reached.
            inst.do_step(0.0, tau * (1.0 - 1e-10)).unwrap();
            assert_eq!(inst.sim().unwrap().steps(), 1, "tau = {tau}");
            // A hundred-millionth of a step short: not reached.
            let t = inst.time();
            inst.do_step(t, tau * (1.0 - 1e-8)).unwrap();
            assert_eq!(inst.sim().unwrap().steps(), 1, "tau = {tau}");
            // The communication point may differ from the FMU's time by the
            // same tolerance, not more.
            let t = inst.time();
            inst.do_step(t + 1e-10 * tau, tau).unwrap();
            let t = inst.time();
            let e = inst.do_step(t + 1e-8 * tau, tau).unwrap_err();
            assert!(matches!(e, FmuError::CommunicationPoint { .. }), "{e}");
        }
    }

    #[test]
    fn steps_that_do_not_advance_are_refused() {
        for h in [0.0, -1.5, f64::NAN, f64::INFINITY, -0.0] {
            let mut inst = initialized(&[]);
            let e = inst.do_step(0.0, h).unwrap_err();
            assert!(matches!(e, FmuError::StepSize { .. }), "{h}: {e}");
            assert!(
                e.to_string().contains("allowed is a finite step > 0"),
                "{e}"
            );
        }
        let mut inst = Instance::new();
        inst.setup_experiment(1e6, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        let e = inst.do_step(1e6, 1e-11).unwrap_err();
        assert!(matches!(e, FmuError::StepTooSmall { .. }), "{e}");
        assert!(e.to_string().contains("time + step == time"), "{e}");
        // A start time whose ulps are not far below tau is refused up front.
        let mut inst = Instance::new();
        inst.setup_experiment(1e20, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        let e = inst.exit_initialization_mode().unwrap_err();
        assert!(
            e.to_string().starts_with("startTime = 1e20 is too large"),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("(allowed is |startTime| at most 1688849860.26"),
            "{e}"
        );
        // Up to that bound the start time is accepted.
        let mut inst = Instance::new();
        inst.setup_experiment(1.6e9, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(1.6e9, 1.5).unwrap();
        assert_eq!(inst.sim().unwrap().steps(), 1);
        // Far off the FMU's time: refused, whatever the magnitudes.
        let mut inst = Instance::new();
        inst.setup_experiment(1e9, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        let e = inst.do_step(1e9 + 1e3, 1.5).unwrap_err();
        assert!(matches!(e, FmuError::CommunicationPoint { .. }), "{e}");
        inst.phase = Phase::StepComplete;
        inst.do_step(1e9, 1.5).unwrap();
        assert_eq!(inst.sim().unwrap().steps(), 1);
    }

    #[test]
    fn work_per_step_is_bounded() {
        let mut inst = initialized(&[(Param::MaxSteps, Value::Integer(10))]);
        inst.do_step(0.0, 15.0).unwrap();
        let before = inst.clone();
        let e = inst.do_step(15.0, 16.5).unwrap_err();
        assert!(
            e.to_string()
                .contains("needs 11 kernel steps: allowed is at most max_kernel_steps = 10"),
            "{e}"
        );
        assert_eq!(inst, before, "a refused step changes nothing");
        // The default limit refuses 10^19 steps at once, immediately.
        let mut inst = initialized(&[]);
        let e = inst.do_step(0.0, 1.5e19).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("the step to time 1.5e19 needs 10000000000000010000 kernel steps"),
            "{e}"
        );
        assert!(
            e.to_string().contains(&format!(
                "max_kernel_steps = {}",
                variables::DEFAULT_MAX_KERNEL_STEPS
            )),
            "{e}"
        );
        let e = inst.do_step(0.0, f64::MAX).unwrap_err();
        assert!(matches!(e, FmuError::TooManySteps { .. }), "{e}");
        // time_gap has a lower bound, so no short step hides 10^9 kernel steps.
        let mut inst = Instance::new();
        inst.set(Param::TimeGap.index() as u32, Value::Real(1e-9))
            .unwrap();
        inst.enter_initialization_mode().unwrap();
        let e = inst.exit_initialization_mode().unwrap_err();
        assert!(
            e.to_string()
                .starts_with("time_gap = 1e-9 is invalid: allowed is 0.001 to 10"),
            "{e}"
        );
        // A run ends at the kernel's MAX_STEPS, whatever max_kernel_steps allows.
        let mut inst = initialized(&[(Param::MaxSteps, Value::Integer(i32::MAX))]);
        let e = inst
            .do_step(0.0, (stopgo_kernel::MAX_STEPS + 1) as f64 * 1.5)
            .unwrap_err();
        assert!(matches!(e, FmuError::BeyondMaxSteps { .. }), "{e}");
        assert!(
            e.to_string()
                .contains("allowed is at most MAX_STEPS = 100000000"),
            "{e}"
        );
        assert_eq!(inst.sim().unwrap().steps(), 0);
        let mut inst = Instance::new();
        inst.set(Param::MaxSteps.index() as u32, Value::Integer(0))
            .unwrap();
        inst.enter_initialization_mode().unwrap();
        let e = inst.exit_initialization_mode().unwrap_err();
        assert!(
            e.to_string().starts_with("max_kernel_steps = 0 is invalid"),
            "{e}"
        );
    }

    #[test]
    fn steps_stop_at_the_stop_time() {
        let mut inst = Instance::new();
        inst.setup_experiment(10.0, Some(14.5)).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(10.0, 4.0).unwrap();
        inst.do_step(14.0, 0.5).unwrap();
        assert_eq!(inst.time(), 14.5);
        assert_eq!(inst.sim().unwrap().steps(), 3);
        let e = inst.do_step(14.5, 1.5).unwrap_err();
        assert!(matches!(e, FmuError::BeyondStopTime { .. }), "{e}");
        assert!(Instance::new().setup_experiment(f64::NAN, None).is_err());
        let e = Instance::new()
            .setup_experiment(5.0, Some(-1.0))
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "stopTime = -1 is before startTime = 5: allowed is stopTime >= startTime"
        );
    }

    #[test]
    fn the_leader_input_is_sampled_at_the_instants() {
        let leader = variables::LEADER_SPEED_VR;
        let v0 = variables::default_leader_speed();
        let mut open = initialized(&[(Param::Vehicles, Value::Integer(5))]);
        let mut sim = FmuSim::new(&Config::open_road(5), 1, 0).unwrap();
        // Set at an instant (time 0): in force at once.
        open.set(leader, Value::Real(3.0)).unwrap();
        sim.set_leader_speed(3.0).unwrap();
        assert_eq!(speed(&mut open, 0), 3.0);
        open.do_step(0.0, 1.0).unwrap();
        // Set between instants: speed[0] holds until the next instant.
        open.set(leader, Value::Real(4.0)).unwrap();
        assert_eq!(speed(&mut open, 0), 3.0);
        assert_eq!(
            open.get(leader, AccessType::Real).unwrap(),
            Value::Real(4.0)
        );
        open.do_step(1.0, 0.25).unwrap();
        assert_eq!(speed(&mut open, 0), 3.0);
        open.do_step(1.25, 1.0).unwrap();
        sim.step();
        sim.set_leader_speed(4.0).unwrap();
        assert_eq!(open.sim().unwrap(), &sim);
        assert_eq!(speed(&mut open, 0), 4.0);
        open.do_step(2.25, 3.0).unwrap();
        sim.run(2);
        assert_eq!(open.sim().unwrap(), &sim);
        assert_ne!(v0, 4.0);
        // Checked alike on both roads, ignored on the ring.
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            let e = open.set(leader, Value::Real(bad)).unwrap_err();
            assert!(e.to_string().starts_with("leader_speed = "), "{e}");
        }
        let mut ring = initialized(&[(Param::Road, Value::Integer(1))]);
        let before = ring.sim().unwrap().clone();
        ring.set(leader, Value::Real(3.0)).unwrap();
        assert_eq!(ring.sim().unwrap(), &before);
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            let e = ring.set(leader, Value::Real(bad)).unwrap_err();
            assert!(e.to_string().starts_with("leader_speed = "), "{e}");
        }
    }

    #[test]
    fn the_leader_drives_at_the_inputs_start_value() {
        // Whatever initial_spacing is, the leader drives at the declared
        // start of leader_speed until it is set: the start is the value used.
        let v0 = variables::default_leader_speed();
        let mut inst = initialized(&[(Param::InitialSpacing, Value::Real(30.0))]);
        assert_eq!(speed(&mut inst, 0), v0);
        assert_eq!(
            inst.get(variables::LEADER_SPEED_VR, AccessType::Real)
                .unwrap(),
            Value::Real(v0)
        );
        let before = inst.clone();
        inst.set(variables::LEADER_SPEED_VR, Value::Real(v0))
            .unwrap();
        assert_eq!(inst, before);
    }

    #[test]
    fn anticipation_depth_is_checked_only_with_a_mav() {
        let mut ring_of_one = initialized(&[
            (Param::Road, Value::Integer(1)),
            (Param::Vehicles, Value::Integer(1)),
            (Param::RingLength, Value::Real(30.0)),
        ]);
        ring_of_one.do_step(0.0, 15.0).unwrap();
        let _ = initialized(&[(Param::AnticipationDepth, Value::Integer(-4))]);
        let mut inst = Instance::new();
        for (p, v) in [
            (Param::Kind, Value::Integer(VehicleKind::Mav as i32)),
            (Param::Mpr, Value::Real(0.1)),
            (Param::AnticipationDepth, Value::Integer(0)),
        ] {
            inst.set(p.index() as u32, v).unwrap();
        }
        inst.enter_initialization_mode().unwrap();
        let e = inst.exit_initialization_mode().unwrap_err();
        assert!(e.to_string().starts_with("anticipation_depth = 0"), "{e}");
    }

    #[test]
    fn reset_restores_the_start_values() {
        let mut inst = initialized(&[(Param::Sigma, Value::Real(0.5))]);
        inst.do_step(0.0, 3.0).unwrap();
        inst.reset().unwrap();
        assert_eq!(inst, Instance::new());
    }

    #[test]
    fn invalid_parameters_name_the_variable() {
        // Everything that could make a state non-finite over the kernel's
        // MAX_STEPS is refused here (the kernel's Config::validate), naming
        // the field.
        let huge = Value::Real(f64::MAX);
        let cases: [(Param, Value, &str); 12] = [
            (
                Param::InitialSpacing,
                huge.clone(),
                "initial_spacing = 1.7976931348623157e308",
            ),
            (
                Param::FreeFlowSpeed,
                huge.clone(),
                "free_flow_speed = 1.7976931348623157e308",
            ),
            (
                Param::JamSpacing,
                huge.clone(),
                "jam_spacing = 1.7976931348623157e308",
            ),
            (Param::Sigma, huge.clone(), "sigma = 1.7976931348623157e308"),
            (Param::TimeGap, huge, "time_gap = 1.7976931348623157e308"),
            (Param::Vehicles, Value::Integer(401), "vehicles = 401"),
            (Param::Vehicles, Value::Integer(-2), "vehicles = -2"),
            (Param::Sigma, Value::Real(-1.0), "sigma = -1"),
            (Param::Mpr, Value::Real(1.5), "mpr = 1.5"),
            (Param::TimeGap, Value::Real(0.0), "time_gap = 0"),
            (Param::RunIndex, Value::Integer(-1), "run_index = -1"),
            (
                Param::Positions,
                Value::String("4".into()),
                "positions = '4'",
            ),
        ];
        for (p, v, text) in cases {
            let mut inst = Instance::new();
            inst.set(p.index() as u32, v).unwrap();
            inst.enter_initialization_mode().unwrap();
            let e = inst.exit_initialization_mode().unwrap_err();
            assert!(e.to_string().starts_with(text), "{e}");
        }
        // The leader's speed: refused when set, on both roads alike.
        for road in [0, 1] {
            let mut inst = initialized(&[(Param::Road, Value::Integer(road))]);
            let e = inst
                .set(variables::LEADER_SPEED_VR, Value::Real(f64::MAX))
                .unwrap_err();
            assert!(
                e.to_string()
                    .starts_with("leader_speed = 1.7976931348623157e308 is invalid"),
                "{e}"
            );
        }
        let mut inst = Instance::new();
        let e = inst
            .set(Param::Road.index() as u32, Value::Integer(5))
            .unwrap_err();
        assert!(e.to_string().starts_with("road = 5 is invalid"), "{e}");
    }

    #[test]
    fn the_seed_is_sixty_four_bits() {
        let mut p = Parameters::default();
        p.set(Param::SeedHi, Value::Integer(-1)).unwrap();
        p.set(Param::SeedLo, Value::Integer(i32::MIN)).unwrap();
        assert_eq!(p.seed(), 0xFFFF_FFFF_8000_0000);
    }

    #[test]
    fn phase_masks_follow_the_standard() {
        let inst = Instance::new();
        assert!(inst.check_phase("fmi2DoStep", allowed::DO_STEP).is_err());
        assert!(inst.check_phase("fmi2GetReal", allowed::GET).is_err());
        assert!(inst.check_phase("fmi2SetReal", allowed::SET).is_ok());
        let mut inst = initialized(&[]);
        assert!(inst.check_phase("fmi2DoStep", allowed::DO_STEP).is_ok());
        assert!(
            inst.check_phase("fmi2SetupExperiment", allowed::SETUP_EXPERIMENT)
                .is_err()
        );
        inst.fail();
        assert!(inst.check_phase("fmi2DoStep", allowed::DO_STEP).is_err());
        assert!(inst.check_phase("fmi2GetReal", allowed::GET).is_ok());
        assert!(inst.check_phase("fmi2Reset", allowed::RESET).is_ok());
        inst.fail_fatally();
        assert!(inst.check_phase("fmi2Reset", allowed::RESET).is_err());
        assert!(
            inst.check_phase("fmi2FreeInstance", allowed::FREE_INSTANCE)
                .is_ok()
        );
    }
}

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

use crate::error::FmuError;
use crate::variables::{
    self, AccessType, Binding, CAPACITY, Causality, Output, Param, Value, ValueType, Variable,
    VehicleQuantity,
};
use stopgo_kernel::{
    Config, Field, Fleet, GroupAggregation, Params, Placement, Road, Sim, VehicleKind,
};

/// The kernel instance of the FMU.
pub type FmuSim = Sim<CAPACITY>;

/// Relative tolerance for "a whole multiple of tau" (the kernel's) and for
/// matching the current communication point with the FMU's time.
pub use stopgo_kernel::STEP_TOLERANCE;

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
    /// access type. Enumeration values outside the items are refused here;
    /// everything else is checked when a simulation is built.
    pub fn set(&mut self, param: Param, value: Value) -> Result<(), FmuError> {
        let var = variables::parameter(param);
        if let (ValueType::Enumeration(ty), Value::Integer(v)) = (var.value_type, &value)
            && !ty.contains(*v)
        {
            return Err(FmuError::InvalidParameter {
                name: var.name.clone(),
                value: v.to_string(),
                allowed: ty
                    .items
                    .iter()
                    .map(|(n, v, _)| format!("{v} ({n})"))
                    .collect::<Vec<_>>()
                    .join(", "),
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

    fn boolean(&self, p: Param) -> bool {
        match self.get(p) {
            Value::Boolean(v) => *v,
            other => unreachable!("{p:?} holds {other:?}"),
        }
    }

    fn string(&self, p: Param) -> &str {
        match self.get(p) {
            Value::String(v) => v,
            other => unreachable!("{p:?} holds {other:?}"),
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

    /// The explicit placement indices, if placement is explicit.
    fn positions(&self) -> Result<Option<Vec<usize>>, FmuError> {
        let text = self.string(Param::Positions);
        let explicit = self.integer(Param::Placement) == 3;
        let invalid = |allowed: &str| FmuError::InvalidParameter {
            name: Field::Positions.name().to_owned(),
            value: format!("'{text}'"),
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
    /// [`Sim::new`], so the FMU refuses exactly what the CLI refuses).
    pub fn build_sim(&self) -> Result<Box<FmuSim>, FmuError> {
        let positions = self.positions()?;
        let vehicles = self.integer(Param::Vehicles);
        let vehicles = usize::try_from(vehicles).map_err(|_| FmuError::InvalidParameter {
            name: Field::Vehicles.name().to_owned(),
            value: vehicles.to_string(),
            allowed: format!("1 to {CAPACITY}"),
        })?;
        let depth = self.integer(Param::AnticipationDepth);
        let anticipation_depth =
            usize::try_from(depth).map_err(|_| FmuError::InvalidParameter {
                name: Field::AnticipationDepth.name().to_owned(),
                value: depth.to_string(),
                allowed: format!("1 to {}", stopgo_kernel::MAX_ANTICIPATION_DEPTH),
            })?;
        // `set` admits only the items of each enumeration, so the fallback
        // arms below are never taken.
        let road = match self.integer(Param::Road) {
            0 => Road::Open {
                initial_spacing: self.real(Param::InitialSpacing),
            },
            _ => Road::Ring {
                length: self.real(Param::RingLength),
            },
        };
        let kind =
            VehicleKind::from_code(self.integer(Param::Kind) as u8).unwrap_or(VehicleKind::Hv);
        let placement = match (self.integer(Param::Placement), &positions) {
            (_, Some(indices)) => Placement::Explicit(indices),
            (1, None) => Placement::Even,
            (2, None) => Placement::Block,
            _ => Placement::Random,
        };
        let config = Config {
            road,
            vehicles,
            params: Params {
                free_flow_speed: self.real(Param::FreeFlowSpeed),
                jam_spacing: self.real(Param::JamSpacing),
                time_gap: self.real(Param::TimeGap),
                sigma: stopgo_kernel::Sigma::constant(self.real(Param::Sigma)),
                guard: stopgo_kernel::GuardMode::from_bool(self.boolean(Param::Guard)),
                min_spacing: self.real(Param::MinSpacing),
                anticipation_depth,
                group_aggregation: match self.integer(Param::GroupAggregation) {
                    1 => GroupAggregation::Min,
                    _ => GroupAggregation::Mean,
                },
            },
            fleet: Fleet {
                kind,
                mpr: self.real(Param::Mpr),
                placement,
            },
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
    /// The `leader_speed` input, once set (it is also in the simulation,
    /// on the open road); until then the leader keeps the kernel's initial
    /// speed V(s0).
    pub(crate) leader_speed: Option<f64>,
    pub(crate) start_time: f64,
    pub(crate) stop_time: Option<f64>,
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
    /// A freshly instantiated FMU: parameters at their start values.
    pub fn new() -> Self {
        Self {
            phase: Phase::Instantiated,
            parameters: Parameters::default(),
            leader_speed: None,
            start_time: 0.0,
            stop_time: None,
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

    /// The FMU's time: `start + steps * tau`, never a running sum.
    pub fn time(&self) -> f64 {
        match &self.sim {
            Some(sim) if self.phase != Phase::InitializationMode => {
                self.start_time + sim.steps() as f64 * sim.params().time_gap
            }
            _ => self.start_time,
        }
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
        if let Some(stop) = stop_time
            && !(stop.is_finite() && stop >= start_time)
        {
            return Err(FmuError::InvalidTime {
                what: "stopTime",
                value: stop,
            });
        }
        self.start_time = start_time;
        self.stop_time = stop_time;
        Ok(())
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), FmuError> {
        self.phase = Phase::InitializationMode;
        Ok(())
    }

    /// fmi2ExitInitializationMode: validates every parameter by building the
    /// kernel simulation, and checks the leader input.
    pub fn exit_initialization_mode(&mut self) -> Result<(), FmuError> {
        self.current_sim()?;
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
            if let (Some(v), Road::Open { .. }) = (self.leader_speed, sim.road()) {
                sim.set_leader_speed(v)?;
            }
            self.sim = Some(sim);
        }
        match &self.sim {
            Some(sim) => Ok(sim),
            None => unreachable!("built above"),
        }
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
        let var = Self::lookup(vr, access)?;
        match var.binding {
            Binding::Parameter(p) => Ok(self.parameters.get(p).clone()),
            Binding::LeaderSpeed => Ok(Value::Real(self.leader_speed_value())),
            Binding::Output(output) => Ok(read_output(self.current_sim()?, output)),
            Binding::Vehicle(quantity, vehicle) => {
                Ok(read_vehicle(self.current_sim()?, quantity, vehicle))
            }
        }
    }

    /// Writes the variable with value reference `vr` (the access type of
    /// `value` selects the set function).
    pub fn set(&mut self, vr: u32, value: Value) -> Result<(), FmuError> {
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
                    "it is a fixed parameter and the FMU is initialized (fmi2Reset first)",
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
            (Binding::LeaderSpeed, Value::Real(v)) => {
                match self.sim.as_deref_mut() {
                    // Initialized: the leader drives at v from now on, so
                    // speed[0] reads v back at once (as the CLI's constant
                    // leader_speed is in force from time 0).
                    Some(sim) if self.phase == Phase::StepComplete => {
                        if let Road::Open { .. } = sim.road() {
                            sim.set_leader_speed(v)?;
                        }
                    }
                    // Before: checked and applied when the simulation is built.
                    _ => self.sim = None,
                }
                self.leader_speed = Some(v);
            }
            (binding, value) => unreachable!("{binding:?} cannot take {value:?}"),
        }
        Ok(())
    }

    fn is_open_road(&self) -> bool {
        matches!(self.sim.as_ref().map(|s| s.road()), Some(Road::Open { .. }))
    }

    /// The value of the leader_speed input: as set, or the speed the
    /// leader drives without it.
    fn leader_speed_value(&self) -> f64 {
        match (self.leader_speed, &self.sim) {
            (Some(v), _) => v,
            (None, Some(sim)) if self.is_open_road() => sim.leader_speed(),
            (None, _) => match &variables::by_value_reference(variables::LEADER_SPEED_VR)
                .and_then(|v| v.start.clone())
            {
                Some(Value::Real(v)) => *v,
                _ => unreachable!("leader_speed has a Real start"),
            },
        }
    }

    /// fmi2DoStep: `communication_step / tau` calls of the kernel's
    /// `Sim::step`; the leader input in force is held over all of them.
    pub fn do_step(
        &mut self,
        current_communication_point: f64,
        communication_step: f64,
    ) -> Result<(), FmuError> {
        let now = self.time();
        let Some(sim) = self.sim.as_deref_mut() else {
            unreachable!("a simulation exists in stepComplete")
        };
        let tau = sim.params().time_gap;
        let on_time =
            (current_communication_point - now).abs() <= STEP_TOLERANCE * tau.max(now.abs());
        if !on_time {
            return Err(FmuError::CommunicationPoint {
                given: current_communication_point,
                expected: now,
            });
        }
        let steps = whole_steps(communication_step, tau)?;
        let end = self.start_time + (sim.steps() + steps) as f64 * tau;
        if let Some(stop) = self.stop_time
            && end > stop + STEP_TOLERANCE * tau.max(stop.abs())
        {
            return Err(FmuError::BeyondStopTime { end, stop });
        }
        for _ in 0..steps {
            sim.step();
        }
        Ok(())
    }
}

/// The number of steps of `tau` in `step`, if it is a whole multiple (at
/// least one) within [`STEP_TOLERANCE`]: the kernel's
/// [`stopgo_kernel::whole_steps`].
pub fn whole_steps(step: f64, tau: f64) -> Result<u64, FmuError> {
    stopgo_kernel::whole_steps(step, tau).ok_or(FmuError::StepSize { step, tau })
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
                if other != var.value_type.access() {
                    assert!(matches!(
                        inst.get(var.value_reference, other),
                        Err(FmuError::WrongType { .. })
                    ));
                }
            }
        }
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

    #[test]
    fn step_sizes_must_be_whole_multiples_of_tau() {
        assert_eq!(whole_steps(1.5, 1.5).unwrap(), 1);
        assert!(whole_steps(0.0, 1.5).is_err());
        assert_eq!(whole_steps(4.5 + 1e-12, 1.5).unwrap(), 3);
        assert!(whole_steps(1.0, 1.5).is_err());
        assert!(whole_steps(-1.5, 1.5).is_err());
        assert!(whole_steps(f64::NAN, 1.5).is_err());
        assert!(whole_steps(f64::INFINITY, 1.5).is_err());
        let mut inst = initialized(&[]);
        let e = inst.do_step(0.0, 1.0).unwrap_err();
        assert!(e.to_string().contains("time_gap = 1.5"), "{e}");
        let e = inst.do_step(3.0, 1.5).unwrap_err();
        assert!(matches!(e, FmuError::CommunicationPoint { .. }));
    }

    #[test]
    fn steps_stop_at_the_stop_time() {
        let mut inst = Instance::new();
        inst.setup_experiment(10.0, Some(14.5)).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(10.0, 4.5).unwrap();
        assert_eq!(inst.time(), 14.5);
        let e = inst.do_step(14.5, 1.5).unwrap_err();
        assert!(matches!(e, FmuError::BeyondStopTime { .. }), "{e}");
        assert!(Instance::new().setup_experiment(f64::NAN, None).is_err());
        assert!(Instance::new().setup_experiment(5.0, Some(4.0)).is_err());
    }

    #[test]
    fn the_leader_input_drives_the_open_road_and_is_ignored_on_the_ring() {
        let leader = variables::LEADER_SPEED_VR;
        let mut open = initialized(&[(Param::Vehicles, Value::Integer(5))]);
        open.set(leader, Value::Real(3.0)).unwrap();
        open.do_step(0.0, 1.5).unwrap();
        assert_eq!(open.sim().unwrap().leader_speed(), 3.0);
        assert_eq!(
            open.get(vehicle_vr(VehicleQuantity::Speed, 0), AccessType::Real)
                .unwrap(),
            Value::Real(3.0)
        );
        assert!(open.set(leader, Value::Real(f64::NAN)).is_err());

        let mut ring = initialized(&[(Param::Road, Value::Integer(1))]);
        let before = ring.sim().unwrap().clone();
        ring.set(leader, Value::Real(3.0)).unwrap();
        assert_eq!(ring.sim().unwrap(), &before);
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
        let cases: [(Param, Value, &str); 8] = [
            (Param::Vehicles, Value::Integer(401), "vehicles = 401"),
            (Param::Vehicles, Value::Integer(-2), "vehicles = -2"),
            (Param::Sigma, Value::Real(-1.0), "sigma = -1"),
            (Param::Mpr, Value::Real(1.5), "mpr = 1.5"),
            (Param::TimeGap, Value::Real(0.0), "time_gap = 0"),
            (Param::RunIndex, Value::Integer(-1), "run_index = -1"),
            (
                Param::AnticipationDepth,
                Value::Integer(0),
                "anticipation_depth = 0",
            ),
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

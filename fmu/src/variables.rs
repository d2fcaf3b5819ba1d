//! The FMU's variables, declared once.
//!
//! [`variables`] is the one table of everything the FMU exposes: name, value
//! reference, type, causality, variability, initial, start, unit and
//! description, plus the [`Binding`] that says which part of the instance a
//! variable reads or writes. The get/set dispatch of
//! [`Instance`](crate::Instance) looks variables up here, the instance's
//! parameters start from the start values here, and
//! [`model_description_xml`](crate::model_description_xml) writes
//! `modelDescription.xml` from here, so the three cannot drift apart (the
//! tests check that they agree).
//!
//! Value references come in blocks so that adding a variable to one block
//! leaves every other reference unchanged: parameters from 0, the input at
//! 100, scalar outputs from 200, and per-vehicle arrays at
//! `1000 * (quantity + 1) + vehicle`.

use std::sync::LazyLock;
use stopgo_kernel::{
    Config, Field, Fleet, GroupAggregation, GuardMode, MAX_SIGMA_POINTS, Params, Placement, Road,
    VehicleKind,
};

/// Vehicles the FMU can simulate (followers on the open road, all vehicles on
/// the ring); the kernel instance is `Sim<CAPACITY>`.
pub const CAPACITY: usize = 400;

/// Vehicle numbers of the per-vehicle arrays: `0..=CAPACITY` (docs/model.md §1
/// numbering: on the open road 0 is the leader and followers are `1..=N`; on
/// the ring vehicles are `0..N`).
pub const VEHICLE_SLOTS: usize = CAPACITY + 1;

/// A choice parameter's value, coded as an FMI Integer.
///
/// libcosim and Ecos ignore FMI Enumeration variables, so every choice (road,
/// kind, placement, group aggregation) is an `Integer` with `min`, `max` and a
/// description that lists the codes. Each code list below holds the kernel's
/// own value for each item, and the code is taken from that value, so
/// reordering a list cannot remap a code.
pub trait Coded: Copy + PartialEq + std::fmt::Debug + 'static {
    /// The Integer code of this value.
    fn code(self) -> i32;
}

impl Coded for VehicleKind {
    fn code(self) -> i32 {
        i32::from(self as u8)
    }
}

impl Coded for GuardMode {
    fn code(self) -> i32 {
        i32::from(GuardMode::code(self))
    }
}

impl Coded for GroupAggregation {
    fn code(self) -> i32 {
        i32::from(self as u8)
    }
}

/// The road of the FMU's `road` parameter (the kernel's [`stopgo_kernel::Road`]
/// carries its length, so the choice alone needs its own type).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum RoadChoice {
    /// Open road behind an exogenous leader.
    Open = 0,
    /// Ring road.
    Ring = 1,
}

impl Coded for RoadChoice {
    fn code(self) -> i32 {
        i32::from(self as u8)
    }
}

/// The placement of the FMU's `placement` parameter (the kernel's
/// [`Placement::Explicit`](stopgo_kernel::Placement) carries the indices,
/// which come from the `positions` parameter).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum PlacementChoice {
    /// Uniform without replacement.
    Random = 0,
    /// Evenly spread.
    Even = 1,
    /// One centred block.
    Block = 2,
    /// The indices in `positions`.
    Explicit = 3,
}

impl Coded for PlacementChoice {
    fn code(self) -> i32 {
        i32::from(self as u8)
    }
}

/// One item of a code list: name, value, description.
pub type CodeItem<T> = (&'static str, T, &'static str);

/// The value with `code` in `items`.
pub fn decode_choice<T: Coded>(items: &[CodeItem<T>], code: i32) -> Option<T> {
    items
        .iter()
        .find(|(_, v, _)| v.code() == code)
        .map(|&(_, v, _)| v)
}

/// Road codes.
pub const ROAD_CODES: &[CodeItem<RoadChoice>] = &[
    (
        "open",
        RoadChoice::Open,
        "open road behind an exogenous leader (vehicle 0)",
    ),
    ("ring", RoadChoice::Ring, "ring road of length ring_length"),
];

/// The seven vehicle kinds; names are the kernel's `VehicleKind::name`
/// (checked by a test).
pub const KIND_CODES: &[CodeItem<VehicleKind>] = &[
    ("HV", VehicleKind::Hv, "human-driven: own spacing, noisy"),
    ("AV", VehicleKind::Av, "automated: own spacing, no noise"),
    (
        "MAV",
        VehicleKind::Mav,
        "multi-anticipation automated: mean of own and leaders' spacings",
    ),
    (
        "PCV",
        VehicleKind::Pcv,
        "partially connected: V2V group spacing, noisy",
    ),
    (
        "PCAV",
        VehicleKind::Pcav,
        "partially connected and automated",
    ),
    (
        "FCV",
        VehicleKind::Fcv,
        "fully connected: mean spacing of the road, noisy",
    ),
    ("FCAV", VehicleKind::Fcav, "fully connected and automated"),
];

/// Placement of the intelligent vehicles (docs/model.md §6).
pub const PLACEMENT_CODES: &[CodeItem<PlacementChoice>] = &[
    (
        "random",
        PlacementChoice::Random,
        "uniform without replacement, from the run's placement stream",
    ),
    ("even", PlacementChoice::Even, "evenly spread"),
    (
        "block",
        PlacementChoice::Block,
        "one consecutive block, centred",
    ),
    (
        "explicit",
        PlacementChoice::Explicit,
        "the vehicle indices in the positions parameter (mpr ignored)",
    ),
];

/// Aggregation of the partially connected group's spacings.
pub const GROUP_AGGREGATION_CODES: &[CodeItem<GroupAggregation>] = &[
    (
        "mean",
        GroupAggregation::Mean,
        "mean spacing of the group (the paper's PCV/PCAV)",
    ),
    (
        "min",
        GroupAggregation::Min,
        "minimum spacing of the group (cautious variant)",
    ),
];

/// The collision guard's modes (docs/model.md §2.1).
pub const GUARD_CODES: &[CodeItem<GuardMode>] = &[
    (
        "exact",
        GuardMode::Exact,
        "the least intervention that keeps every spacing at least min_spacing, from the \
         leader's final new speed",
    ),
    (
        "conservative",
        GuardMode::Conservative,
        "no vehicle passes the point min_spacing behind where its leader was",
    ),
    (
        "off",
        GuardMode::Off,
        "the literal formulas; overlaps are counted",
    ),
];

/// The codes of a choice parameter, as the variable table and
/// `modelDescription.xml` show them: (name, code, description).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Codes {
    /// The items in code order.
    pub items: Vec<(&'static str, i32, &'static str)>,
}

impl Codes {
    fn of<T: Coded>(items: &[CodeItem<T>]) -> Self {
        let mut items: Vec<_> = items.iter().map(|&(n, v, d)| (n, v.code(), d)).collect();
        items.sort_by_key(|&(_, c, _)| c);
        Self { items }
    }

    /// Whether `code` is one of the items.
    pub fn contains(&self, code: i32) -> bool {
        self.items.iter().any(|&(_, c, _)| c == code)
    }

    /// The smallest code.
    pub fn min(&self) -> i32 {
        self.items.first().map_or(0, |&(_, c, _)| c)
    }

    /// The largest code.
    pub fn max(&self) -> i32 {
        self.items.last().map_or(0, |&(_, c, _)| c)
    }

    /// `"0 = open, 1 = ring"`.
    pub fn listing(&self) -> String {
        self.items
            .iter()
            .map(|(n, c, _)| format!("{c} = {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The FMI type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueType {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`.
    String,
}

/// The four access types of the FMI 2.0 get/set functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccessType {
    /// `fmi2GetReal` / `fmi2SetReal`.
    Real,
    /// `fmi2GetInteger` / `fmi2SetInteger` (also enumerations).
    Integer,
    /// `fmi2GetBoolean` / `fmi2SetBoolean`.
    Boolean,
    /// `fmi2GetString` / `fmi2SetString`.
    String,
}

impl AccessType {
    /// The FMI name of the type (`"Real"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
        }
    }
}

impl ValueType {
    /// Which get/set functions reach a variable of this type.
    pub const fn access(self) -> AccessType {
        match self {
            Self::Real => AccessType::Real,
            Self::Integer => AccessType::Integer,
            Self::Boolean => AccessType::Boolean,
            Self::String => AccessType::String,
        }
    }
}

/// FMI 2.0 causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// Set by the importer before initialization.
    Parameter,
    /// Computed by the FMU from the parameters during initialization.
    CalculatedParameter,
    /// Set by the importer at any communication point.
    Input,
    /// Computed by the FMU.
    Output,
}

impl Causality {
    /// The attribute value in `modelDescription.xml`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Parameter => "parameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::Input => "input",
            Self::Output => "output",
        }
    }
}

/// FMI 2.0 variability (the ones this FMU uses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// Fixed after initialization.
    Fixed,
    /// Changes only at communication points.
    Discrete,
    /// May change at any time (the input: a speed signal).
    Continuous,
}

impl Variability {
    /// The attribute value in `modelDescription.xml`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Discrete => "discrete",
            Self::Continuous => "continuous",
        }
    }
}

/// FMI 2.0 `initial` attribute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    /// The start value is the value.
    Exact,
    /// The FMU computes the value during initialization.
    Calculated,
}

impl Initial {
    /// The attribute value in `modelDescription.xml`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Calculated => "calculated",
        }
    }
}

/// A value of one of the four access types.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A Real.
    Real(f64),
    /// An Integer or enumeration value.
    Integer(i32),
    /// A Boolean.
    Boolean(bool),
    /// A String.
    String(String),
}

impl Value {
    /// The access type of the value.
    pub const fn access(&self) -> AccessType {
        match self {
            Self::Real(_) => AccessType::Real,
            Self::Integer(_) => AccessType::Integer,
            Self::Boolean(_) => AccessType::Boolean,
            Self::String(_) => AccessType::String,
        }
    }
}

/// The parameters, one per scenario field (docs/model.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Param {
    /// Open road or ring.
    Road,
    /// Number of simulated vehicles.
    Vehicles,
    /// Ring length.
    RingLength,
    /// Open-road initial spacing.
    InitialSpacing,
    /// The intelligent kind.
    Kind,
    /// Market penetration rate.
    Mpr,
    /// Placement of the intelligent vehicles.
    Placement,
    /// Explicit placement indices.
    Positions,
    /// MAV anticipation depth.
    AnticipationDepth,
    /// Partial-group aggregation.
    GroupAggregation,
    /// Noise intensity.
    Sigma,
    /// Free-flow speed.
    FreeFlowSpeed,
    /// Jam spacing.
    JamSpacing,
    /// Time gap (and step).
    TimeGap,
    /// Collision guard on or off.
    Guard,
    /// Guard distance.
    MinSpacing,
    /// High 32 bits of the master seed.
    SeedHi,
    /// Low 32 bits of the master seed.
    SeedLo,
    /// Run index within a batch.
    RunIndex,
    /// First step of the metric window.
    WarmupSteps,
    /// Most kernel steps one fmi2DoStep or fmi3DoStep may take.
    MaxSteps,
    /// Points of the sigma(v) table in use (0: the constant `sigma`).
    SigmaPoints,
    /// Speed of point `k` of the sigma(v) table.
    SigmaSpeed(u8),
    /// Noise intensity of point `k` of the sigma(v) table.
    SigmaValue(u8),
}

/// The parameters that are not part of the sigma(v) table, in table order.
const SCALAR_PARAMS: [Param; 22] = [
    Param::Road,
    Param::Vehicles,
    Param::RingLength,
    Param::InitialSpacing,
    Param::Kind,
    Param::Mpr,
    Param::Placement,
    Param::Positions,
    Param::AnticipationDepth,
    Param::GroupAggregation,
    Param::Sigma,
    Param::FreeFlowSpeed,
    Param::JamSpacing,
    Param::TimeGap,
    Param::Guard,
    Param::MinSpacing,
    Param::SeedHi,
    Param::SeedLo,
    Param::RunIndex,
    Param::WarmupSteps,
    Param::MaxSteps,
    Param::SigmaPoints,
];

/// Number of parameters: the scalar ones, then a speed and a sigma for
/// each of the kernel's `MAX_SIGMA_POINTS` table points.
pub const PARAM_COUNT: usize = SCALAR_PARAMS.len() + 2 * MAX_SIGMA_POINTS;

impl Param {
    /// Every parameter, in table order (its value reference is its
    /// position); `Param::ALL[p.index()] == p`.
    pub const ALL: [Self; PARAM_COUNT] = {
        let mut all = [Self::Road; PARAM_COUNT];
        let mut i = 0;
        while i < SCALAR_PARAMS.len() {
            all[i] = SCALAR_PARAMS[i];
            i += 1;
        }
        let mut k = 0;
        while k < MAX_SIGMA_POINTS {
            all[SCALAR_PARAMS.len() + 2 * k] = Self::SigmaSpeed(k as u8);
            all[SCALAR_PARAMS.len() + 2 * k + 1] = Self::SigmaValue(k as u8);
            k += 1;
        }
        all
    };

    /// Position of the parameter in [`Param::ALL`] (and its value reference).
    pub fn index(self) -> usize {
        match self {
            Self::SigmaSpeed(k) => SCALAR_PARAMS.len() + 2 * usize::from(k),
            Self::SigmaValue(k) => SCALAR_PARAMS.len() + 2 * usize::from(k) + 1,
            scalar => match SCALAR_PARAMS.iter().position(|&p| p == scalar) {
                Some(i) => i,
                None => unreachable!("every other parameter is scalar"),
            },
        }
    }
}

/// The scalar outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// Mean speed across the simulated vehicles now.
    MeanSpeed,
    /// Cross-vehicle population standard deviation of speed now.
    SpeedSpread,
    /// Smallest spacing seen in any state so far.
    SmallestSpacing,
    /// Fraction of vehicles standing still now.
    StoppedNow,
    /// Fraction of vehicle-steps so far that ended stopped.
    StoppedFraction,
    /// Collision-guard activations so far.
    GuardActivations,
    /// Overlaps detected so far.
    Overlaps,
    /// Steps of tau taken since initialization.
    Steps,
    /// Fallbacks of the exact guard so far.
    GuardFallbacks,
    /// Wave speed estimate so far.
    WaveSpeed,
    /// Front pairs behind the wave speed estimate.
    WaveSamples,
    /// The open-road leader's position.
    LeaderPosition,
    /// The open-road leader's speed in force.
    LeaderSpeedNow,
}

/// The per-vehicle arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VehicleQuantity {
    /// Position, m.
    Position,
    /// Speed, m/s.
    Speed,
    /// Spacing to the vehicle ahead, m.
    Spacing,
    /// Speed standard deviation over the metric window, m/s.
    SpeedStd,
    /// Kind code.
    Kind,
}

impl VehicleQuantity {
    /// Every array, in value-reference block order.
    pub const ALL: [Self; 5] = [
        Self::Position,
        Self::Speed,
        Self::Spacing,
        Self::SpeedStd,
        Self::Kind,
    ];
}

/// What part of the instance a variable reads or writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    /// A parameter.
    Parameter(Param),
    /// The open-road leader's speed input.
    LeaderSpeed,
    /// A scalar output.
    Output(Output),
    /// Element `vehicle` of a per-vehicle array.
    Vehicle(VehicleQuantity, usize),
}

/// One declared variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Name (structured naming convention).
    pub name: String,
    /// Value reference, unique across all types.
    pub value_reference: u32,
    /// FMI type.
    pub value_type: ValueType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// `initial`, where the standard allows one.
    pub initial: Option<Initial>,
    /// Start value (parameters and the input).
    pub start: Option<Value>,
    /// Unit, for Reals.
    pub unit: Option<&'static str>,
    /// The codes of a choice parameter (an Integer with `min` and `max`).
    pub codes: Option<Codes>,
    /// Description.
    pub description: String,
    /// What it reads or writes.
    pub binding: Binding,
}

/// Value reference of the `leader_speed` input.
pub const LEADER_SPEED_VR: u32 = 100;
/// First value reference of the scalar outputs.
pub const OUTPUT_VR_BASE: u32 = 200;
/// Block size of the per-vehicle arrays' value references.
pub const VEHICLE_VR_BLOCK: u32 = 1000;

/// The value reference of element `vehicle` of a per-vehicle array.
pub const fn vehicle_vr(quantity: VehicleQuantity, vehicle: usize) -> u32 {
    VEHICLE_VR_BLOCK * (quantity as u32 + 1) + vehicle as u32
}

/// The whole table, sorted by value reference.
pub fn variables() -> &'static [Variable] {
    &TABLE
}

/// The variable with value reference `vr`.
pub fn by_value_reference(vr: u32) -> Option<&'static Variable> {
    TABLE
        .binary_search_by_key(&vr, |v| v.value_reference)
        .ok()
        .map(|i| &TABLE[i])
}

/// The declaration of a parameter.
pub fn parameter(param: Param) -> &'static Variable {
    &TABLE[param.index()]
}

static TABLE: LazyLock<Vec<Variable>> = LazyLock::new(build_table);

fn parameter_variable(
    param: Param,
    name: &str,
    value_type: ValueType,
    start: Value,
    unit: Option<&'static str>,
    description: &str,
) -> Variable {
    Variable {
        name: name.to_owned(),
        value_reference: param.index() as u32,
        value_type,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        start: Some(start),
        unit,
        codes: None,
        description: description.to_owned(),
        binding: Binding::Parameter(param),
    }
}

/// A choice parameter: an Integer whose description lists its codes.
fn choice_variable<T: Coded>(
    param: Param,
    name: &str,
    items: &[CodeItem<T>],
    start: T,
    description: &str,
) -> Variable {
    let codes = Codes::of(items);
    let description = format!("{description}; codes: {}", codes.listing());
    Variable {
        codes: Some(codes),
        ..parameter_variable(
            param,
            name,
            ValueType::Integer,
            Value::Integer(start.code()),
            None,
            &description,
        )
    }
}

/// Default number of vehicles: the CLI's default (a root-package test checks
/// every FMU default against the CLI's).
pub const DEFAULT_VEHICLES: i32 = 100;
/// Default ring length, m: the CLI's default.
pub const DEFAULT_RING_LENGTH: f64 = 2500.0;
/// Default master seed: the CLI's default.
pub const DEFAULT_SEED: u64 = 1;
/// Default of `max_kernel_steps`: the most kernel steps one `fmi2DoStep` may
/// take (10^7 steps of a 400-vehicle road are a few seconds of work).
pub const DEFAULT_MAX_KERNEL_STEPS: i32 = 10_000_000;

/// The kernel's default noise intensity (a constant), m/s.
pub fn default_sigma() -> f64 {
    match Params::default().sigma.constant_value() {
        Some(v) => v,
        None => unreachable!("the kernel's default sigma is a constant"),
    }
}

/// Start value of `sigma_speed[k]`: `2 k` m/s, strictly increasing, so that
/// any number of points is a valid table before it is set.
pub fn default_sigma_speed(k: usize) -> f64 {
    2.0 * k as f64
}

/// The road the kernel defaults to, as a choice.
fn default_road() -> (RoadChoice, f64) {
    match Road::default() {
        Road::Open { initial_spacing } => (RoadChoice::Open, initial_spacing),
        Road::Ring { length } => (RoadChoice::Ring, length),
    }
}

/// The open road's initial spacing the kernel defaults to, m.
pub fn default_initial_spacing() -> f64 {
    match Road::default() {
        Road::Open { initial_spacing } => initial_spacing,
        Road::Ring { .. } => unreachable!("the kernel's default road is open"),
    }
}

/// The start value of `leader_speed`: the speed the kernel gives the leader
/// for the default initial spacing, `V(s0)` clipped at 0 (9.667 m/s).
pub fn default_leader_speed() -> f64 {
    Params::default()
        .equilibrium_speed(default_initial_spacing())
        .max(0.0)
}

fn build_table() -> Vec<Variable> {
    use Param as P;
    use ValueType as T;
    let d = Params::default();
    let fleet = Fleet::default();
    let config = Config::default();
    let real = T::Real;
    let int = T::Integer;
    let placement = match fleet.placement {
        Placement::Random => PlacementChoice::Random,
        Placement::Even => PlacementChoice::Even,
        Placement::Block => PlacementChoice::Block,
        Placement::Explicit(_) => PlacementChoice::Explicit,
    };
    let seed_half = |bits: u64| Value::Integer(bits as u32 as i32);
    let mut table = vec![
        choice_variable(
            P::Road,
            "road",
            ROAD_CODES,
            default_road().0,
            "open road behind an exogenous leader, or ring",
        ),
        parameter_variable(
            P::Vehicles,
            Field::Vehicles.name(),
            int,
            Value::Integer(DEFAULT_VEHICLES),
            None,
            &format!(
                "simulated vehicles N: followers on the open road (the leader is extra), all \
                 vehicles on the ring; 1 to {CAPACITY}"
            ),
        ),
        parameter_variable(
            P::RingLength,
            Field::RingLength.name(),
            real,
            Value::Real(DEFAULT_RING_LENGTH),
            Some("m"),
            "ring length L (ring only); vehicles start L/N apart at speed V(L/N)",
        ),
        parameter_variable(
            P::InitialSpacing,
            Field::InitialSpacing.name(),
            real,
            Value::Real(default_initial_spacing()),
            Some("m"),
            "initial spacing s0 (open road only); followers start at V(s0) (the leader drives \
             at the leader_speed input, whose start value is V(22 m))",
        ),
        choice_variable(
            P::Kind,
            "kind",
            KIND_CODES,
            fleet.kind,
            "the intelligent kind placed at market penetration rate mpr (HV: all human-driven)",
        ),
        parameter_variable(
            P::Mpr,
            Field::Mpr.name(),
            real,
            Value::Real(fleet.mpr),
            None,
            "market penetration rate p in [0, 1]: round(p N) vehicles are of the intelligent kind",
        ),
        choice_variable(
            P::Placement,
            "placement",
            PLACEMENT_CODES,
            placement,
            "where the intelligent vehicles go",
        ),
        parameter_variable(
            P::Positions,
            Field::Positions.name(),
            T::String,
            Value::String(String::new()),
            None,
            "explicit placement: vehicle indices separated by commas or spaces (followers \
             1..N on the open road, vehicles 0..N-1 on the ring); only with placement = explicit",
        ),
        parameter_variable(
            P::AnticipationDepth,
            Field::AnticipationDepth.name(),
            int,
            Value::Integer(d.anticipation_depth as i32),
            None,
            "multi-anticipation depth k of MAVs: own spacing and k-1 leaders' (1 makes a MAV an \
             AV); checked only when the road has a MAV",
        ),
        choice_variable(
            P::GroupAggregation,
            "group_aggregation",
            GROUP_AGGREGATION_CODES,
            d.group_aggregation,
            "how the partially connected group aggregates its spacings",
        ),
        parameter_variable(
            P::Sigma,
            Field::Sigma.name(),
            real,
            Value::Real(default_sigma()),
            Some("m/s"),
            "perception noise intensity sigma of the noisy kinds, constant (used when \
             sigma_points = 0)",
        ),
        parameter_variable(
            P::FreeFlowSpeed,
            Field::FreeFlowSpeed.name(),
            real,
            Value::Real(d.free_flow_speed),
            Some("m/s"),
            "free-flow speed u0",
        ),
        parameter_variable(
            P::JamSpacing,
            Field::JamSpacing.name(),
            real,
            Value::Real(d.jam_spacing),
            Some("m"),
            "jam spacing s_j",
        ),
        parameter_variable(
            P::TimeGap,
            Field::TimeGap.name(),
            real,
            Value::Real(d.time_gap),
            Some("s"),
            &format!(
                "time gap tau, also the kernel's step: the kernel steps at the instants \
                 startTime + k tau, and a communication step runs those it passes; at least \
                 {} s",
                crate::instance::MIN_TIME_GAP
            ),
        ),
        choice_variable(
            P::Guard,
            "guard",
            GUARD_CODES,
            d.guard,
            "collision guard mode; each speed it lowers is counted (guard_activations), and \
             exact's fallbacks too (guard_fallbacks); the old Boolean is accepted through \
             fmi2SetBoolean/fmi2GetBoolean on this variable: true = exact, false = off",
        ),
        parameter_variable(
            P::MinSpacing,
            Field::MinSpacing.name(),
            real,
            Value::Real(d.min_spacing),
            Some("m"),
            "guard distance l_min, also the overlap threshold",
        ),
        parameter_variable(
            P::SeedHi,
            "seed_hi",
            int,
            seed_half(DEFAULT_SEED >> 32),
            None,
            "high 32 bits of the 64-bit master seed, as a two's-complement Integer",
        ),
        parameter_variable(
            P::SeedLo,
            "seed_lo",
            int,
            seed_half(DEFAULT_SEED & 0xFFFF_FFFF),
            None,
            "low 32 bits of the 64-bit master seed, as a two's-complement Integer: seed = \
             (seed_hi mod 2^32) * 2^32 + (seed_lo mod 2^32), as stopgo run --seed",
        ),
        parameter_variable(
            P::RunIndex,
            "run_index",
            int,
            Value::Integer(0),
            None,
            "run index within a Monte Carlo batch, >= 0, as stopgo run --run-index",
        ),
        parameter_variable(
            P::WarmupSteps,
            "warmup_steps",
            int,
            Value::Integer(config.warmup_steps as i32),
            None,
            "first step of the metric window of speed_std[k], >= 0",
        ),
        parameter_variable(
            P::MaxSteps,
            "max_kernel_steps",
            int,
            Value::Integer(DEFAULT_MAX_KERNEL_STEPS),
            None,
            "most kernel steps one fmi2DoStep or fmi3DoStep may take, >= 1: a longer \
             communication step returns an error status and changes nothing (bounds the work \
             of one call)",
        ),
        parameter_variable(
            P::SigmaPoints,
            "sigma_points",
            int,
            Value::Integer(0),
            None,
            &format!(
                "points of the speed-dependent noise table sigma(v) in use, 0 to \
                 {MAX_SIGMA_POINTS}: 0 uses the constant sigma; n >= 1 uses the pairs \
                 (sigma_speed[k], sigma_value[k]) for k < n, speeds strictly increasing, \
                 interpolated linearly at the vehicle's speed and held beyond the ends \
                 (docs/model.md §2.2)"
            ),
        ),
    ];
    for k in 0..MAX_SIGMA_POINTS {
        let point = k as u8;
        table.push(parameter_variable(
            P::SigmaSpeed(point),
            &format!("sigma_speed[{k}]"),
            real,
            Value::Real(default_sigma_speed(k)),
            Some("m/s"),
            &format!("speed of point {k} of the sigma(v) table (used when sigma_points > {k})"),
        ));
        table.push(parameter_variable(
            P::SigmaValue(point),
            &format!("sigma_value[{k}]"),
            real,
            Value::Real(default_sigma()),
            Some("m/s"),
            &format!(
                "noise intensity of point {k} of the sigma(v) table (used when sigma_points > \
                 {k})"
            ),
        ));
    }
    debug_assert!(
        table
            .iter()
            .zip(Param::ALL)
            .all(|(v, p)| v.binding == Binding::Parameter(p))
    );

    table.push(Variable {
        name: Field::LeaderSpeed.name().to_owned(),
        value_reference: LEADER_SPEED_VR,
        value_type: real,
        causality: Causality::Input,
        // Discrete: the FMU samples it at the kernel's instants and never
        // interpolates it, so importers should hold it, not ramp it.
        variability: Variability::Discrete,
        initial: None,
        start: Some(Value::Real(default_leader_speed())),
        unit: Some("m/s"),
        description: "open-road leader speed, sampled at each kernel instant startTime + k \
                      time_gap (a value set between instants takes effect at the next one); \
                      the leader drives at this value, the start value until set, whatever \
                      initial_spacing is (the start is V(22 m): set V(initial_spacing) for an \
                      equilibrium start with another spacing); finite and >= 0 on both roads, \
                      and ignored on the ring; speed[0] reads the value in force"
            .to_owned(),
        codes: None,
        binding: Binding::LeaderSpeed,
    });

    let outputs: [(Output, &str, ValueType, Option<&'static str>, &str); 13] = [
        (
            Output::MeanSpeed,
            "mean_speed",
            real,
            Some("m/s"),
            "mean speed across the simulated vehicles (leader excluded) now",
        ),
        (
            Output::SpeedSpread,
            "speed_spread",
            real,
            Some("m/s"),
            "cross-vehicle population standard deviation of speed now (leader excluded)",
        ),
        (
            Output::SmallestSpacing,
            "smallest_spacing",
            real,
            Some("m"),
            "smallest spacing of any vehicle in any state so far",
        ),
        (
            Output::StoppedNow,
            "stopped_now",
            real,
            None,
            "fraction of vehicles whose speed is exactly 0 now",
        ),
        (
            Output::StoppedFraction,
            "stopped_fraction",
            real,
            None,
            "fraction of vehicle-steps so far that ended at speed exactly 0 (NaN before the \
             first step)",
        ),
        (
            Output::GuardActivations,
            "guard_activations",
            int,
            None,
            "times the collision guard lowered a speed so far (saturates at 2^31-1)",
        ),
        (
            Output::Overlaps,
            "overlaps",
            int,
            None,
            "vehicle-states with spacing below min_spacing so far (only with guard off; \
             saturates at 2^31-1)",
        ),
        (
            Output::Steps,
            "steps",
            int,
            None,
            "kernel steps taken since initialization: the last instant reached is startTime + \
             steps * time_gap",
        ),
        (
            Output::GuardFallbacks,
            "guard_fallbacks",
            int,
            None,
            "steps so far in which the exact guard found no anchor on the ring and applied \
             the conservative cap to every vehicle (saturates at 2^31-1)",
        ),
        (
            Output::WaveSpeed,
            "wave_speed",
            real,
            Some("m/s"),
            "speed of the stop-and-go waves relative to the road so far, negative upstream \
             (docs/model.md §7.1; Newell predicts -jam_spacing/time_gap); NaN while the run \
             has no wave to measure",
        ),
        (
            Output::WaveSamples,
            "wave_samples",
            int,
            None,
            "matched wave-front pairs wave_speed averages (saturates at 2^31-1)",
        ),
        (
            Output::LeaderPosition,
            "leader_position",
            real,
            Some("m"),
            "open-road leader's position (never wrapped; position[0] in FMI 2, which FMI 3's \
             arrays have no element for); NaN on the ring",
        ),
        (
            Output::LeaderSpeedNow,
            "leader_speed_now",
            real,
            Some("m/s"),
            "open-road leader's speed in force: the leader_speed input as of the last instant \
             that sampled it (speed[0] in FMI 2); NaN on the ring",
        ),
    ];
    for (i, (output, name, value_type, unit, description)) in outputs.into_iter().enumerate() {
        table.push(Variable {
            name: name.to_owned(),
            value_reference: OUTPUT_VR_BASE + i as u32,
            value_type,
            causality: Causality::Output,
            variability: Variability::Discrete,
            initial: Some(Initial::Calculated),
            start: None,
            unit,
            codes: None,
            description: description.to_owned(),
            binding: Binding::Output(output),
        });
    }

    for quantity in VehicleQuantity::ALL {
        let (name, value_type, unit, what, causality, variability) = match quantity {
            VehicleQuantity::Position => (
                "position",
                real,
                Some("m"),
                "position (never wrapped)",
                Causality::Output,
                Variability::Discrete,
            ),
            VehicleQuantity::Speed => (
                "speed",
                real,
                Some("m/s"),
                "speed over the last step (the leader: its speed from now on)",
                Causality::Output,
                Variability::Discrete,
            ),
            VehicleQuantity::Spacing => (
                "spacing",
                real,
                Some("m"),
                "spacing to the vehicle ahead (NaN for the leader)",
                Causality::Output,
                Variability::Discrete,
            ),
            VehicleQuantity::SpeedStd => (
                "speed_std",
                real,
                Some("m/s"),
                "population standard deviation of speed over the metric window from \
                 warmup_steps (NaN before the window and for the leader)",
                Causality::Output,
                Variability::Discrete,
            ),
            VehicleQuantity::Kind => (
                "vehicle_kind",
                int,
                None,
                "kind code as the kind parameter's (-1 for the leader)",
                Causality::CalculatedParameter,
                Variability::Fixed,
            ),
        };
        let unused = if value_type == real { "NaN" } else { "-1" };
        for vehicle in 0..VEHICLE_SLOTS {
            table.push(Variable {
                name: format!("{name}[{vehicle}]"),
                value_reference: vehicle_vr(quantity, vehicle),
                value_type,
                causality,
                variability,
                initial: Some(Initial::Calculated),
                start: None,
                unit,
                codes: None,
                description: format!(
                    "vehicle {vehicle}: {what}; {unused} when no vehicle has this number \
                     (open road: 0 is the leader, followers 1..N; ring: 0..N-1)"
                ),
                binding: Binding::Vehicle(quantity, vehicle),
            });
        }
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_unique_and_sorted() {
        let t = variables();
        assert!(
            t.windows(2)
                .all(|w| w[0].value_reference < w[1].value_reference)
        );
        for v in t {
            assert_eq!(by_value_reference(v.value_reference), Some(v));
        }
        assert_eq!(by_value_reference(99), None);
    }

    #[test]
    fn names_are_unique() {
        let mut names: Vec<&str> = variables().iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n);
    }

    #[test]
    fn parameters_are_in_param_order() {
        for p in Param::ALL {
            assert_eq!(parameter(p).binding, Binding::Parameter(p));
        }
    }

    #[test]
    fn kind_items_are_the_kernels_kinds() {
        assert_eq!(KIND_CODES.len(), VehicleKind::ALL.len());
        for kind in VehicleKind::ALL {
            let (name, _, _) = KIND_CODES.iter().find(|(_, k, _)| *k == kind).unwrap();
            assert_eq!(*name, kind.name());
            assert_eq!(decode_choice(KIND_CODES, kind as i32), Some(kind));
        }
        assert_eq!(decode_choice(KIND_CODES, 7), None);
    }

    #[test]
    fn parameter_names_are_the_kernels_field_names() {
        use stopgo_kernel::Field as F;
        let pairs = [
            (Param::Vehicles, F::Vehicles),
            (Param::RingLength, F::RingLength),
            (Param::InitialSpacing, F::InitialSpacing),
            (Param::FreeFlowSpeed, F::FreeFlowSpeed),
            (Param::JamSpacing, F::JamSpacing),
            (Param::TimeGap, F::TimeGap),
            (Param::Sigma, F::Sigma),
            (Param::MinSpacing, F::MinSpacing),
            (Param::AnticipationDepth, F::AnticipationDepth),
            (Param::Mpr, F::Mpr),
            (Param::Positions, F::Positions),
        ];
        for (p, f) in pairs {
            assert_eq!(parameter(p).name, f.name());
        }
        assert_eq!(
            by_value_reference(LEADER_SPEED_VR).unwrap().name,
            F::LeaderSpeed.name()
        );
    }

    #[test]
    fn every_code_list_is_complete_and_unambiguous() {
        for var in variables() {
            let Some(codes) = &var.codes else { continue };
            assert_eq!(var.value_type, ValueType::Integer, "{}", var.name);
            let mut seen: Vec<i32> = codes.items.iter().map(|&(_, c, _)| c).collect();
            seen.dedup();
            assert_eq!(seen.len(), codes.items.len(), "{}", var.name);
            let Some(Value::Integer(start)) = var.start else {
                panic!("{} has no Integer start", var.name)
            };
            assert!(codes.contains(start), "{}", var.name);
            assert!(var.description.contains(&codes.listing()), "{}", var.name);
        }
        assert_eq!(decode_choice(ROAD_CODES, 1), Some(RoadChoice::Ring));
        assert_eq!(
            decode_choice(PLACEMENT_CODES, 3),
            Some(PlacementChoice::Explicit)
        );
        assert_eq!(
            decode_choice(GROUP_AGGREGATION_CODES, 1),
            Some(GroupAggregation::Min)
        );
    }

    #[test]
    fn leader_speed_start_is_v_of_default_spacing() {
        let Some(Value::Real(v)) = &by_value_reference(LEADER_SPEED_VR).unwrap().start else {
            panic!("leader_speed has no Real start");
        };
        assert_eq!(v.to_bits(), (14.5f64 / 1.5).to_bits());
    }
}

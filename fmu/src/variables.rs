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
use stopgo_kernel::{Field, Params, VehicleKind};

/// Vehicles the FMU can simulate (followers on the open road, all vehicles on
/// the ring); the kernel instance is `Sim<CAPACITY>`.
pub const CAPACITY: usize = 400;

/// Vehicle numbers of the per-vehicle arrays: `0..=CAPACITY` (docs/model.md §1
/// numbering: on the open road 0 is the leader and followers are `1..=N`; on
/// the ring vehicles are `0..N`).
pub const VEHICLE_SLOTS: usize = CAPACITY + 1;

/// An FMI 2.0 enumeration type (`<SimpleType><Enumeration>`), get and set as Integer.
#[derive(Debug, PartialEq, Eq)]
pub struct EnumerationType {
    /// Type name in `TypeDefinitions`.
    pub name: &'static str,
    /// Items: name, value, description.
    pub items: &'static [(&'static str, i32, &'static str)],
}

impl EnumerationType {
    /// Whether `value` is one of the items.
    pub fn contains(&self, value: i32) -> bool {
        self.items.iter().any(|&(_, v, _)| v == value)
    }
}

/// Road type: open road behind an exogenous leader, or ring.
pub const ROAD_TYPE: EnumerationType = EnumerationType {
    name: "Road",
    items: &[
        (
            "open",
            0,
            "open road behind an exogenous leader (vehicle 0)",
        ),
        ("ring", 1, "ring road of length ring_length"),
    ],
};

/// The seven vehicle kinds; values are the kernel's `VehicleKind` codes and
/// names its `VehicleKind::name` (checked by a test).
pub const KIND_TYPE: EnumerationType = EnumerationType {
    name: "VehicleKind",
    items: &[
        ("HV", 0, "human-driven: own spacing, noisy"),
        ("AV", 1, "automated: own spacing, no noise"),
        (
            "MAV",
            2,
            "multi-anticipation automated: mean of own and leaders' spacings",
        ),
        ("PCV", 3, "partially connected: V2V group spacing, noisy"),
        ("PCAV", 4, "partially connected and automated"),
        ("FCV", 5, "fully connected: mean spacing of the road, noisy"),
        ("FCAV", 6, "fully connected and automated"),
    ],
};

/// Placement of the intelligent vehicles (docs/model.md §6).
pub const PLACEMENT_TYPE: EnumerationType = EnumerationType {
    name: "Placement",
    items: &[
        (
            "random",
            0,
            "uniform without replacement, from the run's placement stream",
        ),
        ("even", 1, "evenly spread"),
        ("block", 2, "one consecutive block, centred"),
        (
            "explicit",
            3,
            "the vehicle indices in the positions parameter (mpr ignored)",
        ),
    ],
};

/// Aggregation of the partially connected group's spacings.
pub const GROUP_AGGREGATION_TYPE: EnumerationType = EnumerationType {
    name: "GroupAggregation",
    items: &[
        (
            "mean",
            0,
            "mean spacing of the group (the paper's PCV/PCAV)",
        ),
        ("min", 1, "minimum spacing of the group (cautious variant)"),
    ],
};

/// Every enumeration type the table uses, in `TypeDefinitions` order.
pub const ENUMERATION_TYPES: [&EnumerationType; 4] = [
    &ROAD_TYPE,
    &KIND_TYPE,
    &PLACEMENT_TYPE,
    &GROUP_AGGREGATION_TYPE,
];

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
    /// An enumeration, accessed as `fmi2Integer`.
    Enumeration(&'static EnumerationType),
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
            Self::Integer | Self::Enumeration(_) => AccessType::Integer,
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

/// The parameters, one per scenario field of docs/model.md.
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
}

impl Param {
    /// Every parameter, in table order; `Param::ALL[p.index()] == p`.
    pub const ALL: [Self; 20] = [
        Self::Road,
        Self::Vehicles,
        Self::RingLength,
        Self::InitialSpacing,
        Self::Kind,
        Self::Mpr,
        Self::Placement,
        Self::Positions,
        Self::AnticipationDepth,
        Self::GroupAggregation,
        Self::Sigma,
        Self::FreeFlowSpeed,
        Self::JamSpacing,
        Self::TimeGap,
        Self::Guard,
        Self::MinSpacing,
        Self::SeedHi,
        Self::SeedLo,
        Self::RunIndex,
        Self::WarmupSteps,
    ];

    /// Position of the parameter in [`Param::ALL`] (and its value reference).
    pub const fn index(self) -> usize {
        self as usize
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
        description: description.to_owned(),
        binding: Binding::Parameter(param),
    }
}

fn build_table() -> Vec<Variable> {
    use Param as P;
    use ValueType as T;
    let d = Params::default();
    let real = T::Real;
    let int = T::Integer;
    let mut table = vec![
        parameter_variable(
            P::Road,
            "road",
            T::Enumeration(&ROAD_TYPE),
            Value::Integer(0),
            None,
            "open road behind an exogenous leader, or ring",
        ),
        parameter_variable(
            P::Vehicles,
            Field::Vehicles.name(),
            int,
            Value::Integer(100),
            None,
            "simulated vehicles N: followers on the open road (the leader is extra), all \
             vehicles on the ring; 1 to 400",
        ),
        parameter_variable(
            P::RingLength,
            Field::RingLength.name(),
            real,
            Value::Real(2500.0),
            Some("m"),
            "ring length L (ring only); vehicles start L/N apart at speed V(L/N)",
        ),
        parameter_variable(
            P::InitialSpacing,
            Field::InitialSpacing.name(),
            real,
            Value::Real(22.0),
            Some("m"),
            "initial spacing s0 (open road only); followers and leader start at V(s0)",
        ),
        parameter_variable(
            P::Kind,
            "kind",
            T::Enumeration(&KIND_TYPE),
            Value::Integer(VehicleKind::Hv as i32),
            None,
            "the intelligent kind placed at market penetration rate mpr (HV: all human-driven)",
        ),
        parameter_variable(
            P::Mpr,
            Field::Mpr.name(),
            real,
            Value::Real(0.0),
            None,
            "market penetration rate p in [0, 1]: round(p N) vehicles are of the intelligent kind",
        ),
        parameter_variable(
            P::Placement,
            "placement",
            T::Enumeration(&PLACEMENT_TYPE),
            Value::Integer(0),
            None,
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
            "multi-anticipation depth k of MAVs: own spacing and k-1 leaders' (1 makes a MAV an AV)",
        ),
        parameter_variable(
            P::GroupAggregation,
            "group_aggregation",
            T::Enumeration(&GROUP_AGGREGATION_TYPE),
            Value::Integer(d.group_aggregation as i32),
            None,
            "how the partially connected group aggregates its spacings",
        ),
        parameter_variable(
            P::Sigma,
            Field::Sigma.name(),
            real,
            Value::Real(d.sigma.points()[0].1),
            Some("m/s"),
            "perception noise intensity sigma of the noisy kinds",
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
            "time gap tau; also the internal step, so communication steps must be whole \
             multiples of it",
        ),
        parameter_variable(
            P::Guard,
            "guard",
            T::Boolean,
            Value::Boolean(d.guard != stopgo_kernel::GuardMode::Off),
            None,
            "collision guard on (exact: each speed capped so that the vehicle ends at least \
             min_spacing behind where its leader ends, each cap counted) or off (literal \
             formulas, overlaps counted)",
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
            Value::Integer(0),
            None,
            "high 32 bits of the 64-bit master seed, as a two's-complement Integer",
        ),
        parameter_variable(
            P::SeedLo,
            "seed_lo",
            int,
            Value::Integer(1),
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
            Value::Integer(0),
            None,
            "first step of the metric window of speed_std[k], >= 0",
        ),
    ];
    debug_assert!(
        table
            .iter()
            .zip(Param::ALL)
            .all(|(v, p)| v.binding == Binding::Parameter(p))
    );

    let v0 = d.equilibrium_speed(22.0);
    table.push(Variable {
        name: Field::LeaderSpeed.name().to_owned(),
        value_reference: LEADER_SPEED_VR,
        value_type: real,
        causality: Causality::Input,
        variability: Variability::Continuous,
        initial: None,
        start: Some(Value::Real(v0)),
        unit: Some("m/s"),
        description: "open-road leader speed from now on, held over each communication step \
                      (ignored on the ring; speed[0] reads it back); if never set, the leader \
                      drives at V(initial_spacing), which is the start value for the default \
                      parameters"
            .to_owned(),
        binding: Binding::LeaderSpeed,
    });

    let outputs: [(Output, &str, ValueType, Option<&'static str>, &str); 8] = [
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
            "steps of tau taken since initialization: time = start + steps * tau",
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
                "kind code as in the VehicleKind type (-1 for the leader)",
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
        assert_eq!(KIND_TYPE.items.len(), VehicleKind::ALL.len());
        for (&(name, value, _), kind) in KIND_TYPE.items.iter().zip(VehicleKind::ALL) {
            assert_eq!(name, kind.name());
            assert_eq!(value, kind as i32);
        }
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
    fn leader_speed_start_is_v_of_default_spacing() {
        let Some(Value::Real(v)) = &by_value_reference(LEADER_SPEED_VR).unwrap().start else {
            panic!("leader_speed has no Real start");
        };
        assert_eq!(v.to_bits(), (14.5f64 / 1.5).to_bits());
    }
}

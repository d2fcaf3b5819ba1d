//! The FMI 3.0 view of the one variable table, and its get/set dispatch.
//!
//! FMI 3.0 has arrays, so the FMU's FMI 3 description does not list the
//! per-vehicle quantities as 401 scalars each: each becomes one array whose
//! dimension is the structural parameter `vehicles`. Everything else is the
//! table of [`crate::variables`] as it is: [`variables3`] walks that table,
//! keeps every scalar (same name, value reference, start, unit and
//! description) and folds each per-vehicle block into one array variable
//! whose value reference is that of the block's element 0. Getting and
//! setting go through [`Instance::get`] and [`Instance::set`] element by
//! element, so both FMI versions read the same code.
//!
//! Array element `j` is kernel vehicle slot `j`: on the ring vehicle `j`
//! (docs/model.md §1 numbering), on the open road follower `j + 1`. The
//! leader has no element: its speed is the `leader_speed` input.

use crate::error::FmuError;
use crate::instance::Instance;
use crate::variables::{
    self, AccessType, Binding, Param, Value, ValueType, Variable, VehicleQuantity, vehicle_vr,
};
use std::sync::LazyLock;
use stopgo_kernel::Road;

/// Value reference of FMI 3's independent variable `time` (the FMU's time),
/// outside every block of the table.
pub const TIME_VR: u32 = 150;

/// The FMI 3.0 types this FMU's variables have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type3 {
    /// `fmi3Float64`: the table's Reals.
    Float64,
    /// `fmi3Int32`: the table's Integers.
    Int32,
    /// `fmi3UInt64`: the structural parameter `vehicles` (FMI 3.0 requires
    /// an array dimension to be a UInt64).
    UInt64,
    /// `fmi3Boolean`.
    Boolean,
    /// `fmi3String`.
    String,
}

impl Type3 {
    /// The element name in `modelDescription.xml` and the get/set suffix.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Float64 => "Float64",
            Self::Int32 => "Int32",
            Self::UInt64 => "UInt64",
            Self::Boolean => "Boolean",
            Self::String => "String",
        }
    }

    /// The FMI 3 type of a table variable.
    pub fn of(var: &Variable) -> Self {
        if var.binding == Binding::Parameter(Param::Vehicles) {
            return Self::UInt64;
        }
        match var.value_type {
            ValueType::Real => Self::Float64,
            ValueType::Integer => Self::Int32,
            ValueType::Boolean => Self::Boolean,
            ValueType::String => Self::String,
        }
    }

    /// The table's access type that reads a variable of this type.
    pub const fn access(self) -> AccessType {
        match self {
            Self::Float64 => AccessType::Real,
            Self::Int32 | Self::UInt64 => AccessType::Integer,
            Self::Boolean => AccessType::Boolean,
            Self::String => AccessType::String,
        }
    }
}

/// One variable of the FMI 3 description.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable3 {
    /// Name: the table's, or the array's without the element index.
    pub name: String,
    /// Value reference: the table's (element 0's for an array).
    pub value_reference: u32,
    /// FMI 3 type.
    pub value_type: Type3,
    /// The per-vehicle quantity of an array, `None` for a scalar.
    pub array: Option<VehicleQuantity>,
    /// The table entry (element 0 of an array); `None` for `time`.
    pub variable: Option<&'static Variable>,
}

impl Variable3 {
    /// FMI 3 causality: `vehicles` is a structural parameter.
    pub fn causality(&self) -> &'static str {
        match self.variable {
            None => "independent",
            Some(v) if v.binding == Binding::Parameter(Param::Vehicles) => "structuralParameter",
            Some(v) => v.causality.name(),
        }
    }

    /// The description: the table's, with an array's element wording.
    pub fn description(&self) -> String {
        match (self.variable, self.array) {
            (None, _) => "the FMU's time: the end of the last communication step".to_owned(),
            (Some(v), None) => v.description.clone(),
            (Some(v), Some(_)) => {
                // "vehicle 0: <what>; ..." in the table: keep <what>.
                let what = v
                    .description
                    .split_once(": ")
                    .and_then(|(_, rest)| rest.split_once("; "))
                    .map_or(v.description.as_str(), |(what, _)| what);
                // The table's notes on the leader's element do not apply.
                let what = match what.split_once(" (") {
                    Some((head, note)) if note.contains("leader") => head,
                    _ => what,
                };
                format!(
                    "per vehicle, {what}; element j is vehicle j on the ring and follower j + 1 \
                     on the open road (the leader has no element: its speed is the \
                     leader_speed input); the length is the structural parameter {}",
                    variables::parameter(Param::Vehicles).name
                )
            }
        }
    }
}

static TABLE3: LazyLock<Vec<Variable3>> = LazyLock::new(|| {
    let mut table: Vec<Variable3> = Vec::new();
    for var in variables::variables() {
        let array = match var.binding {
            Binding::Vehicle(quantity, 0) => Some(quantity),
            Binding::Vehicle(_, _) => continue,
            _ => None,
        };
        let name = match array {
            Some(_) => var.name.trim_end_matches("[0]").to_owned(),
            None => var.name.clone(),
        };
        table.push(Variable3 {
            name,
            value_reference: var.value_reference,
            value_type: Type3::of(var),
            array,
            variable: Some(var),
        });
    }
    let time = Variable3 {
        name: "time".to_owned(),
        value_reference: TIME_VR,
        value_type: Type3::Float64,
        array: None,
        variable: None,
    };
    let at = table.partition_point(|v| v.value_reference < TIME_VR);
    table.insert(at, time);
    table
});

/// Every variable of the FMI 3 description, sorted by value reference.
pub fn variables3() -> &'static [Variable3] {
    &TABLE3
}

/// The FMI 3 variable with value reference `vr`, accessed as `used`.
fn lookup(vr: u32, used: Type3) -> Result<&'static Variable3, FmuError> {
    let var = TABLE3
        .binary_search_by_key(&vr, |v| v.value_reference)
        .map(|i| &TABLE3[i])
        .map_err(|_| FmuError::UnknownValueReference { vr })?;
    // The guard's old Boolean (see `Instance::set`) works in FMI 3 too.
    let old_guard = used == Type3::Boolean && vr == Param::Guard.index() as u32;
    if var.value_type != used && !old_guard {
        return Err(FmuError::WrongType {
            name: var.name.clone(),
            declared: var.value_type.name(),
            used: used.name(),
        });
    }
    Ok(var)
}

/// The model's vehicle number of array element `j`.
fn vehicle_of_element(road: Road, j: usize) -> usize {
    match road {
        Road::Open { .. } => j + 1,
        Road::Ring { .. } => j,
    }
}

/// Appends the values of the variable `vr` (one for a scalar, `vehicles`
/// for an array) read as `used`.
pub fn get(
    instance: &mut Instance,
    vr: u32,
    used: Type3,
    out: &mut Vec<Value>,
) -> Result<(), FmuError> {
    let var = lookup(vr, used)?;
    match var.array {
        None if var.variable.is_none() => out.push(Value::Real(instance.time())),
        None => out.push(instance.get(vr, used.access())?),
        Some(quantity) => {
            let (road, n) = instance.dimensions()?;
            out.reserve(n);
            for j in 0..n {
                let element = vehicle_vr(quantity, vehicle_of_element(road, j));
                out.push(instance.get(element, used.access())?);
            }
        }
    }
    Ok(())
}

/// How many values the variable `vr` has now: 1, or `vehicles` for an array.
pub fn value_count(instance: &mut Instance, vr: u32, used: Type3) -> Result<usize, FmuError> {
    let var = lookup(vr, used)?;
    match var.array {
        None => Ok(1),
        Some(_) => Ok(instance.dimensions()?.1),
    }
}

/// Refuses reading `vr` in configuration mode unless it is a parameter
/// (what was set, or its start): the FMU computes everything else from
/// initialization mode on.
pub fn readable_configuring(vr: u32, used: Type3) -> Result<(), FmuError> {
    let var = lookup(vr, used)?;
    match var.variable {
        Some(v) if matches!(v.binding, Binding::Parameter(_)) => Ok(()),
        _ => Err(FmuError::NotReadable {
            name: var.name.clone(),
            reason: "only parameters can be read in configuration mode (the FMU computes it \
                     from initialization mode on)",
        }),
    }
}

/// Whether `vr` is a structural parameter (settable in configuration mode).
pub fn is_structural(vr: u32) -> bool {
    vr == Param::Vehicles.index() as u32
}

/// Why `vr` cannot be accessed through a get or set function of the FMI 3
/// type `used`, which no variable of this FMU has (`fmi3GetFloat32`, ...).
pub fn refuse_type(vr: u32, used: &'static str) -> FmuError {
    match TABLE3.binary_search_by_key(&vr, |v| v.value_reference) {
        Ok(i) => FmuError::WrongType {
            name: TABLE3[i].name.clone(),
            declared: TABLE3[i].value_type.name(),
            used,
        },
        Err(_) => FmuError::UnknownValueReference { vr },
    }
}

/// Sets the scalar variable `vr` (every settable variable is a scalar); in
/// configuration mode (`configuring`) only a structural parameter.
pub fn set(
    instance: &mut Instance,
    vr: u32,
    used: Type3,
    value: Value,
    configuring: bool,
) -> Result<(), FmuError> {
    let var = scalar(vr, used)?;
    if configuring && !is_structural(vr) {
        return Err(FmuError::NotSettable {
            name: var.name.clone(),
            reason: "only structural parameters can be set in configuration mode",
        });
    }
    let Some(table_var) = var.variable else {
        return Err(FmuError::NotSettable {
            name: var.name.clone(),
            reason: "it is the independent variable",
        });
    };
    instance.set(table_var.value_reference, value)
}

/// The variable `vr` accessed as `used`, refused if it is an array (no
/// array is settable: all are computed by the FMU).
pub fn scalar(vr: u32, used: Type3) -> Result<&'static Variable3, FmuError> {
    let var = lookup(vr, used)?;
    if var.array.is_some() {
        return Err(FmuError::NotSettable {
            name: var.name.clone(),
            reason: "it is computed by the FMU",
        });
    }
    Ok(var)
}

/// A `vehicles` value given through `fmi3SetUInt64`, as the table's Integer.
pub fn uint64_value(vr: u32, value: u64) -> Result<Value, FmuError> {
    i32::try_from(value)
        .map(Value::Integer)
        .map_err(|_| FmuError::InvalidParameter {
            name: lookup(vr, Type3::UInt64)
                .map(|v| v.name.clone())
                .unwrap_or_else(|_| format!("value reference {vr}")),
            value: value.to_string(),
            allowed: format!("1 to {}", variables::CAPACITY),
        })
}

/// A table Integer read through `fmi3GetUInt64`.
pub fn as_uint64(vr: u32, value: i32) -> Result<u64, FmuError> {
    u64::try_from(value).map_err(|_| FmuError::InvalidParameter {
        name: format!("value reference {vr}"),
        value: value.to_string(),
        allowed: "a value >= 0 for a UInt64".to_owned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::{CAPACITY, VEHICLE_SLOTS};

    #[test]
    fn every_table_variable_is_in_the_fmi3_view() {
        let t = variables3();
        assert!(
            t.windows(2)
                .all(|w| w[0].value_reference < w[1].value_reference)
        );
        for var in variables::variables() {
            match var.binding {
                Binding::Vehicle(q, k) => {
                    assert!(k < VEHICLE_SLOTS);
                    let a = lookup(vehicle_vr(q, 0), Type3::of(var)).unwrap();
                    assert_eq!(a.array, Some(q), "{}", var.name);
                    assert!(var.name.starts_with(&format!("{}[", a.name)));
                }
                _ => {
                    let v = lookup(var.value_reference, Type3::of(var)).unwrap();
                    assert_eq!(v.name, var.name);
                    assert_eq!(v.variable, Some(var));
                }
            }
        }
        let arrays = t.iter().filter(|v| v.array.is_some()).count();
        assert_eq!(arrays, VehicleQuantity::ALL.len());
        assert_eq!(
            t.len(),
            variables::variables().len() - VehicleQuantity::ALL.len() * (VEHICLE_SLOTS - 1) + 1
        );
        assert_eq!(
            lookup(TIME_VR, Type3::Float64).unwrap().causality(),
            "independent"
        );
        assert_eq!(
            lookup(Param::Vehicles.index() as u32, Type3::UInt64)
                .unwrap()
                .causality(),
            "structuralParameter"
        );
        assert!(CAPACITY < i32::MAX as usize);
    }

    #[test]
    fn arrays_hold_the_vehicles_and_match_the_scalars() {
        for (road, first) in [(0, 1usize), (1, 0)] {
            let mut inst = Instance::new();
            inst.set(Param::Road.index() as u32, Value::Integer(road))
                .unwrap();
            inst.set(Param::Vehicles.index() as u32, Value::Integer(7))
                .unwrap();
            inst.enter_initialization_mode().unwrap();
            inst.exit_initialization_mode().unwrap();
            inst.do_step(0.0, 15.0).unwrap();
            for q in VehicleQuantity::ALL {
                let vr = vehicle_vr(q, 0);
                let ty = Type3::of(variables::by_value_reference(vr).unwrap());
                let mut got = Vec::new();
                get(&mut inst, vr, ty, &mut got).unwrap();
                assert_eq!(got.len(), 7);
                assert_eq!(value_count(&mut inst, vr, ty).unwrap(), 7);
                let leader = |inst: &mut Instance, name: &str| {
                    let var = variables::variables()
                        .iter()
                        .find(|v| v.name == name)
                        .unwrap();
                    match inst.get(var.value_reference, AccessType::Real).unwrap() {
                        Value::Real(x) => x,
                        other => panic!("{other:?}"),
                    }
                };
                // The leader, FMI 2's element 0 of the open road, is a scalar pair here.
                let (x0, v0) = (
                    leader(&mut inst, "leader_position"),
                    leader(&mut inst, "leader_speed_now"),
                );
                if first == 1 {
                    let pos0 = inst.get(vehicle_vr(VehicleQuantity::Position, 0), AccessType::Real);
                    let speed0 = inst.get(vehicle_vr(VehicleQuantity::Speed, 0), AccessType::Real);
                    assert_eq!(pos0.unwrap(), Value::Real(x0));
                    assert_eq!(speed0.unwrap(), Value::Real(v0));
                    assert!(x0 > 0.0 && v0 > 0.0);
                } else {
                    assert!(x0.is_nan() && v0.is_nan());
                }
                for (j, v) in got.iter().enumerate() {
                    let scalar = inst.get(vehicle_vr(q, first + j), ty.access()).unwrap();
                    match (v, &scalar) {
                        (Value::Real(a), Value::Real(b)) => assert_eq!(a.to_bits(), b.to_bits()),
                        _ => assert_eq!(v, &scalar),
                    }
                }
            }
        }
    }

    #[test]
    fn types_and_settability_are_checked() {
        let mut inst = Instance::new();
        let vehicles = Param::Vehicles.index() as u32;
        set(
            &mut inst,
            vehicles,
            Type3::UInt64,
            uint64_value(vehicles, 12).unwrap(),
            true,
        )
        .unwrap();
        assert_eq!(inst.parameters().get(Param::Vehicles), &Value::Integer(12));
        let e = set(&mut inst, vehicles, Type3::Int32, Value::Integer(3), false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "vehicles is a UInt64 variable: it cannot be accessed as Int32"
        );
        let e = uint64_value(vehicles, 1 << 40).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("vehicles = 1099511627776 is invalid: allowed is 1 to {CAPACITY}")
        );
        let speed = vehicle_vr(VehicleQuantity::Speed, 0);
        let e = set(&mut inst, speed, Type3::Float64, Value::Real(1.0), false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "speed cannot be set: it is computed by the FMU"
        );
        let e = set(
            &mut inst,
            speed + 1,
            Type3::Float64,
            Value::Real(1.0),
            false,
        )
        .unwrap_err();
        assert_eq!(e, FmuError::UnknownValueReference { vr: speed + 1 });
        let e = set(&mut inst, TIME_VR, Type3::Float64, Value::Real(1.0), false).unwrap_err();
        assert!(e.to_string().starts_with("time cannot be set"), "{e}");
        let sigma = Param::Sigma.index() as u32;
        let e = set(&mut inst, sigma, Type3::Float64, Value::Real(0.1), true).unwrap_err();
        assert_eq!(
            e.to_string(),
            "sigma cannot be set: only structural parameters can be set in configuration mode"
        );
        assert_eq!(
            refuse_type(sigma, "Float32").to_string(),
            "sigma is a Float64 variable: it cannot be accessed as Float32"
        );
        assert_eq!(
            refuse_type(99, "Int8"),
            FmuError::UnknownValueReference { vr: 99 }
        );
    }
}

//! The FMI 3.0 `modelDescription.xml` of `stopgo-fmi3.fmu`, read back with
//! the `fmi` crate's strict FMI 3 schema (unknown attributes and elements are
//! errors): well-formed, every variable of the one table present (scalars
//! with their value references, each per-vehicle block as one array sized by
//! the structural parameter `vehicles`), and a model structure that lists
//! every output. The crate's schema has no `unit` attribute on variables
//! (the standard's has, and fmpy's validation, which checks the standard's
//! XSD, runs in tests/python/test_fmu3.py), so units are taken out first.

use fmi::schema::fmi3::{
    AbstractVariableTrait, ArrayableVariableTrait, Causality, Dimension, Fmi3ModelDescription,
    Initial, InitializableVariableTrait, Variability, Variable,
};
use fmi::schema::traits::FmiModelDescription;
use stopgo_fmu::fmi3::{TIME_VR, Type3};
use stopgo_fmu::variables::{
    Binding, Param, VEHICLE_SLOTS, VehicleQuantity, by_value_reference, variables, vehicle_vr,
};
use stopgo_fmu::{instantiation_token, model_description_xml, model_description_xml_fmi3};

/// The description without `unit="..."` on variables (the unit
/// definitions stay: they are elements, not those attributes).
fn without_variable_units(xml: &str) -> String {
    let mut out = String::with_capacity(xml.len());
    let mut rest = xml;
    while let Some(at) = rest.find(" unit=\"") {
        out.push_str(&rest[..at]);
        let after = &rest[at + " unit=\"".len()..];
        let end = after.find('"').expect("a closed attribute");
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    out
}

fn parsed() -> Fmi3ModelDescription {
    let xml = without_variable_units(model_description_xml_fmi3());
    assert!(xml.contains("<Unit name=\"m/s\">"));
    match Fmi3ModelDescription::deserialize(&xml) {
        Ok(md) => md,
        Err(e) => panic!("the FMI 3 description does not parse: {e}"),
    }
}

fn type_of(var: &Variable) -> Type3 {
    match var {
        Variable::Float64(_) => Type3::Float64,
        Variable::Int32(_) => Type3::Int32,
        Variable::UInt64(_) => Type3::UInt64,
        Variable::Boolean(_) => Type3::Boolean,
        Variable::String(_) => Type3::String,
        other => panic!("a type the FMU has no variable of: {other:?}"),
    }
}

fn dimensions(var: &Variable) -> &[Dimension] {
    match var {
        Variable::Float64(v) => v.dimensions(),
        Variable::Int32(v) => v.dimensions(),
        Variable::UInt64(v) => v.dimensions(),
        Variable::Boolean(v) => v.dimensions(),
        Variable::String(v) => v.dimensions(),
        _ => &[],
    }
}

#[test]
fn the_description_is_fmi3_cosimulation_with_the_token() {
    let md = parsed();
    assert_eq!(md.fmi_version, "3.0");
    assert_eq!(md.instantiation_token, instantiation_token());
    let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
    assert_eq!(cs.model_identifier, stopgo_fmu::MODEL_IDENTIFIER);
    assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
    assert_eq!(cs.can_serialize_fmu_state, Some(true));
    assert!(md.model_exchange.is_none() && md.scheduled_execution.is_none());
    // The two descriptions are different documents with different tokens.
    assert_ne!(instantiation_token(), stopgo_fmu::guid());
    assert!(model_description_xml().contains("fmiVersion=\"2.0\""));
}

#[test]
fn every_table_variable_is_declared_once() {
    let md = parsed();
    let declared: Vec<&Variable> = md.model_variables.variables.iter().collect();
    let abstract_vars: Vec<&dyn AbstractVariableTrait> =
        md.model_variables.iter_abstract().collect();
    let find = |vr: u32| {
        let found: Vec<usize> = (0..declared.len())
            .filter(|&i| abstract_vars[i].value_reference() == vr)
            .collect();
        assert_eq!(
            found.len(),
            1,
            "value reference {vr} declared {} times",
            found.len()
        );
        found[0]
    };
    let vehicles_vr = Param::Vehicles.index() as u32;
    let mut arrays = 0;
    for var in variables() {
        let i = match var.binding {
            // Elements other than 0 live in their block's array.
            Binding::Vehicle(_, k) if k > 0 => continue,
            _ => find(var.value_reference),
        };
        let v = abstract_vars[i];
        match var.binding {
            Binding::Vehicle(q, 0) => {
                arrays += 1;
                assert_eq!(var.name, format!("{}[0]", v.name()));
                assert_eq!(v.value_reference(), vehicle_vr(q, 0));
                assert_eq!(dimensions(declared[i]), &[Dimension::Variable(vehicles_vr)]);
                // Every element of the block is one of the array's.
                for k in 0..VEHICLE_SLOTS {
                    let element = by_value_reference(vehicle_vr(q, k)).expect("an element");
                    assert_eq!(element.name, format!("{}[{k}]", v.name()));
                }
            }
            _ => {
                assert_eq!(v.name(), var.name);
                assert!(
                    dimensions(declared[i]).is_empty(),
                    "{} is a scalar",
                    var.name
                );
            }
        }
        assert_eq!(type_of(declared[i]), Type3::of(var), "{}", var.name);
        let causality = if var.binding == Binding::Parameter(Param::Vehicles) {
            Causality::StructuralParameter
        } else {
            match var.causality.name() {
                "parameter" => Causality::Parameter,
                "calculatedParameter" => Causality::CalculatedParameter,
                "input" => Causality::Input,
                "output" => Causality::Output,
                other => panic!("causality {other}"),
            }
        };
        assert_eq!(v.causality(), causality, "{}", var.name);
    }
    assert_eq!(arrays, VehicleQuantity::ALL.len());
    // The structural parameter is a fixed UInt64 (FMI 3.0: a Dimension's
    // variable is a UInt64 structural parameter or constant).
    let n = abstract_vars[find(vehicles_vr)];
    assert_eq!(type_of(declared[find(vehicles_vr)]), Type3::UInt64);
    assert_eq!(n.variability(), Variability::Fixed);
    // The independent variable, and nothing else beyond the table.
    assert_eq!(
        abstract_vars[find(TIME_VR)].causality(),
        Causality::Independent
    );
    let scalars = variables()
        .iter()
        .filter(|v| !matches!(v.binding, Binding::Vehicle(_, k) if k > 0))
        .count();
    assert_eq!(declared.len(), scalars + 1);
}

#[test]
fn the_model_structure_lists_every_output_in_order() {
    let md = parsed();
    let outputs: Vec<u32> = md
        .model_variables
        .iter_abstract()
        .filter(|v| v.causality() == Causality::Output)
        .map(|v| v.value_reference())
        .collect();
    assert!(outputs.contains(&vehicle_vr(VehicleQuantity::Speed, 0)));
    let text = model_description_xml_fmi3();
    let listed: Vec<u32> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("<Output valueReference=\""))
        .map(|rest| {
            rest.trim_end_matches("\"/>")
                .parse()
                .expect("a value reference")
        })
        .collect();
    assert_eq!(listed, outputs);
    assert_eq!(
        md.model_structure.unknowns.len(),
        text.matches("<Output ").count() + text.matches("<InitialUnknown ").count()
    );
}

#[test]
fn the_fmi3_documentation_says_what_differs() {
    let html = stopgo_fmu::description::documentation_html_fmi3();
    let note = html.find("<h2>FMI 3.0</h2>").expect("an FMI 3.0 section");
    assert!(
        note < html
            .find("<h2>Stepping</h2>")
            .expect("the stepping section")
    );
    for word in ["fmi3DoStep", "structural parameter", "leader_position"] {
        assert!(html.contains(word), "{word}");
    }
    assert!(!stopgo_fmu::documentation_html().contains("<h2>FMI 3.0</h2>"));
}

/// FMI 3.0's rule for `InitialUnknown`, applied to the declared variables
/// (not to the table the generator reads): every output and calculated
/// parameter whose `initial` is approx or calculated, in declaration order,
/// and nothing else (this FMU has no continuous states).
#[test]
fn the_initial_unknowns_are_those_the_standard_requires() {
    let md = parsed();
    let initial = |var: &Variable| match var {
        Variable::Float64(v) => v.initial(),
        Variable::Int32(v) => v.initial(),
        Variable::UInt64(v) => v.initial(),
        Variable::Boolean(v) => v.initial(),
        Variable::String(v) => v.initial(),
        other => panic!("a type the FMU has no variable of: {other:?}"),
    };
    let required: Vec<u32> = md
        .model_variables
        .variables
        .iter()
        .zip(md.model_variables.iter_abstract())
        .filter(|(var, v)| {
            matches!(
                v.causality(),
                Causality::Output | Causality::CalculatedParameter
            ) && matches!(initial(var), Some(Initial::Approx | Initial::Calculated))
        })
        .map(|(_, v)| v.value_reference())
        .collect();
    let listed: Vec<u32> = md
        .model_structure
        .initial_unknowns()
        .map(|u| u.value_reference)
        .collect();
    assert!(required.contains(&vehicle_vr(VehicleQuantity::Kind, 0)));
    assert_eq!(listed, required);
}

//! The README's "FMU parameters" table says what the FMU really has.
//!
//! Each row maps a scenario field (first column) to the FMU variables that
//! stand for it (second column, `-` for none). The test fails when a
//! parameter or input of the FMU's variable table is missing from the table
//! or listed twice, when the table names a variable the FMU does not have,
//! or when a scenario field is missing or unknown: so a renamed or added
//! variable or field cannot leave the README behind.

use std::collections::BTreeMap;
use stopgo_fmu::variables::{Causality, variables};
use stopgo_host::scenario::Scenario;

/// Every scenario field, as `stopgo scenario show` lists them: after the
/// header, one block per field separated by blank lines, whose last line is
/// `key = value` (or `# key = example` when unset).
fn scenario_fields() -> Vec<String> {
    let shown = Scenario::default()
        .to_commented_toml()
        .expect("the default scenario prints");
    let fields: Vec<String> = shown
        .split("\n\n")
        .skip(1)
        .filter_map(|block| {
            let last = block.trim_end().lines().last()?;
            let key = last.trim_start_matches("# ").split(" = ").next()?;
            Some(key.to_owned())
        })
        .collect();
    assert!(fields.len() > 20, "scenario show lists only {fields:?}");
    fields
}

/// The names in backticks in `cell`.
fn backticked(cell: &str) -> Vec<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_owned)
        .collect()
}

/// (scenario fields, FMU variables) of each row of the table.
fn table_rows() -> Vec<(Vec<String>, Vec<String>)> {
    let readme = include_str!("../README.md");
    let start = readme
        .find("### FMU parameters")
        .expect("README has a section `### FMU parameters`");
    let section = &readme[start..];
    let rows: Vec<_> = section
        .lines()
        .skip(1)
        .take_while(|l| !l.starts_with('#'))
        .filter(|l| l.starts_with('|') && !l.starts_with("|---"))
        .skip(1) // the header
        .map(|l| {
            let cells: Vec<&str> = l.split('|').collect();
            assert!(cells.len() >= 4, "malformed row: {l}");
            (backticked(cells[1]), backticked(cells[2]))
        })
        .collect();
    assert!(rows.len() > 10, "the table has only {} rows", rows.len());
    rows
}

#[test]
fn the_fmu_table_lists_every_fmu_parameter_and_input_once() {
    let settable: Vec<&str> = variables()
        .iter()
        .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
        .map(|v| v.name.as_str())
        .collect();
    let mut listed: BTreeMap<String, usize> = BTreeMap::new();
    for (_, fmu) in table_rows() {
        for name in fmu {
            // `name[k]` stands for the whole array name[0], name[1], ...
            match name.strip_suffix("[k]") {
                Some(array) => {
                    let elements: Vec<&&str> = settable
                        .iter()
                        .filter(|v| v.strip_prefix(array).is_some_and(|r| r.starts_with('[')))
                        .collect();
                    assert!(!elements.is_empty(), "`{name}` names no FMU array");
                    for element in elements {
                        *listed.entry((*element).to_owned()).or_default() += 1;
                    }
                }
                None => *listed.entry(name).or_default() += 1,
            }
        }
    }
    for name in &settable {
        match listed.get(*name) {
            None => panic!("FMU variable `{name}` is not in the README's FMU table"),
            Some(&n) if n > 1 => panic!("FMU variable `{name}` is listed {n} times"),
            Some(_) => {}
        }
    }
    for name in listed.keys() {
        assert!(
            settable.contains(&name.as_str()),
            "the README's FMU table names `{name}`, which is no FMU parameter or input"
        );
    }
}

#[test]
fn the_fmu_table_lists_every_scenario_field_once() {
    let mut listed: BTreeMap<String, usize> = BTreeMap::new();
    for (fields, _) in table_rows() {
        for name in fields.into_iter().filter(|f| !f.starts_with("--")) {
            *listed.entry(name).or_default() += 1;
        }
    }
    let fields = scenario_fields();
    for field in &fields {
        match listed.get(field.as_str()) {
            None => panic!("scenario field `{field}` is not in the README's FMU table"),
            Some(&n) if n > 1 => panic!("scenario field `{field}` is listed {n} times"),
            Some(_) => {}
        }
    }
    for name in listed.keys() {
        assert!(
            fields.contains(name),
            "the README's FMU table names `{name}`, which is no scenario field"
        );
    }
}

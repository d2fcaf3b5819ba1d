//! Loads `stopgo.fmu` with the `fmi` crate's importer, checks that its
//! `modelDescription.xml` is the variable table, and steps it against the
//! kernel's own `Sim`, comparing with `f64::to_bits`.
//!
//! The FMU is `$STOPGO_FMU` when set (for example the output of
//! `fmu/build.sh`); otherwise this test packages the cdylib that cargo built
//! for it, in build.sh's layout, so it never tests a stale archive. It fails,
//! never skips, when it cannot find or make the FMU.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, Instance};
use fmi::traits::{FmiImport, FmiStatus};
use std::io::Write;
use std::path::PathBuf;
use std::sync::OnceLock;
use stopgo_fmu::variables::{
    self, Causality, Param, Value, ValueType, VehicleQuantity, variables, vehicle_vr,
};
use stopgo_kernel::{Config, Sim, VehicleKind};

/// The FMU under test, found or packaged once per test process (the tests
/// run in parallel threads).
fn fmu_path() -> PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(find_or_package).clone()
}

fn find_or_package() -> PathBuf {
    if let Some(path) = std::env::var_os("STOPGO_FMU") {
        let path = PathBuf::from(path);
        assert!(
            path.is_file(),
            "STOPGO_FMU={} is not a file",
            path.display()
        );
        return path;
    }
    let exe = std::env::current_exe().expect("path of the test executable");
    let deps = exe.parent().expect("the test executable's folder");
    let lib = [
        deps.join("libstopgo_fmu.so"),
        deps.join("../libstopgo_fmu.so"),
    ]
    .into_iter()
    .find(|p| p.is_file())
    .unwrap_or_else(|| {
        panic!(
            "no libstopgo_fmu.so next to {}: build the FMU with `bash fmu/build.sh` and set \
                 STOPGO_FMU to its path",
            exe.display()
        )
    });
    let path = deps.join("stopgo-importer-test.fmu");
    let partial = deps.join(format!("stopgo-importer-test.fmu.{}", std::process::id()));
    let file = std::fs::File::create(&partial).expect("create the test FMU");
    let mut zip = zip::ZipWriter::new(file);
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    let entries = [
        (
            "modelDescription.xml",
            stopgo_fmu::model_description_xml().as_bytes().to_vec(),
        ),
        (
            "documentation/index.html",
            stopgo_fmu::documentation_html().into_bytes(),
        ),
        (
            "binaries/linux64/stopgo.so",
            std::fs::read(&lib).expect("read the cdylib"),
        ),
    ];
    for (name, bytes) in entries {
        zip.start_file(name, options).expect("zip entry");
        zip.write_all(&bytes).expect("zip write");
    }
    zip.finish().expect("finish the test FMU");
    // Renamed into place, so a concurrent run never reads half an archive.
    std::fs::rename(&partial, &path).expect("rename the test FMU");
    path
}

fn load() -> Fmi2Import {
    let path = fmu_path();
    fmi::import::from_path(&path)
        .unwrap_or_else(|e| panic!("fmi cannot import {}: {e}", path.display()))
}

/// The attributes of one XML element written on one line, unescaped.
fn attributes(element: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = element;
    while let Some(eq) = rest.find("=\"") {
        let key = rest[..eq]
            .rsplit(|c: char| c.is_whitespace())
            .next()
            .unwrap();
        let after = &rest[eq + 2..];
        let end = after.find('"').expect("closing quote");
        let value = after[..end]
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&amp;", "&");
        out.push((key.to_owned(), value));
        rest = &after[end + 1..];
    }
    out
}

fn get<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

#[test]
fn model_description_is_the_variable_table() {
    let import = load();
    let md = import.model_description();
    assert_eq!(md.guid, stopgo_fmu::guid());
    let parsed = &md.model_variables.variables;
    let table = variables();
    assert_eq!(parsed.len(), table.len());
    // The importer's parser (fmi-schema) sees the same names, references,
    // causalities, variabilities and initials as the table ...
    for (p, v) in parsed.iter().zip(table) {
        assert_eq!(p.name, v.name);
        assert_eq!(p.value_reference, v.value_reference);
        assert_eq!(p.description.as_deref(), Some(v.description.as_str()));
        let causality = format!("{:?}", p.causality).to_lowercase();
        assert_eq!(causality, v.causality.name().to_lowercase(), "{}", v.name);
        let variability =
            format!("{:?}", p.variability.as_ref().expect("variability")).to_lowercase();
        assert_eq!(variability, v.variability.name(), "{}", v.name);
        let initial = p.initial.as_ref().map(|i| format!("{i:?}").to_lowercase());
        assert_eq!(
            initial.as_deref(),
            v.initial.map(|i| i.name()),
            "{}",
            v.name
        );
    }
    // ... and the type elements, read attribute by attribute, carry the
    // table's types, declared types, units and start values.
    let xml = stopgo_fmu::model_description_xml();
    let lines: Vec<&str> = xml
        .lines()
        .filter(|l| l.contains("<ScalarVariable "))
        .collect();
    assert_eq!(lines.len(), table.len());
    for (line, v) in lines.into_iter().zip(table) {
        let sv = line.find("<ScalarVariable").unwrap();
        let open = sv + line[sv..].find('>').unwrap() + 1;
        let element = &line[open..line.rfind("</ScalarVariable>").unwrap()];
        let tag = element[1..].split([' ', '/']).next().unwrap();
        let attrs = attributes(element);
        let expected_tag = match v.value_type {
            ValueType::Real => "Real",
            ValueType::Integer => "Integer",
            ValueType::Boolean => "Boolean",
            ValueType::String => "String",
        };
        assert_eq!(tag, expected_tag, "{}", v.name);
        assert_eq!(get(&attrs, "unit"), v.unit, "{}", v.name);
        assert_eq!(get(&attrs, "declaredType"), None, "{}", v.name);
        // Choice parameters are Integers whose min and max span their codes.
        let min_max = v
            .codes
            .as_ref()
            .map(|c| (c.min().to_string(), c.max().to_string()));
        let got =
            get(&attrs, "min").map(|m| (m.to_owned(), get(&attrs, "max").unwrap().to_owned()));
        assert_eq!(got, min_max, "{}", v.name);
        let start = get(&attrs, "start").map(|s| match v.value_type {
            ValueType::Real => Value::Real(s.parse().unwrap()),
            ValueType::Integer => Value::Integer(s.parse().unwrap()),
            ValueType::Boolean => Value::Boolean(s.parse().unwrap()),
            ValueType::String => Value::String(s.to_owned()),
        });
        assert_eq!(start, v.start, "{}", v.name);
    }
}

fn instantiate(import: &Fmi2Import, name: &str) -> Instance<fmi::CS> {
    import
        .instantiate_cs(name, false, false)
        .unwrap_or_else(|e| panic!("instantiate {name}: {e}"))
}

fn set_int(inst: &mut Instance<fmi::CS>, p: Param, v: i32) {
    inst.set_integer(&[p.index() as u32], &[v]).unwrap();
}

fn set_real(inst: &mut Instance<fmi::CS>, p: Param, v: f64) {
    inst.set_real(&[p.index() as u32], &[v]).unwrap();
}

#[test]
fn every_declared_variable_is_reachable_through_the_binary() {
    let import = load();
    let mut inst = instantiate(&import, "all");
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    for v in variables() {
        let vr = [v.value_reference];
        let got = match v.value_type {
            ValueType::Real => {
                let mut x = [0.0];
                inst.get_real(&vr, &mut x).unwrap();
                Value::Real(x[0])
            }
            ValueType::Integer => {
                let mut x = [0];
                inst.get_integer(&vr, &mut x).unwrap();
                Value::Integer(x[0])
            }
            ValueType::Boolean => {
                let mut x = [0];
                inst.get_boolean(&vr, &mut x).unwrap();
                Value::Boolean(x[0] != 0)
            }
            ValueType::String => {
                let mut x = [std::ffi::CString::default()];
                inst.get_string(&vr, &mut x).unwrap();
                Value::String(x[0].to_str().unwrap().to_owned())
            }
        };
        if let Some(start) = &v.start {
            assert_eq!(&got, start, "{}", v.name);
        }
        // Parameters and the input take their start value back.
        if matches!(v.causality, Causality::Parameter | Causality::Input) {
            let ok = match &got {
                Value::Real(x) => inst.set_real(&vr, &[*x]).is_ok(),
                Value::Integer(x) => inst.set_integer(&vr, &[*x]).is_ok(),
                Value::Boolean(x) => inst.set_boolean(&vr, &[i32::from(*x)]).is_ok(),
                Value::String(s) => inst
                    .set_string(&vr, &[std::ffi::CString::new(s.as_str()).unwrap()])
                    .is_ok(),
            };
            assert!(ok, "set {}", v.name);
        }
    }
    inst.exit_initialization_mode().unwrap();
}

fn speeds_and_positions(inst: &mut Instance<fmi::CS>, vehicles: usize) -> Vec<u64> {
    let vrs: Vec<u32> = [VehicleQuantity::Speed, VehicleQuantity::Position]
        .iter()
        .flat_map(|&q| (0..vehicles).map(move |k| vehicle_vr(q, k)))
        .collect();
    let mut values = vec![0.0; vrs.len()];
    inst.get_real(&vrs, &mut values).unwrap();
    values.iter().map(|v| v.to_bits()).collect()
}

fn kernel_bits(sim: &Sim<{ stopgo_fmu::CAPACITY }>) -> Vec<u64> {
    sim.speeds()
        .iter()
        .chain(sim.positions())
        .map(|v| v.to_bits())
        .collect()
}

#[test]
fn stepping_the_loaded_fmu_is_stepping_the_kernel() {
    let import = load();
    let mut inst = instantiate(&import, "ring");
    inst.setup_experiment(None, 0.0, None).unwrap();
    set_int(&mut inst, Param::Road, 1);
    set_int(&mut inst, Param::Vehicles, 200);
    set_real(&mut inst, Param::RingLength, 6000.0);
    set_int(&mut inst, Param::Kind, VehicleKind::Fcav as i32);
    set_real(&mut inst, Param::Mpr, 0.05);
    set_int(&mut inst, Param::SeedHi, 1);
    set_int(&mut inst, Param::SeedLo, -7);
    set_int(&mut inst, Param::RunIndex, 11);
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();

    let mut config = Config::ring(6000.0, 200);
    config.fleet.kind = VehicleKind::Fcav;
    config.fleet.mpr = 0.05;
    let seed = (1u64 << 32) | u64::from(-7i32 as u32);
    let mut sim = Sim::<{ stopgo_fmu::CAPACITY }>::new(&config, seed, 11).unwrap();
    assert_eq!(speeds_and_positions(&mut inst, 200), kernel_bits(&sim));
    let tau = 1.5;
    let mut steps = 0u64;
    // Communication steps of 1, 2 and 5 tau: the FMU still takes single steps of tau.
    for (i, multiple) in [1u64, 2, 5].into_iter().cycle().take(60).enumerate() {
        let t = steps as f64 * tau;
        inst.do_step(t, multiple as f64 * tau, true)
            .unwrap_or_else(|e| panic!("doStep {i} at {t}: {e}"));
        sim.run(multiple);
        steps += multiple;
        assert_eq!(
            speeds_and_positions(&mut inst, 200),
            kernel_bits(&sim),
            "step {i}"
        );
    }
    let mut n = [0];
    inst.get_integer(&[variables::OUTPUT_VR_BASE + 7], &mut n)
        .unwrap();
    assert_eq!(n[0] as u64, steps);
    // A step that is not a whole multiple of tau runs the instants it passes.
    let t = steps as f64 * tau;
    inst.do_step(t, 1.0, true).unwrap();
    assert_eq!(speeds_and_positions(&mut inst, 200), kernel_bits(&sim));
    inst.do_step(t + 1.0, 1.0, true).unwrap();
    sim.step();
    assert_eq!(speeds_and_positions(&mut inst, 200), kernel_bits(&sim));
}

#[test]
fn saved_states_restore_through_the_importer() {
    let import = load();
    let mut inst = instantiate(&import, "state");
    inst.setup_experiment(None, 0.0, None).unwrap();
    set_int(&mut inst, Param::Vehicles, 40);
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.do_step(0.0, 15.0, true).unwrap();
    let state = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&state).unwrap();
    inst.do_step(15.0, 30.0, true).unwrap();
    let after = speeds_and_positions(&mut inst, 41);

    let mut other = instantiate(&import, "other");
    other.setup_experiment(None, 0.0, None).unwrap();
    other.enter_initialization_mode().unwrap();
    other.exit_initialization_mode().unwrap();
    let restored = other.deserialize_fmu_state(&bytes).unwrap();
    assert!(!other.set_fmu_state(&restored).is_error());
    other.do_step(15.0, 30.0, true).unwrap();
    assert_eq!(speeds_and_positions(&mut other, 41), after);
}

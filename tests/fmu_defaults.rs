//! Every default of the FMU equals the CLI's default for the same field
//! (one source for each number), except the differences listed in
//! [`DIFFERENCES`], which the README's FMU table states too.
//!
//! The CLI's defaults are read through its own code: the default scenario
//! becomes a `Plan` (which fills in the road-specific defaults), and the
//! `run` subcommand's arguments are parsed with nothing but a scenario. The
//! FMU's are its variable table's start values, through the simulation it
//! builds from them.

use clap::Parser;
use stopgo_fmu::variables::{self, Param, Value};
use stopgo_fmu::{FmuSim, Instance};
use stopgo_host::cli::{Cli, Command};
use stopgo_host::plan::Plan;
use stopgo_host::scenario::{PlacementKind, RoadKind, Scenario};
use stopgo_kernel::Road;

/// FMU parameters whose default is not the CLI's, and why.
const DIFFERENCES: &[(&str, &str)] = &[
    (
        "warmup_steps",
        "0: the FMU's metric window starts at once (an importer picks its own window); \
         the CLI's warmup is 300 s = 200 steps",
    ),
    (
        "max_kernel_steps",
        "FMU only: the most kernel steps one fmi2DoStep may take (the CLI's horizon bounds its work)",
    ),
];

fn fmu_sim(params: &[(Param, Value)]) -> Box<FmuSim> {
    let mut inst = Instance::new();
    for (p, v) in params {
        inst.set(p.index() as u32, v.clone()).unwrap();
    }
    inst.parameters().build_sim().unwrap()
}

fn start(p: Param) -> Value {
    variables::parameter(p).start.clone().unwrap()
}

#[test]
fn every_fmu_default_is_the_clis() {
    let open = Plan::new(&Scenario::default()).unwrap();
    let ring = Plan::new(&Scenario {
        road: RoadKind::Ring,
        ..Scenario::default()
    })
    .unwrap();
    let fmu_open = fmu_sim(&[]);
    let fmu_ring = fmu_sim(&[(Param::Road, Value::Integer(1))]);
    let run_index = match Cli::try_parse_from(["stopgo", "run", "scenario.toml"])
        .unwrap()
        .command
    {
        Command::Run(args) => args.run_index,
        other => panic!("parsed {other:?}"),
    };
    let fmu = Instance::new();
    let mut checked = Vec::new();
    for p in Param::ALL {
        let name = variables::parameter(p).name.as_str();
        if DIFFERENCES.iter().any(|&(n, _)| n == name) {
            checked.push(name);
            continue;
        }
        match p {
            Param::Road => assert!(matches!(fmu_open.road(), Road::Open { .. }) && !open.is_ring()),
            Param::Vehicles => assert_eq!(fmu_open.vehicles(), open.vehicles),
            Param::RingLength => assert_eq!(fmu_ring.road(), ring.road),
            Param::InitialSpacing => assert_eq!(fmu_open.road(), open.road),
            Param::Kind => assert_eq!(fmu_open.kinds(), open_kinds(&open)),
            Param::Mpr => assert_eq!(start(p), Value::Real(open.arms[0].mpr)),
            Param::Placement => {
                assert_eq!(open.placement, PlacementKind::Random);
                assert_eq!(
                    start(p),
                    Value::Integer(variables::PlacementChoice::Random as i32)
                );
            }
            Param::Positions => {
                assert!(open.positions.is_empty());
                assert_eq!(start(p), Value::String(String::new()));
            }
            // The model parameters, all at once (the simulation holds them).
            Param::AnticipationDepth
            | Param::GroupAggregation
            | Param::Sigma
            | Param::FreeFlowSpeed
            | Param::JamSpacing
            | Param::TimeGap
            | Param::Guard
            | Param::MinSpacing => assert_eq!(fmu_open.params(), &open.params, "{name}"),
            // The table is unused while sigma_points = 0: the constant sigma,
            // compared with the model parameters above.
            Param::SigmaPoints | Param::SigmaSpeed(_) | Param::SigmaValue(_) => {
                assert_eq!(start(Param::SigmaPoints), Value::Integer(0));
                assert_eq!(fmu_open.params().sigma, open.params.sigma, "{name}");
            }
            Param::SeedHi | Param::SeedLo => assert_eq!(fmu.parameters().seed(), open.seed),
            Param::RunIndex => assert_eq!(start(p), Value::Integer(run_index as i32)),
            Param::WarmupSteps | Param::MaxSteps => {
                unreachable!("{name} is a listed difference")
            }
        }
        checked.push(name);
    }
    assert_eq!(checked.len(), Param::ALL.len());
    // The input: the CLI's leader drives at V(s0) by default, which is the
    // start value of leader_speed at the default spacing (the FMU's leader
    // drives at that start value whatever initial_spacing is: documented).
    assert_eq!(open.leader_speed, None);
    let Some(Value::Real(leader)) = &variables::by_value_reference(variables::LEADER_SPEED_VR)
        .unwrap()
        .start
    else {
        panic!("leader_speed has a Real start")
    };
    let cli_sim = FmuSim::new(&open.config(0), open.seed, 0).unwrap();
    assert_eq!(leader.to_bits(), cli_sim.leader_speed().to_bits());
    assert_eq!(
        fmu_open.leader_speed().to_bits(),
        cli_sim.leader_speed().to_bits()
    );
}

/// The kinds the CLI's default run places (all HV).
fn open_kinds(plan: &Plan) -> Vec<stopgo_kernel::VehicleKind> {
    FmuSim::new(&plan.config(0), plan.seed, 0)
        .unwrap()
        .kinds()
        .to_vec()
}

#[test]
fn the_differences_are_in_the_readmes_fmu_table() {
    // tests/readme.rs checks that the table lists every variable; here each
    // listed difference must have its row's "difference" cell filled in.
    let readme = include_str!("../README.md");
    let section = readme
        .split("### FMU parameters")
        .nth(1)
        .expect("README has a section `### FMU parameters`");
    for (name, _) in DIFFERENCES {
        let row = section
            .lines()
            .take_while(|l| !l.starts_with('#'))
            .find(|l| {
                l.starts_with('|')
                    && l.split('|')
                        .nth(2)
                        .is_some_and(|c| c.contains(&format!("`{name}`")))
            })
            .unwrap_or_else(|| panic!("{name} has no row in the README's FMU table"));
        let difference = row.split('|').nth(3).unwrap_or("").trim();
        assert!(
            !difference.is_empty(),
            "{name}'s row says no difference: {row}"
        );
    }
}

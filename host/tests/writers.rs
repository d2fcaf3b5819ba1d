//! Snapshot tests of the CSV writers: they return bytes, compared here with
//! the exact expected text.

use stopgo_host::batch::ArmSummary;
use stopgo_host::output::{curves_csv, runs_csv, trajectories_csv};
use stopgo_host::paper::{summary_csv, summary_markdown, summary_rows};
use stopgo_host::plan::Plan;
use stopgo_host::scenario::Scenario;
use stopgo_host::simulate::{RunResult, Trajectory, VehicleTrack};
use stopgo_host::stats::Estimate;
use stopgo_kernel::VehicleKind;

fn plan(text: &str) -> Plan {
    Plan::new(&Scenario::from_toml(text, "snapshot").unwrap()).unwrap()
}

fn est(mean: f64, se: f64, n: usize) -> Estimate {
    Estimate {
        mean,
        std_error: se,
        ci_low: mean - 2.0 * se,
        ci_high: mean + 2.0 * se,
        n,
    }
}

#[test]
fn trajectories_snapshot() {
    let traj = Trajectory {
        time: vec![0.0, 1.5],
        vehicles: vec![
            VehicleTrack {
                index: 0,
                kind: None,
                position: vec![44.0, 58.5],
                speed: vec![9.666666666666666, 9.666666666666666],
            },
            VehicleTrack {
                index: 1,
                kind: Some(VehicleKind::Mav),
                position: vec![22.0, 0.1 + 0.2],
                speed: vec![1e-7, 0.0],
            },
        ],
    };
    let got = String::from_utf8(trajectories_csv(&traj)).unwrap();
    assert_eq!(
        got,
        "time,vehicle,kind,position,speed\n\
         0.0,0,leader,44.0,9.666666666666666\n\
         0.0,1,MAV,22.0,1e-7\n\
         1.5,0,leader,58.5,9.666666666666666\n\
         1.5,1,MAV,0.30000000000000004,0.0\n"
    );
}

#[test]
fn curves_and_runs_snapshot_open_road() {
    let p = plan(
        "vehicles = 2\nkinds = [\"HV\", \"FCAV\"]\nmpr = 0.5\nhorizon = 3\nwarmup = 0\nruns = 2",
    );
    let summaries = vec![
        ArmSummary {
            curve: vec![est(0.25, 0.125, 2), est(0.5, 0.0625, 2)],
            headline: est(0.5, 0.0625, 2),
        },
        ArmSummary {
            curve: vec![est(0.75, 0.5, 2), est(1.0, f64::NAN, 2)],
            headline: est(1.0, f64::NAN, 2),
        },
    ];
    assert_eq!(
        String::from_utf8(curves_csv(&p, &summaries)).unwrap(),
        "kind,mpr,intelligent_vehicles,vehicle,speed_std_mean,std_error,ci95_low,ci95_high,runs\n\
         HV,0.0,0,1,0.25,0.125,0.0,0.5,2\n\
         HV,0.0,0,2,0.5,0.0625,0.375,0.625,2\n\
         FCAV,0.5,1,1,0.75,0.5,-0.25,1.75,2\n\
         FCAV,0.5,1,2,1.0,,,,2\n"
    );
    let run = |h: f64| RunResult {
        min_spacing: 17.25,
        guard_activations: 3,
        overlaps: 0,
        stopped_fraction: 0.125,
        guard_fallbacks: 1,
        wave_speed: (h > 1.0).then_some(-5.0),
        curve: vec![0.5, h],
    };
    let results = vec![vec![run(1.5), run(2.5)], vec![run(0.75), run(f64::NAN)]];
    assert_eq!(
        String::from_utf8(runs_csv(&p, &results, 0)).unwrap(),
        "kind,mpr,intelligent_vehicles,run,min_spacing,guard_activations,guard_fallbacks,overlaps,stopped_fraction,last_vehicle_speed_std,mean_vehicle_speed_std,wave_speed_kmh\n\
         HV,0.0,0,0,17.25,3,1,0,0.125,1.5,1.0,-18.0\n\
         HV,0.0,0,1,17.25,3,1,0,0.125,2.5,1.5,-18.0\n\
         FCAV,0.5,1,0,17.25,3,1,0,0.125,0.75,0.625,\n\
         FCAV,0.5,1,1,17.25,3,1,0,0.125,,,\n"
    );
}

#[test]
fn curves_snapshot_ring_and_run_offset() {
    let p = plan("road = \"ring\"\nring_length = 100\nvehicles = 4\nhorizon = 1.5\nwarmup = 0");
    let summaries = vec![ArmSummary {
        curve: vec![est(0.0, f64::NAN, 1), est(0.2, f64::NAN, 1)],
        headline: est(0.2, f64::NAN, 1),
    }];
    assert_eq!(
        String::from_utf8(curves_csv(&p, &summaries)).unwrap(),
        "kind,mpr,intelligent_vehicles,step,time,speed_spread_mean,std_error,ci95_low,ci95_high,runs\n\
         HV,0.0,0,0,0.0,0.0,,,,1\n\
         HV,0.0,0,1,1.5,0.2,,,,1\n"
    );
    let results = vec![vec![RunResult {
        min_spacing: 25.0,
        guard_activations: 0,
        overlaps: 2,
        stopped_fraction: 0.0,
        guard_fallbacks: 0,
        wave_speed: None,
        curve: vec![0.0, 0.2],
    }]];
    assert_eq!(
        String::from_utf8(runs_csv(&p, &results, 7)).unwrap(),
        "kind,mpr,intelligent_vehicles,run,min_spacing,guard_activations,guard_fallbacks,overlaps,stopped_fraction,final_speed_spread,mean_speed_spread,wave_speed_kmh\n\
         HV,0.0,0,7,25.0,0,0,2,0.0,0.2,0.1,\n"
    );
}

#[test]
fn summary_snapshot() {
    let p = plan(
        "name = \"demo\"\nvehicles = 10\nkinds = [\"HV\", \"MAV\"]\nmpr = 0.2\nhorizon = 3\nwarmup = 0\nruns = 4",
    );
    let rows = summary_rows(3, &p, &[est(4.0, 0.5, 4), est(3.0, 0.25, 4)]);
    assert_eq!(
        String::from_utf8(summary_csv(&rows)).unwrap(),
        "experiment,scenario,road,kind,mpr,intelligent,placement,metric,mean,std_error,ci95_low,ci95_high,runs,reduction_vs_all_hv_pct\n\
         3,demo,open,HV,0.0,0,random,last_vehicle_speed_std,4.0,0.5,3.0,5.0,4,0.0\n\
         3,demo,open,MAV,0.2,2,random,last_vehicle_speed_std,3.0,0.25,2.5,3.5,4,25.0\n"
    );
    assert_eq!(
        summary_markdown(&rows, "# t\n"),
        "# t\n\n## Experiment 3 (`demo`): last follower's speed std over the window (m/s)\n\n\
         | kind | MPR | intelligent | placement | runs | mean | 95 % CI | reduction vs all-HV |\n\
         |---|---|---|---|---|---|---|---|\n\
         | HV | 0 % | 0 | random | 4 | 4.0000 | 3.0000 to 5.0000 | 0.0 % |\n\
         | MAV | 20 % | 2 | random | 4 | 3.0000 | 2.5000 to 3.5000 | 25.0 % |\n"
    );
}

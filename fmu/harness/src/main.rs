//! # stopgo-fmu-harness
//!
//! Tests `stopgo.fmu` on the platform it runs on, the way an FMI importer
//! uses it: reads `modelDescription.xml` from an unpacked FMU, loads
//! `binaries/<platform>/stopgo.<so|dll|dylib>` (the folder an FMI 2 importer
//! such as fmpy picks on this platform), runs the ring and the open road
//! through the FMI 2 calls (instantiate, setup, initialization, parameters,
//! the leader-speed input, doStep with variable step sizes, get Real and
//! Integer, get/set FMU state, serialize, deserialize into a fresh instance
//! and continue) and prints one line of digests per scenario:
//!
//! ```text
//! stopgo-fmu-harness UNPACKED_FMU_DIR
//! ```
//!
//! It fails (exit 1) if any call fails or a replay from a saved state
//! differs; scripts/cross.sh runs it for linux64, win64 (under wine) and
//! aarch64 Linux (under qemu-user) and requires the same lines from each.
//! FMI 3 will be a second [`slave::Slave`] implementation run on the same
//! scenarios, loading from the FMI 3 platform tuple folder
//! (`binaries/x86_64-linux`, `aarch64-linux`, `x86_64-windows`, ...).

mod description;
mod fmi2;
mod scenario;
mod slave;

use description::ModelDescription;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The FMI 2.0 `binaries/` folder an importer looks in on this platform.
/// fmpy uses `linux64` on aarch64 Linux too, and `darwin64` on Apple silicon.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
const FMI2_PLATFORM: &str = "linux64";
#[cfg(all(windows, target_pointer_width = "64"))]
const FMI2_PLATFORM: &str = "win64";
#[cfg(target_os = "macos")]
const FMI2_PLATFORM: &str = "darwin64";
#[cfg(not(any(
    all(target_os = "linux", target_pointer_width = "64"),
    all(windows, target_pointer_width = "64"),
    target_os = "macos"
)))]
compile_error!("stopgo.fmu ships for 64-bit Linux, Windows and macOS only");

fn library_path(fmu: &Path, model_identifier: &str) -> PathBuf {
    fmu.join("binaries").join(FMI2_PLATFORM).join(format!(
        "{model_identifier}.{}",
        std::env::consts::DLL_EXTENSION
    ))
}

fn run(fmu: &Path) -> Result<(), String> {
    let xml_path = fmu.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&xml_path)
        .map_err(|e| format!("cannot read {}: {e}", xml_path.display()))?;
    let description = ModelDescription::parse(&xml)?;
    if description.fmi_version != "2.0" {
        return Err(format!(
            "{}: fmiVersion {:?}; this harness imports FMI 2.0",
            xml_path.display(),
            description.fmi_version
        ));
    }
    let library = library_path(fmu, &description.model_identifier);
    eprintln!(
        "stopgo-fmu-harness: {} ({}-{})",
        library.display(),
        std::env::consts::ARCH,
        std::env::consts::OS
    );
    let fmu = fmi2::Fmu::load(&library, description)?;
    for scenario in [scenario::ring(), scenario::open_road()] {
        let report = scenario.run(|name| fmu.instantiate(name))?;
        println!("fmi2 {report}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [fmu] = args.as_slice() else {
        eprintln!("usage: stopgo-fmu-harness UNPACKED_FMU_DIR");
        return ExitCode::from(2);
    };
    match run(Path::new(fmu)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stopgo-fmu-harness: {e}");
            ExitCode::FAILURE
        }
    }
}

//! # stopgo-fmu-harness
//!
//! Tests `stopgo.fmu` and `stopgo-fmi3.fmu` on the platform it runs on, the
//! way an FMI importer uses them: reads `modelDescription.xml` from an
//! unpacked FMU, loads `binaries/<platform>/stopgo.<so|dll|dylib>` (the
//! folder an importer such as fmpy picks on this platform for the FMU's FMI
//! version), runs the ring and the open road through the FMI 2 or FMI 3
//! calls (instantiate, setup, initialization, parameters,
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
//! FMI 3 is a second [`slave::Slave`] implementation ([`fmi3`]) run on the
//! same scenarios, loading from the FMI 3 platform tuple folder
//! (`binaries/x86_64-linux`, `aarch64-linux`, `x86_64-windows`, ...); its
//! lines start with `fmi3` and, after that word, must equal the `fmi2` ones.

mod common;
mod description;
mod fmi2;
mod fmi3;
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

/// The FMI 3.0 platform tuple of this platform (FMI 3.0 section 2.5.1.1).
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
const FMI3_PLATFORM: &str = "x86_64-linux";
#[cfg(all(target_arch = "aarch64", target_os = "linux"))]
const FMI3_PLATFORM: &str = "aarch64-linux";
#[cfg(all(target_arch = "x86_64", windows))]
const FMI3_PLATFORM: &str = "x86_64-windows";
#[cfg(all(target_arch = "x86_64", target_os = "macos"))]
const FMI3_PLATFORM: &str = "x86_64-darwin";
#[cfg(all(target_arch = "aarch64", target_os = "macos"))]
const FMI3_PLATFORM: &str = "aarch64-darwin";
#[cfg(not(any(
    all(target_arch = "x86_64", target_os = "linux"),
    all(target_arch = "aarch64", target_os = "linux"),
    all(target_arch = "x86_64", windows),
    target_os = "macos"
)))]
compile_error!("stopgo-fmi3.fmu ships for x86_64 and aarch64 Linux, x86_64 Windows and macOS");

fn library_path(fmu: &Path, platform: &str, model_identifier: &str) -> PathBuf {
    fmu.join("binaries").join(platform).join(format!(
        "{model_identifier}.{}",
        std::env::consts::DLL_EXTENSION
    ))
}

fn run(fmu: &Path) -> Result<(), String> {
    let xml_path = fmu.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&xml_path)
        .map_err(|e| format!("cannot read {}: {e}", xml_path.display()))?;
    let description = ModelDescription::parse(&xml)?;
    let fmi3 = match description.fmi_version.as_str() {
        "2.0" => false,
        "3.0" => true,
        other => {
            return Err(format!(
                "{}: fmiVersion {other:?}; this harness imports FMI 2.0 and 3.0",
                xml_path.display()
            ));
        }
    };
    let platform = if fmi3 { FMI3_PLATFORM } else { FMI2_PLATFORM };
    let library = library_path(fmu, platform, &description.model_identifier);
    eprintln!(
        "stopgo-fmu-harness: {} ({}-{})",
        library.display(),
        std::env::consts::ARCH,
        std::env::consts::OS
    );
    if fmi3 {
        let fmu = fmi3::Fmu::load(&library, description)?;
        for scenario in [scenario::ring(), scenario::open_road()] {
            let report = scenario.run(|name| fmu.instantiate(name))?;
            println!("fmi3 {report}");
        }
    } else {
        let fmu = fmi2::Fmu::load(&library, description)?;
        for scenario in [scenario::ring(), scenario::open_road()] {
            let report = scenario.run(|name| fmu.instantiate(name))?;
            println!("fmi2 {report}");
        }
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

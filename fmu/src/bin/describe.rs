//! Writes the FMU's `modelDescription.xml` and `documentation/index.html`
//! from the variable table into the folder given as the only argument
//! (fmu/build.sh calls it while assembling `stopgo.fmu`).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let (Some(dir), None) = (args.next(), args.next()) else {
        eprintln!("usage: stopgo-fmu-description OUT_DIR");
        return ExitCode::from(2);
    };
    let dir = PathBuf::from(dir);
    let files = [
        (
            dir.join("modelDescription.xml"),
            stopgo_fmu::model_description_xml().to_owned(),
        ),
        (
            dir.join("documentation").join("index.html"),
            stopgo_fmu::documentation_html(),
        ),
    ];
    for (path, text) in files {
        let written = path
            .parent()
            .map_or(Ok(()), std::fs::create_dir_all)
            .and_then(|()| std::fs::write(&path, text));
        if let Err(e) = written {
            eprintln!(
                "stopgo-fmu-description: cannot write {}: {e}",
                path.display()
            );
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

//! Writes the FMU's `modelDescription.xml` and `documentation/index.html`
//! from the variable table into the folder given as the last argument
//! (fmu/build.sh calls it while assembling each FMU): the FMI 2.0
//! description of `stopgo.fmu`, or with `--fmi3` the FMI 3.0 one of
//! `stopgo-fmi3.fmu`.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<_> = std::env::args_os().skip(1).collect();
    let (fmi3, dir) = match args.as_slice() {
        [dir] if dir != "--fmi3" => (false, dir),
        [flag, dir] if flag == "--fmi3" => (true, dir),
        _ => {
            eprintln!("usage: stopgo-fmu-description [--fmi3] OUT_DIR");
            return ExitCode::from(2);
        }
    };
    let dir = PathBuf::from(dir);
    let files = [
        (
            dir.join("modelDescription.xml"),
            if fmi3 {
                stopgo_fmu::model_description_xml_fmi3()
            } else {
                stopgo_fmu::model_description_xml()
            }
            .to_owned(),
        ),
        (
            dir.join("documentation").join("index.html"),
            if fmi3 {
                stopgo_fmu::description::documentation_html_fmi3()
            } else {
                stopgo_fmu::documentation_html()
            },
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

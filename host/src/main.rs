//! The `stopgo` binary: parses the command line, runs it, and maps errors to
//! exit codes (0 success, 1 failure, 2 bad input, 130 interrupted). No panic
//! reaches the user: one would be reported as an internal error, exit 1.
use std::process::ExitCode;
use stopgo_host::error::{EXIT_FAILURE, exit_code};

fn main() -> ExitCode {
    let outcome =
        std::panic::catch_unwind(|| stopgo_host::cli::main_with_args(std::env::args_os()));
    let code = match outcome {
        Ok(Ok(())) => 0,
        Ok(Err(error)) => {
            eprintln!("stopgo: error: {error:#}");
            exit_code(&error)
        }
        Err(_) => {
            eprintln!("stopgo: internal error (a bug: please report it with the command line)");
            EXIT_FAILURE
        }
    };
    ExitCode::from(code as u8)
}

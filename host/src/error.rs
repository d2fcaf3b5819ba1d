//! The host's two error classes beyond "something failed": bad input, which
//! is the user's to fix (exit code 2, before any work starts), and an
//! interrupted batch (exit code 130, completed runs kept in the checkpoint).
//! Everything else is an `anyhow` error with context (exit code 1). `main`
//! maps them with [`exit_code`], as ripgrep's `main.rs` does.

use std::fmt;

/// Exit code of a successful command.
pub const EXIT_OK: i32 = 0;
/// Exit code of a failure while working (I/O, ...).
pub const EXIT_FAILURE: i32 = 1;
/// Exit code of bad input: a scenario field, an option, an output folder.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code of a batch stopped by Ctrl-C or SIGTERM (128 + SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;

/// Bad input: the message names the field, the value and what is allowed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError(pub String);

impl InputError {
    /// An input error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        Self(message.into())
    }

    /// `field = value is invalid: allowed is allowed`.
    pub fn field(field: &str, value: impl fmt::Display, allowed: impl fmt::Display) -> Self {
        Self(format!(
            "{field} = {value} is invalid: allowed is {allowed}"
        ))
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// A batch stopped before it finished; its completed runs are checkpointed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Interrupted {
    /// Runs completed and saved.
    pub completed: usize,
    /// Runs in the whole batch.
    pub total: usize,
    /// How to finish it.
    pub resume_hint: String,
}

impl fmt::Display for Interrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "interrupted: {} of {} runs completed and checkpointed; finish with: {}",
            self.completed, self.total, self.resume_hint
        )
    }
}

impl std::error::Error for Interrupted {}

/// The exit code for an error chain: 2 for bad input anywhere in the chain,
/// 130 for an interruption, 1 otherwise.
pub fn exit_code(error: &anyhow::Error) -> i32 {
    for cause in error.chain() {
        if cause.is::<InputError>() {
            return EXIT_BAD_INPUT;
        }
        if cause.is::<Interrupted>() {
            return EXIT_INTERRUPTED;
        }
    }
    EXIT_FAILURE
}

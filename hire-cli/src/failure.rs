//! [`Failure`]: how a command fails, with the exit status `hire` ends with.

use hire_core::Error;

/// A command failure with its exit status: 2 for bad input (nothing was run), 1 otherwise.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub message: String,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        let code = match e {
            Error::Spec { .. } | Error::Unknown(_) | Error::Config(_) | Error::Registry(_) => 2,
            _ => 1,
        };
        Failure { code, message: e.to_string() }
    }
}

impl Failure {
    /// A bad-input failure (exit 2).
    pub fn usage(message: impl Into<String>) -> Self {
        Failure { code: 2, message: message.into() }
    }
}

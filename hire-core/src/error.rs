//! One error type for the whole toolkit; each variant prints as one line, except a spec error,
//! whose line is followed by the spec and a caret under the offending character.

use std::path::PathBuf;

/// Errors of hire. `Display` is one line saying what was wrong and how to fix it; only
/// [`Error::Spec`] adds two more, the spec string and a `^` under the position it names.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A spec string that does not parse: `message` (one line), then `caret`, the rendered two-line
    /// pointer (the spec, then `^` under byte offset `pos`'s character), so three lines in all.
    #[error("{message}\n{caret}")]
    Spec { message: String, caret: String, pos: usize },
    /// Unknown reward, fusion or env name, with suggestions.
    #[error("{0}")]
    Unknown(String),
    /// Registry inconsistency (e.g. two crates registered the same name).
    #[error("registry: {0}")]
    Registry(String),
    /// Invalid configuration value or key.
    #[error("config: {0}")]
    Config(String),
    /// Invalid argument to a function (shapes, sizes).
    #[error("invalid input: {0}")]
    Invalid(String),
    /// An environment could not be created or stepped.
    #[error("env: {0}")]
    Env(String),
    /// A reward module failed.
    #[error("reward `{name}`: {message}")]
    Reward { name: String, message: String },
    /// Non-finite values produced by a component.
    #[error("non-finite value produced by `{0}`")]
    NonFinite(String),
    /// File system errors, with the path involved.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// Anything from a backend (candle, python) converted to text.
    #[error("{0}")]
    Backend(String),
}

/// Result alias with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Attach a path to an I/O error.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
    /// A backend error from anything displayable.
    pub fn backend(e: impl std::fmt::Display) -> Self {
        Error::Backend(e.to_string())
    }
    /// A reward error naming the module.
    pub fn reward(name: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Error::Reward { name: name.into(), message: message.to_string() }
    }
}

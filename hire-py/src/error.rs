//! hire's errors as Python exceptions, and the guard every native call runs under.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    _hire,
    HireError,
    PyRuntimeError,
    "An error inside hire (a reward module, a file, the registry)."
);

/// A hire error as the Python exception a caller expects: bad names, values and shapes are
/// `ValueError`, files `OSError`, the rest `hire.HireError`.
pub fn to_py(e: hire_core::Error) -> PyErr {
    use hire_core::Error as E;
    let msg = e.to_string();
    match e {
        E::Spec { .. } | E::Unknown(_) | E::Config(_) | E::Invalid(_) | E::Env(_) => PyValueError::new_err(msg),
        E::Io { .. } => PyOSError::new_err(msg),
        _ => HireError::new_err(msg),
    }
}

/// Runs `f`, turning a hire error into its Python exception and a panic into `hire.HireError`:
/// nothing unwinds into the interpreter.
pub fn guard<T>(what: &str, f: impl FnOnce() -> hire_core::Result<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(to_py),
        Err(p) => {
            let why = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(HireError::new_err(format!("{what}: internal error (please report it): {why}")))
        }
    }
}

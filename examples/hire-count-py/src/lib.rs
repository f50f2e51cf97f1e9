//! hire's Python package with one more reward: `count` from the hire-count crate.
//!
//! The whole recipe for a third-party wheel: link the reward crate, turn off hire-py's own
//! `module` feature, and declare the extension module `hire._hire` with [`hire_py::init`].
//! maturin packs it with hire's Python sources (pyproject.toml beside this file).

use pyo3::prelude::*;

// Names the crate so that its `inventory` registration is linked in.
use hire_count as _;

#[pymodule]
#[pyo3(name = "_hire")]
fn hire_count_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    hire_py::init(m)
}

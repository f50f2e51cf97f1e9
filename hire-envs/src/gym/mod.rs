//! Python vector envs (Procgen, ALE, Gymnasium) behind hire-core's [`VecEnv`], through an
//! embedded CPython (pyo3) and zero-copy numpy borrows.
//!
//! The Python side is the small helper `hire-envs/python/hire_gym.py`, compiled into the binary:
//! it creates the env and steps it (ALE's preprocessing runs inside ale-py's C++
//! `AtariVectorEnv`, the life-loss signal in the helper). Rust fills the helper's preallocated
//! action array, borrows the returned arrays, copies observations once into its own
//! channels-last buffers (ALE's `N x 4 x 84 x 84` stack becomes `N x 84 x 84 x 4`), clips
//! training rewards (ALE) and keeps episode statistics on raw rewards.
//!
//! Set-up: `bash scripts/setup-python.sh` makes `.venv-hire`; build with `PYO3_PYTHON` pointing
//! at its python. `build.rs` adds the libpython RUNPATH and bakes the venv's site-packages in,
//! which is put first on `sys.path` at start-up (override with `HIRE_PYTHON_SITE`).
//!
//! Options come from [`EnvOptions::extra`] as keyword arguments of the Python constructor:
//! Procgen `distribution_mode` (default `"easy"`), `num_levels` (200), `start_level` (0);
//! ALE `training` (true: episodic life and reward clipping; false for evaluation),
//! `repeat_action_probability` (0.25), `noop_max` (30), `num_threads`; Gymnasium: `make` kwargs.

mod copy;

use std::ffi::CString;

use hire_core::{ActionSpace, EnvOptions, EpisodeStats, Error, ObsData, ObsRef, ObsSpace, Result, VecEnv};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyList, PyTuple};

use crate::bridge_stub::{Backend, parse};
use copy::Layout;

const HELPER: &str = include_str!("../../python/hire_gym.py");

/// The helper module, loaded once per process (after the venv's site-packages is on `sys.path`).
static MODULE: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn helper(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    let module = MODULE.get_or_try_init(py, || -> PyResult<_> {
        // CPython finds its standard library through `python3` on PATH: another one there
        // (e.g. Debian's /usr/bin/python3) gives a mismatched stdlib and baffling import errors.
        let base: String = py.import("sys")?.getattr("base_prefix")?.extract()?;
        if let Some(built) = option_env!("HIRE_PY_BASE_PREFIX").filter(|b| *b != base) {
            return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                "the embedded CPython took its standard library from {base} (the `python3` first on PATH), \
                 but hire was built against {built}: put the venv's bin/ first on PATH (see scripts/setup-python.sh)"
            )));
        }
        let site = std::env::var("HIRE_PYTHON_SITE").ok().or_else(|| option_env!("HIRE_PY_SITE").map(String::from));
        if let Some(site) = site.filter(|s| std::path::Path::new(s).is_dir()) {
            let path = py.import("sys")?.getattr("path")?.cast_into::<PyList>()?;
            if !path.contains(&site)? {
                path.insert(0, &site)?;
            }
            // Also runs the venv's .pth files.
            py.import("site")?.call_method1("addsitedir", (&site,))?;
        }
        let code = CString::new(HELPER)?;
        Ok(PyModule::from_code(py, &code, c"hire_gym.py", c"hire_gym")?.unbind())
    })?;
    Ok(module.bind(py))
}

/// A one-line [`Error::Env`] naming the env and the Python error, with a set-up hint when a
/// package is missing.
fn env_error(id: &str, err: PyErr) -> Error {
    let text = err.to_string().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ");
    let hint = Python::attach(|py| err.is_instance_of::<pyo3::exceptions::PyImportError>(py));
    let hint = if hint {
        " (set up the venv: `bash scripts/setup-python.sh`, then export the variables it prints)"
    } else {
        ""
    };
    Error::Env(format!("`{id}`: {text}{hint}"))
}

/// A batch of Python envs stepped together; see the [module docs](self).
pub struct PyVecEnv {
    id: String,
    env: Py<PyAny>,
    actions: Py<PyArray1<i32>>,
    num_envs: usize,
    obs_space: ObsSpace,
    action_space: ActionSpace,
    layout: Layout,
    clip_rewards: bool,
    obs: ObsData,
    final_obs: ObsData,
    /// Whether `final_obs` differs from `obs` (some episode ended and its last frame is known).
    final_differs: bool,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    finished: Vec<EpisodeStats>,
    ep_return: Vec<f64>,
    ep_length: Vec<u64>,
}

impl std::fmt::Debug for PyVecEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyVecEnv").field("id", &self.id).field("num_envs", &self.num_envs).finish_non_exhaustive()
    }
}

impl PyVecEnv {
    /// Builds `procgen:<game>`, `ale:<Game>` or `gym:<id>` with `opts.num_envs` envs.
    pub fn new(id: &str, opts: &EnvOptions) -> Result<Self> {
        let (backend, name) = parse(id).ok_or_else(|| {
            Error::Unknown(format!("`{id}` is not a bridge id (procgen:<game>, ale:<Game>, gym:<id>)"))
        })?;
        if opts.num_envs == 0 {
            return Err(Error::Invalid(format!("`{id}`: num_envs must be at least 1")));
        }
        if opts.fully_observable {
            return Err(Error::Config(format!("`{id}`: fully_observable is a MiniGrid option")));
        }
        let extra = match &opts.extra {
            serde_json::Value::Null => "{}".to_owned(),
            v @ serde_json::Value::Object(_) => v.to_string(),
            v => return Err(Error::Config(format!("`{id}`: env options must be a JSON object, got {v}"))),
        };
        Python::attach(|py| Self::build(py, id, backend, &name, opts.num_envs, &extra)).map_err(|e| env_error(id, e))
    }

    fn build(py: Python<'_>, id: &str, backend: Backend, name: &str, n: usize, extra: &str) -> PyResult<Self> {
        let kwargs = py.import("json")?.call_method1("loads", (extra,))?;
        let env = helper(py)?.call_method1("make", (backend.prefix(), name, n, kwargs))?;
        let n_actions: usize = env.getattr("n_actions")?.extract()?;
        let shape: Vec<usize> = env.getattr("obs_shape")?.extract()?;
        let layout: String = env.getattr("layout")?.extract()?;
        let dtype: String = env.getattr("obs_dtype")?.extract()?;
        let layout = Layout::new(&layout, &shape)?;
        let obs_space = match (layout, dtype.as_str()) {
            (Layout::Vec { len }, "float32") => ObsSpace::vector(len),
            (Layout::Hwc { h, w, c } | Layout::Chw { h, w, c }, "uint8") => ObsSpace::image(h, w, c, 255.0),
            _ => {
                return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "unsupported observations: layout {layout:?}, dtype {dtype}"
                )));
            }
        };
        let actions = env.getattr("actions")?.cast_into::<PyArray1<i32>>()?.unbind();
        let len = n * obs_space.len();
        Ok(Self {
            id: id.to_owned(),
            clip_rewards: env.getattr("clip_rewards")?.extract()?,
            env: env.unbind(),
            actions,
            num_envs: n,
            action_space: ActionSpace { n: n_actions },
            layout,
            obs: ObsData::zeros(obs_space.dtype, len),
            final_obs: ObsData::zeros(obs_space.dtype, len),
            final_differs: false,
            obs_space,
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            finished: Vec::new(),
            ep_return: vec![0.0; n],
            ep_length: vec![0; n],
        })
    }

    /// The env id this was built from.
    pub fn id(&self) -> &str {
        &self.id
    }

    fn reset_py(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let obs = self.env.bind(py).call_method1(pyo3::intern!(py, "reset"), (seed,))?;
        copy::obs_into(&obs, self.layout, self.num_envs, &mut self.obs, None)
    }

    fn step_py(&mut self, py: Python<'_>, actions: &[u32]) -> PyResult<()> {
        {
            let array = self.actions.bind(py);
            let mut dst = array.try_readwrite()?;
            for (d, &a) in dst.as_slice_mut()?.iter_mut().zip(actions) {
                // In range: checked against the action space (< n < i32::MAX) by `step`.
                *d = a as i32;
            }
        }
        let out = self.env.bind(py).call_method0(pyo3::intern!(py, "step"))?;
        let out = out.cast_into::<PyTuple>()?;
        copy::obs_into(&out.get_item(0)?, self.layout, self.num_envs, &mut self.obs, None)?;
        let raw: PyReadonlyArray1<f32> = out.get_item(1)?.extract()?;
        let term: PyReadonlyArray1<bool> = out.get_item(2)?.extract()?;
        let trunc: PyReadonlyArray1<bool> = out.get_item(3)?.extract()?;
        let ended: PyReadonlyArray1<bool> = out.get_item(4)?.extract()?;
        let (raw, ended) = (raw.as_slice()?, ended.as_slice()?);
        copy::bools_into(term.as_slice()?, &mut self.terminated)?;
        copy::bools_into(trunc.as_slice()?, &mut self.truncated)?;
        if raw.len() != self.num_envs || ended.len() != self.num_envs {
            return Err(pyo3::exceptions::PyValueError::new_err("step() returned arrays of the wrong length"));
        }
        let final_obs = out.get_item(5)?;
        self.final_differs = !final_obs.is_none() && ended.iter().any(|&e| e);
        if self.final_differs {
            self.final_obs.write_at(0, self.obs.as_ref());
            copy::obs_into(&final_obs, self.layout, self.num_envs, &mut self.final_obs, Some(ended))?;
        }
        let success = out.get_item(6)?;
        let success: Option<PyReadonlyArray1<bool>> = if success.is_none() { None } else { Some(success.extract()?) };
        let success = success.as_ref().map(|s| s.as_slice()).transpose()?;
        self.finished.clear();
        for i in 0..self.num_envs {
            let r = raw[i];
            self.ep_return[i] += f64::from(r);
            self.ep_length[i] += 1;
            // Atari training rewards are clipped to their sign; episode scores stay raw.
            self.rewards[i] = if self.clip_rewards { clip(r) } else { r };
            if ended[i] {
                self.finished.push(EpisodeStats {
                    env: i,
                    ret: self.ep_return[i],
                    length: self.ep_length[i],
                    success: success.is_some_and(|s| s.get(i).copied().unwrap_or(false)),
                });
                self.ep_return[i] = 0.0;
                self.ep_length[i] = 0;
            }
        }
        Ok(())
    }
}

fn clip(r: f32) -> f32 {
    if r > 0.0 {
        1.0
    } else if r < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl VecEnv for PyVecEnv {
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    fn obs_space(&self) -> ObsSpace {
        self.obs_space.clone()
    }

    fn action_space(&self) -> ActionSpace {
        self.action_space
    }

    fn reset(&mut self, seed: u64) -> Result<()> {
        let r = Python::attach(|py| self.reset_py(py, seed));
        r.map_err(|e| env_error(&self.id, e))?;
        self.final_differs = false;
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.finished.clear();
        self.ep_return.fill(0.0);
        self.ep_length.fill(0);
        Ok(())
    }

    fn step(&mut self, actions: &[u32]) -> Result<()> {
        if actions.len() != self.num_envs {
            return Err(Error::Invalid(format!("`{}`: {} actions for {} envs", self.id, actions.len(), self.num_envs)));
        }
        if let Some(&a) = actions.iter().find(|&&a| a as usize >= self.action_space.n) {
            return Err(Error::Invalid(format!("`{}`: action {a} out of range 0..{}", self.id, self.action_space.n)));
        }
        let r = Python::attach(|py| self.step_py(py, actions));
        r.map_err(|e| env_error(&self.id, e))
    }

    fn obs(&self) -> ObsRef<'_> {
        self.obs.as_ref()
    }

    fn final_obs(&self) -> ObsRef<'_> {
        if self.final_differs { self.final_obs.as_ref() } else { self.obs.as_ref() }
    }

    fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    fn finished(&self) -> &[EpisodeStats] {
        &self.finished
    }
}

#[cfg(test)]
mod tests {
    use super::clip;

    #[test]
    fn clips_to_the_sign() {
        assert_eq!([clip(3.0), clip(-0.5), clip(0.0)], [1.0, -1.0, 0.0]);
    }
}

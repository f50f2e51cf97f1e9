//! Python vector envs (Procgen, ALE, Gymnasium) behind hire-core's [`VecEnv`], through an
//! embedded CPython (pyo3) and zero-copy numpy borrows.
//!
//! The Python side is the small helper `hire-envs/python/hire_gym.py`, compiled into the binary:
//! it creates and resets the env. Each step, Rust fills the helper's preallocated action array,
//! calls the package's own vector env (`act` + `observe` for gym3 / Procgen, `step` for ale-py
//! and Gymnasium), borrows the returned arrays and copies observations once into its own
//! channels-last buffers (ALE's `N x 4 x 84 x 84` stack becomes `N x 84 x 84 x 4`). ALE's
//! preprocessing (frame skip 4 with max-pooling, grey 84x84, 4 stacked frames, up to 30 no-op
//! starts, fire reset, sticky actions 0.25) runs inside ale-py's C++ `AtariVectorEnv`; in
//! training mode Rust adds episodic life (a lost life sets `terminated` while the game goes on)
//! and clips rewards to their sign, while [`EpisodeStats`] keep whole-game raw scores.
//!
//! Auto-reset: Gymnasium runs with `AutoresetMode::SAME_STEP` and ale-py with `"SameStep"`, so
//! `obs` is the new episode's first observation and `final_obs` the true last one (from the
//! info's `final_obs`). Procgen resets inside `act` and never shows its terminal frame, so
//! there `final_obs` equals `obs` (those transitions are `terminated`, so no bootstrap is lost).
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

use hire_core::{ActionSpace, EnvOptions, EpisodeStats, Error, ObsData, ObsRef, ObsSpace, Result, StepOutcome, VecEnv};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::bridge_ids::{Backend, parse};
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
    backend: Backend,
    /// The helper object (`hire_gym.Procgen` / `Atari` / `Gymnasium`).
    helper: Py<PyAny>,
    /// The package's vector env, `helper.env` (Procgen's is replaced on reset).
    raw: Py<PyAny>,
    actions: Py<PyArray1<i32>>,
    num_envs: usize,
    obs_space: ObsSpace,
    action_space: ActionSpace,
    layout: Layout,
    /// ALE training mode: episodic life and clipped rewards.
    training: bool,
    obs: ObsData,
    final_obs: ObsData,
    /// Whether `final_obs` differs from `obs` (some episode ended and its last frame is known).
    final_differs: bool,
    out: StepOutcome,
    raw_rewards: Vec<f32>,
    /// Envs reset within the last step (their episode is in `out.finished`).
    ended: Vec<bool>,
    success: Vec<bool>,
    lives: Vec<i32>,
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
            backend,
            training: env.getattr("training")?.extract()?,
            raw: env.getattr("env")?.unbind(),
            helper: env.unbind(),
            actions,
            num_envs: n,
            action_space: ActionSpace { n: n_actions },
            layout,
            obs: ObsData::zeros(obs_space.dtype, len),
            final_obs: ObsData::zeros(obs_space.dtype, len),
            final_differs: false,
            obs_space,
            out: StepOutcome::new(n),
            raw_rewards: vec![0.0; n],
            ended: vec![false; n],
            success: vec![false; n],
            lives: vec![0; n],
            ep_return: vec![0.0; n],
            ep_length: vec![0; n],
        })
    }

    /// The env id this was built from.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The Python helper object (`hire_gym.Procgen` / `Atari` / `Gymnasium`); its `env`
    /// attribute is the package's own vector env.
    pub fn python_object(&self) -> &Py<PyAny> {
        &self.helper
    }

    /// Steps whatever `helper.env` is now, e.g. after wrapping it from Python (the bench times
    /// the package's own calls that way); a `reset` reads it again too.
    pub fn reload_python_env(&mut self) -> Result<()> {
        let env = Python::attach(|py| self.helper.bind(py).getattr(intern!(py, "env")).map(Bound::unbind));
        self.raw = env.map_err(|e| env_error(&self.id, e))?;
        Ok(())
    }

    fn reset_py(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let helper = self.helper.bind(py);
        let obs = helper.call_method1(intern!(py, "reset"), (seed,))?;
        copy::obs_into(&obs, self.layout, self.num_envs, &mut self.obs, None)?;
        self.raw = helper.getattr(intern!(py, "env"))?.unbind();
        if self.backend == Backend::Ale {
            let lives: PyReadonlyArray1<i32> = helper.getattr(intern!(py, "lives"))?.extract()?;
            copy::same_len_into(lives.as_slice()?, &mut self.lives)?;
        }
        Ok(())
    }

    /// One step of the package's env; fills obs, raw rewards, flags, `ended`, `success` and,
    /// where known, the final observations of the ended envs.
    fn step_py(&mut self, py: Python<'_>, actions: &[u32]) -> PyResult<()> {
        let array = self.actions.bind(py);
        {
            let mut dst = array.try_readwrite()?;
            for (d, &a) in dst.as_slice_mut()?.iter_mut().zip(actions) {
                // In range: checked against the action space (< n < i32::MAX) by `step`.
                *d = a as i32;
            }
        }
        let raw = self.raw.bind(py);
        self.final_differs = false;
        self.success.fill(false);
        match self.backend {
            Backend::Procgen => {
                raw.call_method1(intern!(py, "act"), (array,))?;
                let out = raw.call_method0(intern!(py, "observe"))?.cast_into::<PyTuple>()?;
                let ob = out.get_item(1)?.get_item(intern!(py, "rgb"))?;
                copy::obs_into(&ob, self.layout, self.num_envs, &mut self.obs, None)?;
                copy::f32s_into(&out.get_item(0)?, &mut self.raw_rewards)?;
                let first: PyReadonlyArray1<bool> = out.get_item(2)?.extract()?;
                copy::same_len_into(first.as_slice()?, &mut self.ended)?;
                self.out.terminated.copy_from_slice(&self.ended);
                self.out.truncated.fill(false);
                if self.ended.contains(&true) {
                    self.procgen_success(py)?;
                }
            }
            Backend::Ale | Backend::Gym => {
                let out = raw.call_method1(intern!(py, "step"), (array,))?.cast_into::<PyTuple>()?;
                let mut obs = out.get_item(0)?;
                if self.backend == Backend::Gym && !copy::is_batch_of(&obs, self.obs_space.dtype, self.num_envs)? {
                    obs = self.helper.bind(py).call_method1(intern!(py, "cast"), (obs,))?;
                }
                copy::obs_into(&obs, self.layout, self.num_envs, &mut self.obs, None)?;
                copy::f32s_into(&out.get_item(1)?, &mut self.raw_rewards)?;
                let term: PyReadonlyArray1<bool> = out.get_item(2)?.extract()?;
                let trunc: PyReadonlyArray1<bool> = out.get_item(3)?.extract()?;
                copy::same_len_into(term.as_slice()?, &mut self.out.terminated)?;
                copy::same_len_into(trunc.as_slice()?, &mut self.out.truncated)?;
                for i in 0..self.num_envs {
                    self.ended[i] = self.out.terminated[i] || self.out.truncated[i];
                }
                let info = out.get_item(4)?.cast_into::<PyDict>()?;
                if self.backend == Backend::Ale {
                    let lives = info.get_item(intern!(py, "lives"))?;
                    let lives: PyReadonlyArray1<i32> =
                        lives.ok_or_else(|| PyValueError::new_err("no `lives` in the info"))?.extract()?;
                    let lives = lives.as_slice()?;
                    if self.training && lives.len() == self.num_envs {
                        for i in 0..self.num_envs {
                            // Episodic life (baselines' EpisodicLifeEnv): a lost life ends the
                            // learner's episode; only a real game over resets.
                            self.out.terminated[i] |= !self.ended[i] && lives[i] < self.lives[i];
                        }
                    }
                    copy::same_len_into(lives, &mut self.lives)?;
                }
                if self.ended.contains(&true) {
                    self.final_from_info(py, &info)?;
                }
            }
        }
        Ok(())
    }

    /// Procgen's `prev_level_complete` of the ended envs: gym3's info buffer (filled by
    /// `observe`, read in place), or `get_info()`'s per-env dicts where that is not there.
    fn procgen_success(&mut self, py: Python<'_>) -> PyResult<()> {
        let raw = self.raw.bind(py);
        let key = intern!(py, "prev_level_complete");
        let buffer = raw.getattr(intern!(py, "_info")).ok().and_then(|d| d.get_item(key).ok());
        if let Some(done) = buffer.as_ref().and_then(|b| b.cast::<PyArray1<u8>>().ok()) {
            let done = done.try_readonly()?;
            for (s, (&d, &e)) in self.success.iter_mut().zip(done.as_slice()?.iter().zip(&self.ended)) {
                *s = e && d == 1;
            }
            return Ok(());
        }
        let info = raw.call_method0(intern!(py, "get_info"))?;
        for i in (0..self.num_envs).filter(|&i| self.ended[i]) {
            let done = info.get_item(i)?.cast_into::<PyDict>()?.get_item(key)?;
            self.success[i] = done.map(|d| d.extract::<i64>()).transpose()? == Some(1);
        }
        Ok(())
    }

    /// Copies the info's `final_obs` rows of the ended envs over a copy of `obs`: ale-py gives
    /// one batched array, Gymnasium an object array of per-env observations.
    fn final_from_info(&mut self, py: Python<'_>, info: &Bound<'_, PyDict>) -> PyResult<()> {
        let Some(fin) = info.get_item(intern!(py, "final_obs"))? else { return Ok(()) };
        self.final_obs.write_at(0, self.obs.as_ref());
        if self.backend == Backend::Ale {
            copy::obs_into(&fin, self.layout, self.num_envs, &mut self.final_obs, Some(&self.ended))?;
        } else {
            let helper = self.helper.bind(py);
            for i in (0..self.num_envs).filter(|&i| self.ended[i]) {
                let row = helper.call_method1(intern!(py, "cast"), (fin.get_item(i)?,))?;
                copy::row_into(&row, self.layout, &mut self.final_obs, i)?;
            }
        }
        self.final_differs = true;
        Ok(())
    }

    /// Rewards, clipping and episode statistics from what `step_py` read.
    fn account(&mut self) {
        self.out.finished.clear();
        for i in 0..self.num_envs {
            let r = self.raw_rewards[i];
            self.ep_return[i] += f64::from(r);
            self.ep_length[i] += 1;
            // Atari training rewards are clipped to their sign; episode scores stay raw.
            self.out.rewards[i] = if self.training { clip(r) } else { r };
            if self.ended[i] {
                self.out.finished.push(EpisodeStats {
                    env: i,
                    ret: self.ep_return[i],
                    length: self.ep_length[i],
                    success: self.success[i],
                    coverage: None,
                });
                self.ep_return[i] = 0.0;
                self.ep_length[i] = 0;
            }
        }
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
        self.out.clear();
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
        r.map_err(|e| env_error(&self.id, e))?;
        self.account();
        Ok(())
    }

    fn obs(&self) -> ObsRef<'_> {
        self.obs.as_ref()
    }

    fn final_obs(&self) -> ObsRef<'_> {
        if self.final_differs { self.final_obs.as_ref() } else { self.obs.as_ref() }
    }

    fn outcome(&self) -> &StepOutcome {
        &self.out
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

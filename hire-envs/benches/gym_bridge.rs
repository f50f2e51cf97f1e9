//! Cost of the Python bridge per batched step, over the raw Python vector env's own stepping.
//!
//! For Procgen (maze, 64 envs) and ALE (Phoenix, 8 envs): the package's vector env inside the
//! bridge stepped in a Python loop (`act` + `observe`, or `step`, timed in Python with
//! `perf_counter`) against the same env instance stepped through `VecEnv::step` (helper call,
//! numpy borrows, the observation copy into channels-last buffers, episode statistics).
//!
//! ```text
//! eval "$(bash scripts/setup-python.sh)"
//! cargo bench -p hire-envs --features python --bench gym_bridge [-- PAIRS CHUNK]
//! ```

use std::ffi::CString;
use std::time::Instant;

use hire_core::{EnvOptions, VecEnv};
use hire_envs::gym::PyVecEnv;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// Steps the package's own vector env (the one inside the bridge) in a Python loop; returns
/// seconds.
const RAW: &str = r#"
import time

def stepper(kind, env):
    if kind == "procgen":
        def step(a):
            env.act(a)
            return env.observe()
        return step
    return env.step

class Timed:
    """Wraps the package's env inside the bridge, adding up the time of its stepping calls."""

    def __init__(self, env, names):
        self._env, self._names, self.spent = env, names, 0.0

    def __getattr__(self, name):
        attr = getattr(self._env, name)
        if name not in self._names:
            return attr
        def timed(*args):
            t = time.perf_counter()
            out = attr(*args)
            self.spent += time.perf_counter() - t
            return out
        return timed

def time_raw(step, actions, start, stop):
    t = time.perf_counter()
    for a in actions[start:stop]:
        step(a)
    return time.perf_counter() - t
"#;

fn actions(steps: usize, n: usize, n_actions: usize) -> Vec<Vec<u32>> {
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    (0..steps)
        .map(|_| {
            (0..n)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x % n_actions as u64) as u32
                })
                .collect()
        })
        .collect()
}

fn time_bridge(env: &mut dyn VecEnv, actions: &[Vec<u32>]) -> f64 {
    let t = Instant::now();
    for a in actions {
        env.step(a).unwrap();
    }
    t.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(kind: &str, id: &str, n: usize, pairs: usize, chunk: usize) -> PyResult<()> {
    let opts = EnvOptions { num_envs: n, ..Default::default() };
    let mut env = PyVecEnv::new(id, &opts).unwrap_or_else(|e| panic!("{e}"));
    env.reset(0).unwrap();
    let acts = actions((pairs + 1) * chunk, n, env.action_space().n);
    let (raw_step, py_actions, time_raw) = Python::attach(|py| -> PyResult<_> {
        let code = CString::new(RAW)?;
        let module = PyModule::from_code(py, &code, c"gym_bridge_bench.py", c"gym_bridge_bench")?;
        let np = py.import("numpy")?;
        let list: Vec<Bound<'_, PyAny>> = acts
            .iter()
            .map(|a| {
                let kw = PyDict::new(py);
                kw.set_item("dtype", "int32")?;
                np.call_method("array", (a.clone(),), Some(&kw))
            })
            .collect::<PyResult<_>>()?;
        let list = PyList::new(py, list)?.unbind();
        let raw_env = env.python_object().bind(py).getattr("env")?;
        Ok((module.call_method1("stepper", (kind, raw_env))?.unbind(), list, module.getattr("time_raw")?.unbind()))
    })?;
    // Paired chunks on the same env instance, raw then bridge, so both see the same load
    // (this machine is shared) and the same mix of episode resets.
    let (mut raw, mut bridge) = (Vec::with_capacity(pairs), Vec::with_capacity(pairs));
    for p in 0..=pairs {
        let range = p * chunk..(p + 1) * chunk;
        let r: f64 = Python::attach(|py| {
            time_raw.bind(py).call1((raw_step.bind(py), py_actions.bind(py), range.start, range.end))?.extract()
        })?;
        let b = time_bridge(&mut env, &acts[range]);
        // The first pair is a warm-up.
        if p > 0 {
            raw.push(r);
            bridge.push(b);
        }
    }
    let steps = (pairs * chunk) as f64;
    let (raw_us, bridge_us) = (raw.iter().sum::<f64>() / steps * 1e6, bridge.iter().sum::<f64>() / steps * 1e6);
    let paired = median(raw.iter().zip(&bridge).map(|(r, b)| b / r - 1.0).collect());
    println!(
        "{id:<13} x{n:<3} A/B: raw python {raw_us:>7.1} us/step, bridge {bridge_us:>7.1} us/step, \
         overhead {:>+6.2}% (median of pairs {:>+6.2}%), {:>6.0} env-steps/s through the bridge",
        (bridge_us / raw_us - 1.0) * 100.0,
        paired * 100.0,
        n as f64 / (bridge_us * 1e-6),
    );

    // The same steps seen from both sides: the env's own stepping calls timed in Python inside
    // each bridged step, so load spikes hit both numbers alike.
    let names: &[&str] = if kind == "procgen" { &["act", "observe"] } else { &["step"] };
    let timed = Python::attach(|py| -> PyResult<_> {
        let module = PyModule::import(py, "gym_bridge_bench")?;
        let helper = env.python_object().bind(py);
        let timed = module.getattr("Timed")?.call1((helper.getattr("env")?, names.to_vec()))?;
        helper.setattr("env", &timed)?;
        Ok(timed.unbind())
    })?;
    env.reload_python_env().unwrap_or_else(|e| panic!("{e}"));
    let wall = time_bridge(&mut env, &acts[chunk..]);
    let inner: f64 = Python::attach(|py| timed.bind(py).getattr("spent")?.extract())?;
    let (wall_us, inner_us) = (wall / steps * 1e6, inner / steps * 1e6);
    println!(
        "{id:<13} x{n:<3} in-step: env's own calls {inner_us:>7.1} us/step, bridge step {wall_us:>7.1} us/step, \
         bridge cost {:>5.1} us/step = {:>+6.2}%, {:>6.0} env-steps/s",
        wall_us - inner_us,
        (wall / inner - 1.0) * 100.0,
        n as f64 / (wall_us * 1e-6),
    );
    Ok(())
}

fn main() -> PyResult<()> {
    // `cargo bench` passes `--bench`; plain numbers are PAIRS and CHUNK (steps per timed chunk).
    let nums: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let pairs = nums.first().copied().unwrap_or(60).max(1);
    let chunk = nums.get(1).copied().unwrap_or(10).max(1);
    bench("procgen", "procgen:maze", 64, pairs, chunk)?;
    bench("ale", "ale:Phoenix", 8, pairs, chunk)?;
    Ok(())
}

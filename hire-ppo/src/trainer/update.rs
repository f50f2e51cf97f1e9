//! One PPO update, in the order of CleanRL's ppo.py ([`Trainer::update`]): rollout, intrinsic
//! rewards, GAE, epochs of shuffled minibatches, metrics; plus the warm-up before the first and
//! acting for evaluation.

use std::ops::ControlFlow;
use std::time::Instant;

use super::learner::{Learner, beside};
use super::state::Trainer;
use crate::agent::{argmax, sample_categorical};
use crate::config::{IntNorm, RewardMode};
use crate::gae::{GaeInput, gae, next_values};
use crate::loss::LossStats;
use crate::metrics::{ComponentMetric, MetricsRecord, Timing};
use hire_core::{Error, ObsData, ObsRef, Result, RewardMatrix};

/// One reward stream of the critic (one value head): rewards `T x N`, discount, whether its
/// returns end with the episode, and its weight in the policy's advantage.
struct Stream {
    rewards: Vec<f32>,
    gamma: f32,
    episodic: bool,
    weight: f32,
}

/// What the epochs leave for the metrics: mean loss statistics and grad norm over minibatches.
struct Fit {
    stats: LossStats,
    grad_norm: f32,
}

impl Trainer {
    /// Does this update call the reward hook?
    fn uses_hook(&self) -> bool {
        self.st.mode != RewardMode::Extrinsic && !self.hook.is_extrinsic()
    }

    /// Warm-up (when a module wants it) and the env reset that starts training.
    fn start(&mut self) -> Result<()> {
        let n = self.cfg.num_envs;
        if self.uses_hook() && self.hook.wants_obs_warmup() {
            // Uniformly random actions; observations fed in chunks of one rollout length, as
            // the library's init_normalization does. Not counted as training steps.
            let steps = self.cfg.warmup_steps_per_env();
            let len = self.rollout.obs_len();
            let mut buf = ObsData::zeros(self.rollout.obs_space.dtype, self.cfg.num_steps * n * len);
            let a = self.env.action_space().n as u32;
            self.env.reset(self.cfg.seed ^ 0x9e37_79b9_7f4a_7c15)?;
            let mut filled = 0;
            for _ in 0..steps {
                let actions: Vec<u32> = (0..n).map(|_| self.st.rng.below(a)).collect();
                self.env.step(&actions)?;
                buf.write_at(filled * n * len, self.env.obs());
                filled += 1;
                if filled == self.cfg.num_steps {
                    self.hook.warmup(buf.as_ref(), filled * n)?;
                    filled = 0;
                }
            }
            if filled > 0 {
                self.hook.warmup(buf.as_ref().slice(0, filled * n * len), filled * n)?;
            }
        }
        self.st.env_seed = self.cfg.seed;
        self.env.reset(self.st.env_seed)?;
        self.action_log.clear();
        self.st.episode_start = vec![true; n];
        self.st.started = true;
        Ok(())
    }

    /// Train until `total_steps` environment steps (global, across phases) or until `on_update`
    /// breaks. `on_update` sees each update's record (write it, print progress, check Ctrl-C).
    /// Checkpoints are written after the callback, so a checkpoint's metrics are on disk.
    pub fn train_until(
        &mut self,
        total_steps: u64,
        on_update: &mut dyn FnMut(&MetricsRecord) -> ControlFlow<()>,
    ) -> Result<()> {
        if !self.st.started {
            self.start()?;
        }
        let mut saved_at = None;
        let mut last_save = Instant::now();
        while self.st.global_step < total_steps {
            let rec = self.update()?;
            let stop = on_update(&rec).is_break();
            let every = self.cfg.checkpoint_every;
            let minutes = self.cfg.checkpoint_minutes;
            let due = (every > 0 && self.st.update.is_multiple_of(every))
                || (minutes > 0.0 && last_save.elapsed().as_secs_f64() >= minutes * 60.0);
            if let Some(dir) = self.checkpoint_dir.clone()
                && due
            {
                self.save_checkpoint(&dir)?;
                saved_at = Some(self.st.update);
                last_save = Instant::now();
            }
            if stop {
                break;
            }
        }
        if let Some(dir) = self.checkpoint_dir.clone()
            && saved_at != Some(self.st.update)
        {
            self.save_checkpoint(&dir)?;
        }
        Ok(())
    }

    /// One rollout and one PPO update, on the trainer's workers (`hire_nn::par`).
    pub fn update(&mut self) -> Result<MetricsRecord> {
        let workers = self.workers.clone();
        workers.run(|| self.update_here())
    }

    /// [`update`](Self::update) on a worker: the whole update, section by section in ppo.py's
    /// order (each section's helper follows below).
    fn update_here(&mut self) -> Result<MetricsRecord> {
        if !self.st.started {
            self.start()?;
        }
        let t_all = Instant::now();
        let mut time = Timing::default();
        let u = self.st.update;
        let lr = self.annealed_lr();
        self.opt.set_lr(lr);
        let beta = self.cfg.beta(u);
        let use_hook = self.uses_hook();
        self.rollout.update = u;
        self.rollout.t0 = u * self.cfg.num_steps as u64;

        // ---- Rollout: `num_steps` env steps, one batched policy forward per step.
        self.rollout_steps(use_hook, &mut time)?;

        // ---- Intrinsic rewards: the hook's fused `f(I)` over the finished rollout.
        let (mut fused, components) = if use_hook { self.intrinsic_rewards(&mut time)? } else { (None, Vec::new()) };
        let intrinsic_mean = fused.as_ref().map(|f| f.mean()).unwrap_or(0.0);

        // ---- GAE per value head, on `ext_scale * E` and `beta_u * f(I)` (`streams`).
        let t_gae = Instant::now();
        if let Some(f) = fused.as_mut() {
            self.scale_intrinsic(&mut f.data);
        }
        let (advantages, returns, adv_int_std) =
            self.advantages(fused.as_ref().map(|f| f.data.as_slice()), beta as f32)?;
        let adv_std = hire_core::rollout::std(&advantages);
        let gae_s = t_gae.elapsed().as_secs_f64();

        // ---- Epochs of shuffled minibatches, while the other workers train the reward modules
        // on the same rollout (`beside`). Each side is lent what it needs: the hook's jobs their
        // modules and the rollout, PPO the agent, its optimiser, the shuffle RNG and the rollout.
        let Trainer { cfg, hook, agent, opt, st, rollout, logp, values, .. } = self;
        let (cfg, rollout) = (&*cfg, &*rollout);
        let jobs = if use_hook { hook.update_jobs(rollout) } else { Vec::new() };
        let coefs = cfg.loss_coefs(adv_std, agent.heads(), st.mode);
        let mut learner = Learner { cfg, agent, opt, mode: st.mode, rollout, logp, values, coefs };
        let rng = &mut st.rng;
        let epochs = || -> Result<Fit> {
            let mut inds: Vec<usize> = (0..cfg.batch_size()).collect();
            let (mut sum, mut grad_sum, mut count) = (LossStats::default(), 0f32, 0usize);
            for _epoch in 0..cfg.update_epochs {
                rng.shuffle(&mut inds);
                let (mut epoch_kl, mut epoch_n) = (0f32, 0usize);
                for rows in inds.chunks(cfg.minibatch_size) {
                    let (s, grad_norm) = learner.minibatch_step(rows, &advantages, &returns)?;
                    sum.add(&s);
                    grad_sum += grad_norm;
                    count += 1;
                    epoch_kl += s.approx_kl;
                    epoch_n += 1;
                }
                // CleanRL's early stop, checked after each epoch.
                if cfg.target_kl > 0.0 && (epoch_kl / epoch_n.max(1) as f32) as f64 > cfg.target_kl {
                    break;
                }
            }
            let c = count.max(1) as f32;
            Ok(Fit { stats: sum.divided(c), grad_norm: grad_sum / c })
        };
        let (fit, ppo_s, hook_s) = beside(jobs, cfg.resolved_threads(), epochs)?;
        (time.ppo_s, time.reward_update_s) = (gae_s + ppo_s, hook_s);

        // ---- Metrics of the update.
        let ev = explained_variance(&self.values, &returns, self.agent.heads());
        self.st.update += 1;
        time.total_s = t_all.elapsed().as_secs_f64();
        let scale = AdvScale { std: adv_std, int_std: adv_int_std };
        Ok(self.record(u, lr, beta, fit, ev, scale, intrinsic_mean, components, time))
    }

    /// The learning rate of this update: annealed linearly over the phase when `anneal_lr`, as
    /// CleanRL's `frac = 1 - (iteration - 1) / num_iterations`.
    fn annealed_lr(&self) -> f64 {
        if !self.cfg.anneal_lr {
            return self.cfg.lr;
        }
        let done = self.st.update.saturating_sub(self.st.phase_start_update) as f64;
        self.cfg.lr * (1.0 - done / self.st.phase_updates as f64).max(0.0)
    }

    /// `num_steps` env steps into the rollout buffers: one batched policy forward per step,
    /// actions sampled from the training RNG, the hook's `watch` after each step.
    fn rollout_steps(&mut self, use_hook: bool, time: &mut Timing) -> Result<()> {
        let (t_len, n, heads) = (self.cfg.num_steps, self.cfg.num_envs, self.agent.heads());
        let len = self.rollout.obs_len();
        let n_act = self.env.action_space().n;
        let mut actions = vec![0u32; n];
        for t in 0..t_len {
            let ti = Instant::now();
            let obs = self.env.obs();
            self.rollout.obs.write_at(t * n * len, obs);
            if !self.rollout.state_keys.is_empty()
                && let Some(k) = self.env.state_keys()
            {
                self.rollout.state_keys[t * n..(t + 1) * n].copy_from_slice(k);
            }
            let x = self.agent.input(obs, n)?;
            let (logp, vals) = self.agent.act_host(&x)?;
            for i in 0..n {
                let row = &logp[i * n_act..(i + 1) * n_act];
                let a = sample_categorical(row, self.st.rng.uniform_f32());
                actions[i] = a as u32;
                self.logp[t * n + i] = row[a];
            }
            self.values[t * n * heads..(t + 1) * n * heads].copy_from_slice(&vals);
            time.inference_s += ti.elapsed().as_secs_f64();

            let te = Instant::now();
            self.env.step(&actions)?;
            time.env_s += te.elapsed().as_secs_f64();
            self.action_log.extend_from_slice(&actions);

            let r = &mut self.rollout;
            let rows = t * n..(t + 1) * n;
            r.next_obs.write_at(t * n * len, self.env.final_obs());
            r.actions[rows.clone()].copy_from_slice(&actions);
            r.rewards[rows.clone()].copy_from_slice(self.env.rewards());
            r.terminated[rows.clone()].copy_from_slice(self.env.terminated());
            r.truncated[rows.clone()].copy_from_slice(self.env.truncated());
            r.episode_start[rows.clone()].copy_from_slice(&self.st.episode_start);
            if !r.next_state_keys.is_empty()
                && let Some(k) = self.env.final_state_keys()
            {
                r.next_state_keys[rows.clone()].copy_from_slice(k);
            }
            for i in 0..n {
                self.st.episode_start[i] = r.terminated[t * n + i] || r.truncated[t * n + i];
            }
            for e in self.env.finished() {
                self.st.episodes.push(*e);
            }
            if use_hook {
                self.hook.watch(&self.rollout.transition(t))?;
            }
            self.st.global_step += n as u64;
        }
        Ok(())
    }

    /// The hook's fused intrinsic reward over the finished rollout, checked for its shape and for
    /// non-finite values, and each component's statistics for the metrics.
    fn intrinsic_rewards(&mut self, time: &mut Timing) -> Result<(Option<RewardMatrix>, Vec<ComponentMetric>)> {
        let (t_len, n) = (self.cfg.num_steps, self.cfg.num_envs);
        let out = self.hook.compute(&self.rollout)?;
        time.reward_compute_s = out.compute_s;
        if out.fused.steps != t_len || out.fused.envs != n {
            return Err(Error::Invalid(format!(
                "reward hook returned {}x{}, expected {t_len}x{n}",
                out.fused.steps, out.fused.envs
            )));
        }
        if !out.fused.is_finite() {
            return Err(Error::NonFinite("fused intrinsic reward".into()));
        }
        let comps =
            out.components.iter().map(|c| ComponentMetric { name: c.name.clone(), mean: c.mean, std: c.std }).collect();
        Ok((Some(out.fused), comps))
    }

    /// Two-head mixing's scale of `f(I)` before `beta` (`int_norm`): divided in place by the
    /// running std of its discounted return (`gamma_int`; restarting at episode starts when
    /// `int_episodic`). One head (the paper's eq. 2) leaves `f(I)` as the fusion gave it.
    fn scale_intrinsic(&mut self, fused: &mut [f32]) {
        if self.agent.heads() == 1 || self.cfg.int_norm == IntNorm::None {
            return;
        }
        let restart = self.cfg.int_episodic.then_some(self.rollout.episode_start.as_slice());
        self.st.int_filter.scale(fused, self.cfg.num_envs, self.cfg.gamma_int, restart);
    }

    /// The critic's reward streams, one per value head. Paper mixing: one episodic stream
    /// `ext_scale * E + beta * f(I)` (eq. 2). Two-head mixing: `ext_scale * E` (episodic) and
    /// `beta * f(I)` (its own gamma, uncut across episodes unless `int_episodic`).
    fn streams(&self, fused: Option<&[f32]>, beta: f32) -> Vec<Stream> {
        let r = &self.rollout;
        let ext_w = if self.st.mode == RewardMode::Intrinsic { 0.0 } else { self.cfg.ext_scale as f32 };
        let ext = || r.rewards.iter().map(|&e| ext_w * e);
        let intr = |k: usize| fused.map_or(0.0, |f| beta * f[k]);
        let gamma = self.cfg.gamma as f32;
        if self.agent.heads() == 1 {
            let rewards = ext().enumerate().map(|(k, e)| e + intr(k)).collect();
            return vec![Stream { rewards, gamma, episodic: true, weight: 1.0 }];
        }
        vec![
            Stream { rewards: ext().collect(), gamma, episodic: true, weight: self.cfg.c_ext as f32 },
            Stream {
                rewards: (0..r.rewards.len()).map(intr).collect(),
                gamma: self.cfg.gamma_int as f32,
                episodic: self.cfg.int_episodic,
                weight: self.cfg.c_int as f32,
            },
        ]
    }

    /// GAE per stream; returns the policy's advantages `sum_h weight_h * A_h` (`T*N`), the
    /// returns (`T*N*heads`) and, with two heads, the std of the intrinsic part `c_int * A_int`.
    fn advantages(&self, fused: Option<&[f32]>, beta: f32) -> Result<(Vec<f32>, Vec<f32>, Option<f32>)> {
        let (t_len, n, heads) = (self.cfg.num_steps, self.cfg.num_envs, self.agent.heads());
        let r = &self.rollout;

        // Truncation bootstrap: V(s_T) for the last row, V(true final obs) for truncated steps
        // (CleanRL treats truncation as termination; `bootstrap_truncated = false` does too).
        let last = self.agent.values_host(&self.agent.input(self.env.obs(), n)?)?;
        let mut final_values = vec![0f32; t_len * n * heads];
        let trunc_rows: Vec<usize> = (0..t_len * n).filter(|&k| r.truncated[k] && !r.terminated[k]).collect();
        if self.cfg.bootstrap_truncated && !trunc_rows.is_empty() {
            let len = r.obs_len();
            let mut data = vec![0f32; trunc_rows.len() * len];
            for (j, &k) in trunc_rows.iter().enumerate() {
                r.next_obs
                    .as_ref()
                    .slice(k * len, (k + 1) * len)
                    .to_f32_into(&mut data[j * len..(j + 1) * len], self.agent.obs_scale());
            }
            let v = self.agent.values_host(&self.agent.input_from_vec(data, trunc_rows.len())?)?;
            for (j, &k) in trunc_rows.iter().enumerate() {
                final_values[k * heads..(k + 1) * heads].copy_from_slice(&v[j * heads..(j + 1) * heads]);
            }
        }

        let ended: Vec<bool> = (0..t_len * n).map(|k| r.terminated[k] || r.truncated[k]).collect();
        let no = vec![false; t_len * n];
        let terminal_ext: Vec<bool> = if self.cfg.bootstrap_truncated { r.terminated.clone() } else { ended.clone() };
        let trunc_boot: &[bool] = if self.cfg.bootstrap_truncated { &r.truncated } else { &no };

        let mut adv = vec![0f32; t_len * n];
        let mut ret = vec![0f32; t_len * n * heads];
        let mut int_std = None;
        for (h, s) in self.streams(fused, beta).iter().enumerate() {
            let col = |v: &[f32]| -> Vec<f32> { v.iter().skip(h).step_by(heads).copied().collect() };
            let (values, last_h, final_h) = (col(&self.values), col(&last), col(&final_values));
            // A non-episodic stream runs on into the next episode: no termination, no cut.
            let (terminal, cut, trunc): (&[bool], &[bool], &[bool]) =
                if s.episodic { (&terminal_ext, &ended, trunc_boot) } else { (&no, &no, &no) };
            let nv = next_values(t_len, n, &values, &last_h, trunc, &final_h);
            let (a, rt) = gae(&GaeInput {
                steps: t_len,
                envs: n,
                rewards: &s.rewards,
                values: &values,
                next_values: &nv,
                terminal,
                cut,
                gamma: s.gamma,
                lambda: self.cfg.gae_lambda as f32,
            });
            for k in 0..t_len * n {
                adv[k] += s.weight * a[k];
                ret[k * heads + h] = rt[k];
            }
            if h == 1 {
                int_std = Some(s.weight.abs() * hire_core::rollout::std(&a));
            }
        }
        Ok((adv, ret, int_std))
    }

    /// The update's metrics record (the episode window and coverage as of now).
    fn record(
        &self,
        update: u64,
        lr: f64,
        beta: f64,
        fit: Fit,
        explained_variance: f32,
        scale: AdvScale,
        intrinsic_mean: f32,
        components: Vec<ComponentMetric>,
        time: Timing,
    ) -> MetricsRecord {
        let (return_mean, return_median, success_rate, length_mean) = self.st.episodes.summary();
        let coverage = self.st.episodes.coverage();
        MetricsRecord {
            update,
            global_step: self.st.global_step,
            phase: self.st.phase,
            sps: (self.cfg.num_steps * self.cfg.num_envs) as f64 / time.total_s.max(1e-9),
            episodes: self.st.episodes.total,
            return_mean,
            return_median,
            success_rate,
            length_mean,
            explore_cells: coverage.cells,
            explore_states: coverage.states,
            explore_rooms: coverage.rooms,
            policy_loss: fit.stats.policy_loss,
            value_loss: fit.stats.value_loss,
            entropy: fit.stats.entropy,
            approx_kl: fit.stats.approx_kl,
            clip_frac: fit.stats.clip_frac,
            explained_variance,
            grad_norm: fit.grad_norm,
            adv_std: scale.std,
            adv_int_std: scale.int_std,
            lr,
            beta,
            intrinsic_mean,
            components,
            time,
        }
    }

    /// Actions for a batch of observations (`obs.len()` a multiple of one observation), greedy
    /// (arg-max) or sampled from an evaluation RNG separate from training's.
    pub fn act(&mut self, obs: ObsRef<'_>, greedy: bool) -> Result<Vec<u32>> {
        let len = self.rollout.obs_len();
        if len == 0 || obs.is_empty() || !obs.len().is_multiple_of(len) {
            return Err(Error::Invalid(format!("act needs whole observations of {len} values, got {}", obs.len())));
        }
        let b = obs.len() / len;
        let (logp, _) = self.agent.act_host(&self.agent.input(obs, b)?)?;
        let a = self.env.action_space().n;
        Ok((0..b)
            .map(|i| {
                let row = &logp[i * a..(i + 1) * a];
                (if greedy { argmax(row) } else { sample_categorical(row, self.st.eval_rng.uniform_f32()) }) as u32
            })
            .collect())
    }
}

/// The scale of the advantage the policy follows, before any per-minibatch normalisation.
struct AdvScale {
    std: f32,
    int_std: Option<f32>,
}

/// `1 - Var(returns - values) / Var(returns)` of head 0 (NaN-free: 0 when returns are constant).
fn explained_variance(values: &[f32], returns: &[f32], heads: usize) -> f32 {
    let v: Vec<f64> = values.iter().step_by(heads).map(|&x| x as f64).collect();
    let r: Vec<f64> = returns.iter().step_by(heads).map(|&x| x as f64).collect();
    let var = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len().max(1) as f64;
        x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / x.len().max(1) as f64
    };
    let vr = var(&r);
    if vr == 0.0 {
        return 0.0;
    }
    let diff: Vec<f64> = r.iter().zip(&v).map(|(a, b)| a - b).collect();
    (1.0 - var(&diff) / vr) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn explained_variance_basics() {
        assert_eq!(explained_variance(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], 1), 1.0);
        assert_eq!(explained_variance(&[0.0, 0.0], &[1.0, 1.0], 1), 0.0);
        let ev = explained_variance(&[0.0, 9.0, 0.0, 9.0], &[1.0, 0.0, 3.0, 0.0], 2);
        assert!((ev - 0.0).abs() < 1e-6, "{ev}");
    }
}

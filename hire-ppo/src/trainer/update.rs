//! One PPO update, in the order of CleanRL's ppo.py: rollout, (intrinsic rewards), GAE, epochs of
//! shuffled minibatches, metrics; plus the warm-up before the first and acting for evaluation.

use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::sync::Mutex;
use std::time::Instant;

use candle_core::Tensor;

use super::state::Trainer;
use crate::agent::{argmax, sample_categorical};
use crate::config::{IntNorm, RewardMode};
use crate::gae::{GaeInput, gae, next_values};
use crate::loss::{LossCoefs, LossInput, LossStats, normalize_advantages, ppo_loss};
use crate::metrics::{ComponentMetric, MetricsRecord, Timing};
use hire_core::hybrid::HookOutput;
use hire_core::{Error, ObsData, ObsRef, Result, RewardHook, Rollout, Transition, UpdateJob};
use hire_nn::HireResultExt;

/// One minibatch of rollout rows, as the loss takes it.
struct Minibatch {
    obs: Tensor,
    actions: Tensor,
    old_logp: Tensor,
    advantages: Tensor,
    returns: Tensor,
    old_values: Tensor,
}

/// One reward stream of the critic (one value head): rewards `T x N`, discount, whether its
/// returns end with the episode, and its weight in the policy's advantage.
struct Stream {
    rewards: Vec<f32>,
    gamma: f32,
    episodic: bool,
    weight: f32,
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
        while self.st.global_step < total_steps {
            let rec = self.update()?;
            let stop = on_update(&rec).is_break();
            let every = self.cfg.checkpoint_every;
            if let Some(dir) = self.checkpoint_dir.clone()
                && every > 0
                && self.st.update.is_multiple_of(every)
            {
                self.save_checkpoint(&dir)?;
                saved_at = Some(self.st.update);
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

    fn update_here(&mut self) -> Result<MetricsRecord> {
        if !self.st.started {
            self.start()?;
        }
        let t_all = Instant::now();
        let mut time = Timing::default();
        let (t_len, n, heads) = (self.cfg.num_steps, self.cfg.num_envs, self.agent.heads());
        let u = self.st.update;

        // Learning-rate annealing, as CleanRL: frac = 1 - (iteration - 1) / num_iterations.
        let lr = if self.cfg.anneal_lr {
            let done = u.saturating_sub(self.st.phase_start_update) as f64;
            self.cfg.lr * (1.0 - done / self.st.phase_updates as f64).max(0.0)
        } else {
            self.cfg.lr
        };
        self.opt.set_lr(lr);
        let beta = self.cfg.beta(u);
        let use_hook = self.uses_hook();
        self.rollout.update = u;
        self.rollout.t0 = u * t_len as u64;

        // ---- Rollout: one batched forward over the envs per step.
        self.rollout_steps(use_hook, &mut time)?;

        // ---- Intrinsic rewards, computed by the hook on the finished rollout.
        let (mut fused, components) = if use_hook {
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
            let comps = out
                .components
                .iter()
                .map(|c| ComponentMetric { name: c.name.clone(), mean: c.mean, std: c.std })
                .collect();
            (Some(out.fused), comps)
        } else {
            (None, Vec::new())
        };

        let intrinsic_mean = fused.as_ref().map(|f| f.mean()).unwrap_or(0.0);
        let tp = Instant::now();
        if let Some(f) = fused.as_mut() {
            self.scale_intrinsic(&mut f.data);
        }
        let (advantages, returns) = self.advantages(fused.as_ref().map(|f| f.data.as_slice()), beta as f32)?;
        let gae_s = tp.elapsed().as_secs_f64();

        // ---- PPO epochs over shuffled minibatches, beside the reward modules' training.
        let (stats, grad_norm, ppo_s, update_s) = self.optimise_beside_hook(use_hook, &advantages, &returns)?;
        (time.ppo_s, time.reward_update_s) = (gae_s + ppo_s, update_s);

        let ev = explained_variance(&self.values, &returns, heads);
        let (return_mean, return_median, success_rate, length_mean) = self.st.episodes.summary();
        let (explore_cells, explore_states) = self.st.episodes.coverage();
        self.st.update += 1;
        time.total_s = t_all.elapsed().as_secs_f64();
        Ok(MetricsRecord {
            update: u,
            global_step: self.st.global_step,
            phase: self.st.phase,
            sps: (t_len * n) as f64 / time.total_s.max(1e-9),
            episodes: self.st.episodes.total,
            return_mean,
            return_median,
            success_rate,
            length_mean,
            explore_cells,
            explore_states,
            policy_loss: stats.policy_loss,
            value_loss: stats.value_loss,
            entropy: stats.entropy,
            approx_kl: stats.approx_kl,
            clip_frac: stats.clip_frac,
            explained_variance: ev,
            grad_norm,
            lr,
            beta,
            intrinsic_mean,
            components,
            time,
        })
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

    /// GAE per stream; returns the policy's advantages `sum_h weight_h * A_h` (`T*N`) and the
    /// returns (`T*N*heads`).
    fn advantages(&self, fused: Option<&[f32]>, beta: f32) -> Result<(Vec<f32>, Vec<f32>)> {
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
        }
        Ok((adv, ret))
    }

    /// The PPO update and the hook's training on the same rollout. With more than one thread the
    /// hook's jobs (a module, or a part of one, each) go to the other workers, longest first,
    /// and this thread joins them once PPO is done; with one, this thread runs them before PPO. They share
    /// nothing (the hook reads the rollout, PPO its own buffers), so the result is the same
    /// either way. Returns the loss statistics, the grad norm, and the seconds of PPO and of the
    /// hook's jobs (summed over threads).
    fn optimise_beside_hook(
        &mut self,
        use_hook: bool,
        advantages: &[f32],
        returns: &[f32],
    ) -> Result<(LossStats, f32, f64, f64)> {
        let empty = Rollout::new(0, 0, self.rollout.obs_space.clone(), self.rollout.action_space);
        let rollout = std::mem::replace(&mut self.rollout, empty);
        let mut hook = std::mem::replace(&mut self.hook, Box::new(Detached));
        let threads = self.cfg.resolved_threads();
        let mut run_ppo = || -> Result<(LossStats, f32, f64)> {
            let t = Instant::now();
            let (stats, grad_norm) = self.optimise(&rollout, advantages, returns)?;
            Ok((stats, grad_norm, t.elapsed().as_secs_f64()))
        };
        // One queue of the hook's jobs either way: with more threads the other workers take them
        // while PPO runs, and this thread joins in after; with one, this thread runs them first.
        // This runs on a worker of the trainer's pool (`update`), so the helpers are pool tasks
        // too: a worker whose queue ran dry takes halves of PPO's GEMMs (`hire_nn::par`) instead
        // of a third thread competing for two cores.
        let (ppo, hook_s) = {
            let jobs = if use_hook { hook.update_jobs(&rollout) } else { Vec::new() };
            let queue = Mutex::new(VecDeque::from(jobs));
            if threads > 1 && use_hook {
                let helpers: Vec<Mutex<Result<f64>>> = (1..threads).map(|_| Mutex::new(Ok(0.0))).collect();
                let (p, mine) = rayon::scope(|s| {
                    for h in &helpers {
                        let queue = &queue;
                        s.spawn(move |_| *lock(h) = run_jobs(queue));
                    }
                    let p = run_ppo();
                    let mine = if p.is_ok() { run_jobs(&queue) } else { Ok(0.0) };
                    (p, mine)
                });
                let busy = helpers.into_iter().try_fold(mine?, |a, h| {
                    let theirs = h.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
                    Ok::<f64, Error>(a + theirs?)
                });
                (p, busy)
            } else {
                let u = run_jobs(&queue);
                (run_ppo(), u)
            }
        };
        self.rollout = rollout;
        self.hook = hook;
        let ((stats, grad_norm, ppo_s), hook_s) = (ppo?, hook_s?);
        Ok((stats, grad_norm, ppo_s, hook_s))
    }

    /// `update_epochs` passes of shuffled minibatches; mean loss statistics and grad norm.
    fn optimise(&mut self, r: &Rollout, advantages: &[f32], returns: &[f32]) -> Result<(LossStats, f32)> {
        let b = self.cfg.batch_size();
        let mb = self.cfg.minibatch_size;
        let coefs = LossCoefs {
            clip_coef: self.cfg.clip_coef,
            // Value clipping: the extrinsic head only (a second, intrinsic head is unclipped).
            clip_vloss: self.cfg.clip_vloss,
            vf_clip: self.cfg.vf_clip,
            clipped_heads: 1,
            ent_coef: self.cfg.ent_coef,
            vf_coef: self.cfg.vf_coef,
        };
        let mut inds: Vec<usize> = (0..b).collect();
        let (mut sum, mut grad_sum, mut count) = (LossStats::default(), 0f32, 0usize);
        for _epoch in 0..self.cfg.update_epochs {
            self.st.rng.shuffle(&mut inds);
            let mut epoch_kl = 0f32;
            let mut epoch_n = 0usize;
            for chunk in inds.chunks(mb) {
                let (s, gn) = self.minibatch_step(r, chunk, advantages, returns, &coefs)?;
                sum.add(&s);
                grad_sum += gn;
                count += 1;
                epoch_kl += s.approx_kl;
                epoch_n += 1;
            }
            // CleanRL's early stop, checked after each epoch.
            if self.cfg.target_kl > 0.0 && (epoch_kl / epoch_n.max(1) as f32) as f64 > self.cfg.target_kl {
                break;
            }
        }
        let c = count.max(1) as f32;
        Ok((sum.divided(c), grad_sum / c))
    }

    /// One minibatch: the loss, its gradients in micro-batches of `micro_batch_size` rows (each
    /// part's loss weighted by its share, so the summed gradients are the minibatch's), global
    /// gradient-norm clipping, one Adam step. Returns the loss statistics and the grad norm.
    fn minibatch_step(
        &mut self,
        r: &Rollout,
        rows: &[usize],
        advantages: &[f32],
        returns: &[f32],
        coefs: &LossCoefs,
    ) -> Result<(LossStats, f32)> {
        // Advantage normalisation per minibatch, as CleanRL's ppo.py, where the policy follows
        // one signal (`PpoConfig::normalises_advantages`).
        let mut adv: Vec<f32> = rows.iter().map(|&k| advantages[k]).collect();
        if self.cfg.normalises_advantages(self.agent.heads(), self.st.mode) {
            normalize_advantages(&mut adv);
        }
        let micro = match self.cfg.micro_batch_size {
            0 => rows.len(),
            m => m.min(rows.len()),
        };
        let (mut grads, mut stats) = (None, LossStats::default());
        for (part, part_adv) in rows.chunks(micro).zip(adv.chunks(micro)) {
            let b = self.minibatch(r, part, part_adv, returns)?;
            let (logits, values, tape) = self.agent.forward_train(&b.obs).hire()?;
            let input = LossInput {
                logits: &logits,
                values: &values,
                actions: &b.actions,
                old_logp: &b.old_logp,
                advantages: &b.advantages,
                returns: &b.returns,
                old_values: &b.old_values,
            };
            let (loss, s) = ppo_loss(&input, coefs).hire()?;
            if !s.policy_loss.is_finite() || !s.value_loss.is_finite() {
                return Err(Error::NonFinite("PPO loss".into()));
            }
            let share = rows.len() as f64 / part.len() as f64;
            let loss = if part.len() == rows.len() { loss } else { (loss / share).hire()? };
            stats.add(&s.divided(share as f32));
            let g = hire_nn::tape::backward(&loss, tape).hire()?;
            match grads.as_mut() {
                None => grads = Some(g),
                Some(acc) => hire_nn::optim::accumulate_grads(acc, &g, self.opt.vars())?,
            }
        }
        let mut grads = grads.ok_or_else(|| Error::Invalid("an empty minibatch".into()))?;
        // Global gradient-norm clipping, then Adam.
        let gn = self.opt.clip_and_step(&mut grads, Some(self.cfg.max_grad_norm))?;
        Ok((stats, gn))
    }

    /// The rollout rows `rows` as one (micro-)batch of tensors, with their advantages.
    fn minibatch(&self, r: &Rollout, rows: &[usize], advantages: &[f32], returns: &[f32]) -> Result<Minibatch> {
        let (m, heads, len) = (rows.len(), self.agent.heads(), r.obs_len());
        let dev = &self.agent.device;
        let obs = r.obs.as_ref();
        let mut x = vec![0f32; m * len];
        for (j, &k) in rows.iter().enumerate() {
            obs.slice(k * len, (k + 1) * len).to_f32_into(&mut x[j * len..(j + 1) * len], self.agent.obs_scale());
        }
        let per_head = |v: &[f32]| -> Vec<f32> {
            rows.iter().flat_map(|&k| v[k * heads..(k + 1) * heads].iter().copied()).collect()
        };
        let actions: Vec<u32> = rows.iter().map(|&k| r.actions[k]).collect();
        let old_logp: Vec<f32> = rows.iter().map(|&k| self.logp[k]).collect();
        Ok(Minibatch {
            obs: self.agent.input_from_vec(x, m)?,
            actions: Tensor::from_vec(actions, (m, 1), dev).hire()?,
            old_logp: Tensor::from_vec(old_logp, m, dev).hire()?,
            advantages: Tensor::from_vec(advantages.to_vec(), m, dev).hire()?,
            returns: Tensor::from_vec(per_head(returns), (m, heads), dev).hire()?,
            old_values: Tensor::from_vec(per_head(&self.values), (m, heads), dev).hire()?,
        })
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

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Take jobs from `queue` until it is empty (stopping at the first error); the seconds spent.
fn run_jobs(queue: &Mutex<VecDeque<UpdateJob<'_>>>) -> Result<f64> {
    let t = Instant::now();
    loop {
        let job = lock(queue).pop_front();
        match job {
            Some(job) => job()?,
            None => return Ok(t.elapsed().as_secs_f64()),
        }
    }
}

/// Stands in for the trainer's hook while the real one trains on another thread.
struct Detached;

impl RewardHook for Detached {
    fn is_extrinsic(&self) -> bool {
        true
    }
    fn component_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn watch(&mut self, _: &Transition<'_>) -> Result<()> {
        Ok(())
    }
    fn wants_obs_warmup(&self) -> bool {
        false
    }
    fn warmup(&mut self, _: ObsRef<'_>, _: usize) -> Result<()> {
        Ok(())
    }
    fn compute(&mut self, r: &Rollout) -> Result<HookOutput> {
        Err(Error::Invalid(format!("the reward hook is detached (rollout {})", r.update)))
    }
    fn save(&self, _: &std::path::Path) -> Result<()> {
        Ok(())
    }
    fn load(&mut self, _: &std::path::Path) -> Result<()> {
        Ok(())
    }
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

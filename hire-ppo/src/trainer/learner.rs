//! The two sides of an update's epochs and how they share the workers: [`Learner`], what one PPO
//! minibatch step borrows from the trainer, and [`beside`], which runs the PPO epochs on this
//! thread while the reward modules' update jobs run on the others.

use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::Instant;

use candle_core::Tensor;

use crate::agent::Agent;
use crate::config::{PpoConfig, RewardMode};
use crate::loss::{LossCoefs, LossStats, Minibatch, normalize_advantages, ppo_loss};
use hire_core::{Error, Result, Rollout, UpdateJob};
use hire_nn::{Adam, HireResultExt};

/// What a PPO minibatch step is lent: the network and its optimiser to train, the rollout and
/// its log-probabilities and values (`T x N`, `T x N x heads`) to read.
pub(super) struct Learner<'a> {
    pub(super) cfg: &'a PpoConfig,
    pub(super) agent: &'a mut Agent,
    pub(super) opt: &'a mut Adam,
    /// The phase's reward mode (whether advantages are normalised).
    pub(super) mode: RewardMode,
    pub(super) rollout: &'a Rollout,
    pub(super) logp: &'a [f32],
    pub(super) values: &'a [f32],
    pub(super) coefs: LossCoefs,
}

impl Learner<'_> {
    /// One minibatch: the loss, its gradients in micro-batches of `micro_batch_size` rows (each
    /// part's loss weighted by its share, so the summed gradients are the minibatch's), global
    /// gradient-norm clipping, one Adam step. Returns the loss statistics and the grad norm.
    pub(super) fn minibatch_step(
        &mut self,
        rows: &[usize],
        advantages: &[f32],
        returns: &[f32],
    ) -> Result<(LossStats, f32)> {
        // Advantage normalisation per minibatch, as CleanRL's ppo.py, where the policy follows
        // one signal (`PpoConfig::normalises_advantages`).
        let mut adv: Vec<f32> = rows.iter().map(|&k| advantages[k]).collect();
        if self.cfg.normalises_advantages(self.agent.heads(), self.mode) {
            normalize_advantages(&mut adv);
        }
        let micro = match self.cfg.micro_batch_size {
            0 => rows.len(),
            m => m.min(rows.len()),
        };
        let (mut grads, mut stats) = (None, LossStats::default());
        for (part, part_adv) in rows.chunks(micro).zip(adv.chunks(micro)) {
            let (obs, batch) = self.minibatch(part, part_adv, returns)?;
            let (logits, values, tape) = self.agent.forward_train(&obs).hire()?;
            let (loss, s) = ppo_loss(&logits, &values, &batch, &self.coefs).hire()?;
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

    /// The rollout rows `rows` as one (micro-)batch: the observations for the forward pass, and
    /// the rest as the loss takes it, with their advantages.
    fn minibatch(&self, rows: &[usize], advantages: &[f32], returns: &[f32]) -> Result<(Tensor, Minibatch)> {
        let (m, heads, len) = (rows.len(), self.agent.heads(), self.rollout.obs_len());
        let dev = &self.agent.device;
        let obs = self.rollout.obs.as_ref();
        let mut x = vec![0f32; m * len];
        for (j, &k) in rows.iter().enumerate() {
            obs.slice(k * len, (k + 1) * len).to_f32_into(&mut x[j * len..(j + 1) * len], self.agent.obs_scale());
        }
        let per_head = |v: &[f32]| -> Vec<f32> {
            rows.iter().flat_map(|&k| v[k * heads..(k + 1) * heads].iter().copied()).collect()
        };
        let actions: Vec<u32> = rows.iter().map(|&k| self.rollout.actions[k]).collect();
        let old_logp: Vec<f32> = rows.iter().map(|&k| self.logp[k]).collect();
        let batch = Minibatch {
            actions: Tensor::from_vec(actions, (m, 1), dev).hire()?,
            old_logp: Tensor::from_vec(old_logp, m, dev).hire()?,
            advantages: Tensor::from_vec(advantages.to_vec(), m, dev).hire()?,
            returns: Tensor::from_vec(per_head(returns), (m, heads), dev).hire()?,
            old_values: Tensor::from_vec(per_head(self.values), (m, heads), dev).hire()?,
        };
        Ok((self.agent.input_from_vec(x, m)?, batch))
    }
}

/// Run `ppo` on this thread and the reward modules' `jobs` (longest first) beside it: with more
/// than one thread the other workers take jobs while PPO runs and this thread joins them once
/// PPO is done; with one, this thread runs the jobs first. The two sides share nothing (the jobs
/// read the rollout and train their modules, PPO trains the agent), so the result is the same
/// either way.
///
/// This runs on a worker of the trainer's pool (`Trainer::update`), so the helpers are pool
/// tasks too: a worker whose queue ran dry takes halves of PPO's GEMMs (`hire_nn::par`) instead
/// of a third thread competing for two cores. Returns PPO's result and seconds, and the jobs'
/// seconds summed over threads; PPO's error first, then the first job's.
pub(super) fn beside<T: Send>(
    jobs: Vec<UpdateJob<'_>>,
    threads: usize,
    ppo: impl FnOnce() -> Result<T> + Send,
) -> Result<(T, f64, f64)> {
    let timed = || -> Result<(T, f64)> {
        let t = Instant::now();
        ppo().map(|out| (out, t.elapsed().as_secs_f64()))
    };
    let queue = Mutex::new(VecDeque::from(jobs));
    let (ppo, jobs_s) = if threads > 1 && !lock(&queue).is_empty() {
        let helpers: Vec<Mutex<Result<f64>>> = (1..threads).map(|_| Mutex::new(Ok(0.0))).collect();
        let (p, mine) = rayon::scope(|s| {
            for h in &helpers {
                let queue = &queue;
                s.spawn(move |_| *lock(h) = run_jobs(queue));
            }
            let p = timed();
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
        (timed(), u)
    };
    let ((out, ppo_s), jobs_s) = (ppo?, jobs_s?);
    Ok((out, ppo_s, jobs_s))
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

//! The intrinsic stream's scale in two-head mixing (`int_norm = "return-std"`).
//!
//! RND (Burda et al. 2019, "Exploration by random network distillation", §2.4) divides the
//! intrinsic reward by a running estimate of the standard deviation of its discounted return:
//!
//! ```text
//! R_{t,i} = gamma_int * R_{t-1,i} + r_{t,i}          per env i, over rollout rows t
//! sigma   = std of every R_{t,i} seen so far         (Chan merge of per-rollout moments)
//! r'_{t,i} = r_{t,i} / sigma
//! ```
//!
//! The returns are not centred and `r` is not shifted, so a non-negative bonus stays
//! non-negative. With `int_episodic` the running return restarts with each episode, as the
//! stream's GAE does.

use serde::{Deserialize, Serialize};

use hire_core::norm::RunningMeanStd;

/// Running discounted return per env and the running moments of those returns. Saved in the
/// trainer's checkpoint state, so a resumed run scales as the uninterrupted one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReturnFilter {
    /// `R_{t,i}` after the last row filtered, per env (empty until the first rollout).
    returns: Vec<f64>,
    rms: RunningMeanStd,
}

impl Default for ReturnFilter {
    fn default() -> Self {
        Self { returns: Vec::new(), rms: RunningMeanStd::new(1) }
    }
}

impl ReturnFilter {
    /// Scale one `T x N` rollout of rewards (row-major, `[t * n + i]`) in place by the running
    /// std of the discounted returns, this rollout's included. Where `restart` is given, a row
    /// with `restart[t * n + i]` begins a new return (the first step of an episode). Returns the
    /// std divided by.
    pub fn scale(&mut self, rewards: &mut [f32], envs: usize, gamma: f64, restart: Option<&[bool]>) -> f64 {
        if envs == 0 || rewards.is_empty() {
            return self.rms.std(0);
        }
        if self.returns.len() != envs {
            self.returns = vec![0.0; envs];
        }
        let mut seen = Vec::with_capacity(rewards.len());
        for (k, &r) in rewards.iter().enumerate() {
            let i = k % envs;
            let carry = if restart.is_some_and(|s| s[k]) { 0.0 } else { gamma * self.returns[i] };
            self.returns[i] = carry + r as f64;
            seen.push(self.returns[i]);
        }
        // Population moments of this rollout's returns, merged into the running ones (RND's
        // `update_from_moments` with `np.var`).
        let n = seen.len() as f64;
        let mean = seen.iter().sum::<f64>() / n;
        let var = seen.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        self.rms.merge(&[mean], &[var], n);
        let std = self.rms.std(0);
        rewards.iter_mut().for_each(|r| *r = (*r as f64 / std) as f32);
        std
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three rollouts of 2 envs x 2 steps, gamma 0.5; the returns written out by hand, and the
    /// std the running moments must reach compared with a plain two-pass over all of them (plus
    /// the 1e-4 pseudo-sample of mean 0, var 1 that every `RunningMeanStd` starts from).
    #[test]
    fn divides_by_the_std_of_discounted_returns_carried_across_rollouts() {
        let rollouts = [[1.0f32, 2.0, 0.0, 4.0], [2.0, 0.0, 1.0, 1.0], [0.0, 3.0, 5.0, 0.0]];
        // env 0: 1, 0.5, 2.25, 2.125, 1.0625, 5.53125; env 1: 2, 5, 2.5, 2.25, 4.125, 2.0625
        let returns = [1.0, 2.0, 0.5, 5.0, 2.25, 2.5, 2.125, 2.25, 1.0625, 4.125, 5.53125, 2.0625];
        let mut f = ReturnFilter::default();
        for (u, roll) in rollouts.iter().enumerate() {
            let mut x = *roll;
            let std = f.scale(&mut x, 2, 0.5, None);
            let seen = &returns[..4 * (u + 1)];
            let c0 = RunningMeanStd::INIT_COUNT;
            let n = seen.len() as f64 + c0;
            let mean = seen.iter().sum::<f64>() / n;
            let m2 = seen.iter().map(|r| (r - mean).powi(2)).sum::<f64>() + c0 * (1.0 + mean * mean);
            let want = (m2 / n).sqrt();
            assert!((std - want).abs() < 1e-9, "rollout {u}: std {std} vs {want}");
            for (a, b) in x.iter().zip(roll) {
                assert!((*a as f64 - *b as f64 / want).abs() < 1e-6, "{x:?} vs {roll:?} / {want}");
            }
        }
    }

    /// With restarts the return begins again at an episode's first step; without them the
    /// same rewards carry on (the non-episodic stream).
    #[test]
    fn restarts_cut_the_return_at_episode_starts() {
        let rewards = [1.0f32, 1.0, 1.0, 1.0];
        let restart = [true, false, true, false]; // one env: episodes of two steps
        let (mut cut, mut carry) = (ReturnFilter::default(), ReturnFilter::default());
        cut.scale(&mut rewards.clone(), 1, 1.0, Some(&restart));
        carry.scale(&mut rewards.clone(), 1, 1.0, None);
        assert_eq!(cut.returns, vec![2.0], "returns 1, 2, 1, 2");
        assert_eq!(carry.returns, vec![4.0], "returns 1, 2, 3, 4");
        // Moments: cut {1,2,1,2} has mean 1.5 and population var 0.25; carry {1,2,3,4}: 2.5, 1.25.
        let (c0, n) = (RunningMeanStd::INIT_COUNT, 4.0);
        let merged = |m: f64, v: f64| (c0 + v * n + m * m * c0 * n / (c0 + n)) / (c0 + n);
        assert!((cut.rms.var[0] - merged(1.5, 0.25)).abs() < 1e-9);
        assert!((carry.rms.var[0] - merged(2.5, 1.25)).abs() < 1e-9);
    }

    /// An empty rollout changes nothing; zero rewards stay zero and finite.
    #[test]
    fn empty_and_zero_rollouts_stay_finite() {
        let mut f = ReturnFilter::default();
        assert_eq!(f.scale(&mut [], 4, 0.99, None), 1.0);
        let mut z = [0.0f32; 6];
        let s = f.scale(&mut z, 3, 0.99, None);
        assert!(s.is_finite() && s > 0.0 && z.iter().all(|&v| v == 0.0), "{s} {z:?}");
    }
}

//! Generalised advantage estimation over a `T x N` rollout (row-major, `[t * n + i]`).
//!
//! CleanRL treats truncation like termination (no bootstrap). Here a truncated step bootstraps
//! from the value of its true final observation, which is what CleanRL would do "ideally": the
//! step's target is `r + gamma * V(s_final)`, and the advantage trace is cut there because the
//! next row belongs to a new episode.

/// Per-row inputs of one reward stream.
#[derive(Debug, Clone, Copy)]
pub struct GaeInput<'a> {
    pub steps: usize,
    pub envs: usize,
    pub rewards: &'a [f32],
    /// `V(s_t)`.
    pub values: &'a [f32],
    /// The bootstrap value of `s_{t+1}` per row (see [`next_values`]).
    pub next_values: &'a [f32],
    /// No bootstrap from `s_{t+1}` (true termination).
    pub terminal: &'a [bool],
    /// The trace stops here (`s_{t+1}` is not the next row's state: any episode end).
    pub cut: &'a [bool],
    pub gamma: f32,
    pub lambda: f32,
}

/// `next_values[t, i]`: `V(s_{t+1})` from the next row, `last_values` for the final row, and
/// `final_values` (the value of the true final observation) where the step was truncated.
pub fn next_values(
    steps: usize,
    envs: usize,
    values: &[f32],
    last_values: &[f32],
    truncated: &[bool],
    final_values: &[f32],
) -> Vec<f32> {
    let mut nv = vec![0f32; steps * envs];
    for t in 0..steps {
        for i in 0..envs {
            let k = t * envs + i;
            nv[k] = if truncated[k] {
                final_values[k]
            } else if t + 1 < steps {
                values[k + envs]
            } else {
                last_values[i]
            };
        }
    }
    nv
}

/// Advantages and returns (`returns = advantages + values`).
pub fn gae(x: &GaeInput<'_>) -> (Vec<f32>, Vec<f32>) {
    let (t_len, n) = (x.steps, x.envs);
    let mut adv = vec![0f32; t_len * n];
    let mut last = vec![0f32; n];
    for t in (0..t_len).rev() {
        for i in 0..n {
            let k = t * n + i;
            let boot = if x.terminal[k] { 0.0 } else { x.gamma * x.next_values[k] };
            let delta = x.rewards[k] + boot - x.values[k];
            let carry = if x.cut[k] { 0.0 } else { x.gamma * x.lambda * last[i] };
            last[i] = delta + carry;
            adv[k] = last[i];
        }
    }
    let ret = adv.iter().zip(x.values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }

    /// One env, T = 4: step 1 terminates, step 2 is a reset start, step 3 is truncated.
    /// gamma 0.9, lambda 0.5, worked out by hand.
    #[test]
    fn gae_hand_computed_with_termination_and_truncation() {
        let rewards = [1.0, 2.0, 0.0, 1.0];
        let values = [0.5, 1.0, 2.0, 3.0];
        let last = [10.0]; // V of the reset obs after the truncation: must not be used.
        let truncated = [false, false, false, true];
        let terminated = [false, true, false, false];
        let final_values = [0.0, 0.0, 0.0, 4.0]; // V(s_final) of the truncated step
        let nv = next_values(4, 1, &values, &last, &truncated, &final_values);
        close(&nv, &[1.0, 2.0, 3.0, 4.0]);
        let cut: Vec<bool> = terminated.iter().zip(&truncated).map(|(a, b)| a | b).collect();
        let (adv, ret) = gae(&GaeInput {
            steps: 4,
            envs: 1,
            rewards: &rewards,
            values: &values,
            next_values: &nv,
            terminal: &terminated,
            cut: &cut,
            gamma: 0.9,
            lambda: 0.5,
        });
        // t3 (truncated): delta = 1 + 0.9*4 - 3 = 1.6; trace cut.
        // t2: delta = 0 + 0.9*3 - 2 = 0.7; A = 0.7 + 0.45*1.6 = 1.42
        // t1 (terminated): delta = 2 + 0 - 1 = 1.0; cut -> A = 1.0
        // t0: delta = 1 + 0.9*1 - 0.5 = 1.4; A = 1.4 + 0.45*1.0 = 1.85
        close(&adv, &[1.85, 1.0, 1.42, 1.6]);
        close(&ret, &[2.35, 2.0, 3.42, 4.6]);
    }

    /// Two envs interleaved; env 1 runs on past the rollout end and bootstraps from `last`.
    #[test]
    fn gae_bootstraps_from_last_values_and_keeps_envs_apart() {
        let rewards = [0.0, 1.0, 0.0, 0.0];
        let values = [0.0, 0.0, 0.0, 0.0];
        let last = [0.0, 2.0];
        let f = [false; 4];
        let nv = next_values(2, 2, &values, &last, &f, &[0.0; 4]);
        let (adv, _) = gae(&GaeInput {
            steps: 2,
            envs: 2,
            rewards: &rewards,
            values: &values,
            next_values: &nv,
            terminal: &f,
            cut: &f,
            gamma: 0.5,
            lambda: 1.0,
        });
        // env 0: all zero. env 1: A1 = 0 + 0.5*2 = 1; A0 = 1 + 0.5*1 = 1.5.
        close(&adv, &[0.0, 1.5, 0.0, 1.0]);
    }

    /// CleanRL's treatment (truncation as termination) is the special case terminal = cut.
    #[test]
    fn truncation_without_bootstrap_matches_cleanrl() {
        let values = [1.0, 1.0];
        let t = [false, true];
        let nv = next_values(2, 1, &values, &[5.0], &[false; 2], &[0.0; 2]);
        let (adv, _) = gae(&GaeInput {
            steps: 2,
            envs: 1,
            rewards: &[0.0, 1.0],
            values: &values,
            next_values: &nv,
            terminal: &t,
            cut: &t,
            gamma: 0.9,
            lambda: 0.9,
        });
        // t1: 1 - 1 = 0; t0: 0 + 0.9 - 1 + 0.81 * 0 = -0.1
        close(&adv, &[-0.1, 0.0]);
    }
}

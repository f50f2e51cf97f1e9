//! `N` MiniGrid envs behind [`hire_core::VecEnv`], and their registration.

use hire_core::{
    ActionSpace, EnvOptions, EpisodeStats, Error, ObsRef, ObsSpace, Result, StepOutcome, TextGrid, VecEnv,
};

use super::config::{self, Family};
use super::coverage::Visits;
use super::env::MiniGridEnv;

/// A batch of MiniGrid envs stepped together with auto-reset.
///
/// Env `i` is seeded `seed + i` by [`reset`](VecEnv::reset); when an episode ends the env is
/// reset in the same step *without* a seed (the generator stream continues, as gymnasium's
/// auto-reset does), [`obs`](VecEnv::obs) then holds the new episode's first observation and
/// [`final_obs`](VecEnv::final_obs) the true last one. Observations of all envs live in one
/// contiguous `u8` buffer.
#[derive(Debug, Clone)]
pub struct MiniGridVec {
    envs: Vec<MiniGridEnv>,
    space: ObsSpace,
    obs_len: usize,
    obs: Vec<u8>,
    final_obs: Vec<u8>,
    out: StepOutcome,
    ep_ret: Vec<f64>,
    ep_len: Vec<u64>,
    /// What each env's current episode has covered (reported with the finished episode).
    visits: Vec<Visits>,
    /// Dynamic-Obstacles maps every action id to a valid one; other families reject ids > 6.
    any_action: bool,
    /// Whether the full-state keys are kept ([`VecEnv::track_states`]).
    track: bool,
    keys: Vec<u64>,
    final_keys: Vec<u64>,
}

impl MiniGridVec {
    /// `num_envs` copies of env `id`, reset with seeds `0..num_envs`.
    pub fn new(id: &str, num_envs: usize, fully_observable: bool) -> Result<Self> {
        if num_envs == 0 {
            return Err(Error::Env("num_envs must be at least 1".into()));
        }
        let mut proto = MiniGridEnv::new(id)?;
        proto.set_fully_observable(fully_observable);
        let obs_len = proto.obs_len();
        let space = if fully_observable {
            ObsSpace::image(proto.width(), proto.height(), 3, 10.0)
        } else {
            ObsSpace::image(7, 7, 3, 10.0)
        };
        let any_action = matches!(proto.config().family, Family::DynamicObstacles { .. });
        let mut v = MiniGridVec {
            envs: vec![proto; num_envs],
            space,
            obs_len,
            obs: vec![0; num_envs * obs_len],
            final_obs: vec![0; num_envs * obs_len],
            out: StepOutcome::new(num_envs),
            ep_ret: vec![0.0; num_envs],
            ep_len: vec![0; num_envs],
            visits: vec![Visits::default(); num_envs],
            any_action,
            track: false,
            keys: Vec::new(),
            final_keys: Vec::new(),
        };
        v.reset(0)?;
        Ok(v)
    }

    /// Every env's state key as it is now, as the current and the final one (after a reset).
    fn key_all(&mut self) {
        self.keys = self.envs.iter().map(MiniGridEnv::state_key).collect();
        self.final_keys.clone_from(&self.keys);
    }

    /// The envs (read-only: positions, missions, rendering).
    pub fn envs(&self) -> &[MiniGridEnv] {
        &self.envs
    }
}

impl VecEnv for MiniGridVec {
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    fn obs_space(&self) -> ObsSpace {
        self.space.clone()
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace { n: self.envs[0].n_actions() as usize }
    }

    fn reset(&mut self, seed: u64) -> Result<()> {
        let n = self.obs_len;
        for (i, env) in self.envs.iter_mut().enumerate() {
            env.reset(Some(seed.wrapping_add(i as u64)))?;
            env.write_obs(&mut self.obs[i * n..(i + 1) * n]);
            self.visits[i].start(env);
        }
        if self.track {
            self.key_all();
        }
        self.final_obs.copy_from_slice(&self.obs);
        self.out.clear();
        self.ep_ret.fill(0.0);
        self.ep_len.fill(0);
        Ok(())
    }

    fn step(&mut self, actions: &[u32]) -> Result<()> {
        if actions.len() != self.envs.len() {
            return Err(Error::Env(format!("step: got {} actions for {} envs", actions.len(), self.envs.len())));
        }
        if !self.any_action
            && let Some(&a) = actions.iter().find(|&&a| a > 6)
        {
            return Err(Error::Env(format!("step: invalid action {a} (valid: 0..7)")));
        }
        self.out.finished.clear();
        let n = self.obs_len;
        for (i, env) in self.envs.iter_mut().enumerate() {
            let r = env.step_core(actions[i])?;
            let (obs, fin) = (&mut self.obs[i * n..(i + 1) * n], &mut self.final_obs[i * n..(i + 1) * n]);
            env.write_obs(fin);
            self.out.rewards[i] = r.reward as f32;
            self.out.terminated[i] = r.terminated;
            self.out.truncated[i] = r.truncated;
            self.ep_ret[i] += r.reward;
            self.ep_len[i] += 1;
            self.visits[i].record(env);
            if self.track {
                self.final_keys[i] = env.state_key();
            }
            if r.terminated || r.truncated {
                self.out.finished.push(EpisodeStats {
                    env: i,
                    ret: self.ep_ret[i],
                    length: self.ep_len[i],
                    success: r.terminated && r.reward > 0.0,
                    coverage: Some(self.visits[i].coverage()),
                });
                self.ep_ret[i] = 0.0;
                self.ep_len[i] = 0;
                env.reset(None)?;
                env.write_obs(obs);
                self.visits[i].start(env);
                if self.track {
                    self.keys[i] = env.state_key();
                }
            } else {
                obs.copy_from_slice(fin);
                if self.track {
                    self.keys[i] = self.final_keys[i];
                }
            }
        }
        Ok(())
    }

    fn obs(&self) -> ObsRef<'_> {
        ObsRef::U8(&self.obs)
    }

    fn final_obs(&self) -> ObsRef<'_> {
        ObsRef::U8(&self.final_obs)
    }

    fn outcome(&self) -> &StepOutcome {
        &self.out
    }

    fn track_states(&mut self) -> bool {
        if !self.track {
            self.track = true;
            self.key_all();
        }
        true
    }

    fn state_keys(&self) -> Option<&[u64]> {
        self.track.then_some(self.keys.as_slice())
    }

    fn final_state_keys(&self) -> Option<&[u64]> {
        self.track.then_some(self.final_keys.as_slice())
    }

    fn render(&self, env: usize, tile: usize) -> Option<(usize, usize, Vec<u8>)> {
        let e = self.envs.get(env)?;
        let img = super::render::render_rgb(e, tile, true);
        Some((img.height, img.width, img.data))
    }

    fn text_grid(&self, env: usize) -> Option<TextGrid> {
        self.envs.get(env).map(super::render::text_grid)
    }
}

fn build_vec(id: &str, opts: &EnvOptions) -> Result<Box<dyn VecEnv>> {
    Ok(Box::new(MiniGridVec::new(id, opts.num_envs, opts.fully_observable)?))
}

/// One registry entry per MiniGrid family; sizes come from the id.
macro_rules! register_family {
    ($name:literal, $summary:literal) => {
        hire_core::inventory::submit! {
            hire_core::EnvFamily {
                name: concat!("minigrid/", $name),
                summary: $summary,
                crate_name: env!("CARGO_PKG_NAME"),
                preset: "minigrid",
                known_ids: || config::known_ids($name),
                accepts: |id| config::family_name_of(id) == Some($name),
                build: build_vec,
            }
        }
    };
}

register_family!("Empty", "empty room, goal in the far corner (Empty-{n}x{n}, Empty-Random-{n}x{n})");
register_family!("DoorKey", "pick up the key, unlock the door, reach the goal (DoorKey-{n}x{n})");
register_family!("KeyCorridor", "find the key, unlock a room off the corridor, pick up the ball (KeyCorridorS{S}R{R})");
register_family!("MultiRoom", "a chain of rooms joined by doors (MultiRoom-N{N}-S{S})");
register_family!("FourRooms", "four rooms, random agent and goal");
register_family!("LockedRoom", "fetch the key from one room to open the locked room");
register_family!("Dynamic-Obstacles", "reach the goal among moving balls, 3 actions (Dynamic-Obstacles-{n}x{n})");
register_family!("Unlock", "open the locked door");
register_family!("UnlockPickup", "unlock the door and pick up the box");
register_family!("BlockedUnlockPickup", "move the ball, unlock the door, pick up the box");
register_family!("ObstructedMaze", "blocked and locked doors, keys in boxes; find the blue ball");
register_family!("DistShift", "reach the goal past lava strips");
register_family!("LavaGap", "cross a lava wall through its gap (LavaGapS{n})");
register_family!("Crossing", "cross rivers of walls or lava (SimpleCrossingS{n}N{k}, LavaCrossingS{n}N{k})");
register_family!("RedBlueDoors", "open the red door, then the blue one (RedBlueDoors-{n}x{n})");
register_family!("Fetch", "pick up the named object (Fetch-{n}x{n}-N{k})");
register_family!("GoToDoor", "stand next to the named door and say done (GoToDoor-{n}x{n})");
register_family!("PutNear", "put one object next to another (PutNear-{n}x{n}-N{k})");
register_family!("Memory", "remember the start object and go to its match (MemoryS{n}, MemoryS{n}Random)");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minigrid::action;

    /// Two cells of an empty room whose views are alike are one observation but two states;
    /// turning four times returns to the same state, and the key of an ended episode's last
    /// state is the final key while the key now is the reset state's.
    #[test]
    fn state_keys_follow_the_full_state() {
        let mut a = MiniGridEnv::new("Empty-16x16").unwrap();
        a.reset(Some(0)).unwrap();
        let mut b = a.clone();
        (a.ax, a.ay, a.dir, b.ax, b.ay, b.dir) = (5, 7, 0, 5, 8, 0);
        let (mut va, mut vb) = (vec![0; a.obs_len()], vec![0; b.obs_len()]);
        a.write_obs(&mut va);
        b.write_obs(&mut vb);
        assert_eq!(va, vb, "both views see only floor");
        assert_ne!(a.state_key(), b.state_key());
        let k = a.state_key();
        for turn in 1..=4 {
            a.step(action::LEFT).unwrap();
            assert_eq!(a.state_key() == k, turn == 4, "after {turn} turns");
        }

        let mut v = MiniGridVec::new("Empty-5x5", 2, false).unwrap();
        assert_eq!(v.state_keys(), None, "off unless tracked");
        assert!(v.track_states());
        let start = v.state_keys().unwrap().to_vec();
        assert_eq!(v.final_state_keys().unwrap(), start.as_slice());
        // Empty-5x5: the goal is two steps forward and two down from the start, facing right.
        let mut last = Vec::new();
        for (i, a) in
            [action::FORWARD, action::FORWARD, action::RIGHT, action::FORWARD, action::FORWARD].into_iter().enumerate()
        {
            v.step(&[a, action::LEFT]).unwrap();
            assert_eq!(v.state_keys().unwrap()[1], v.final_state_keys().unwrap()[1]);
            if i < 4 {
                assert_eq!(v.state_keys().unwrap()[0], v.final_state_keys().unwrap()[0]);
                last = v.state_keys().unwrap().to_vec();
            }
        }
        assert!(v.terminated()[0], "env 0 reached the goal");
        assert_ne!(v.final_state_keys().unwrap()[0], last[0], "the final state is on the goal");
        assert_eq!(v.state_keys().unwrap()[0], v.envs()[0].state_key(), "the reset state");
        assert_ne!(v.state_keys().unwrap()[0], v.final_state_keys().unwrap()[0]);
    }
}

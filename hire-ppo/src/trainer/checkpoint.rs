//! Checkpoints of a [`Trainer`]: written atomically, and resumed so that on CPU with the same
//! thread count the continued run equals the uninterrupted one.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::state::{State, Trainer};
use crate::config::PpoConfig;
use hire_core::{Error, Result, RewardHook, VecEnv};

/// Checkpoint format version (bumped on incompatible changes; 2: `mixing` replaced `two_head`;
/// 3: the reward modules' state files are the adapter's, `nets` and `frozen`; 4: the state holds
/// the intrinsic return filter).
pub(crate) const FORMAT: u32 = 4;

/// The oldest format whose policy weights [`crate::Policy::load`] still reads (formats 3 and 4
/// changed only the reward modules' files and the trainer's state).
pub(crate) const POLICY_FORMAT: u32 = 2;

#[derive(Serialize, Deserialize)]
struct CheckpointMeta {
    format: u32,
    config: PpoConfig,
    state: State,
}

impl Trainer {
    /// Write a checkpoint into `dir` atomically: everything goes into a temp dir next to it,
    /// which then replaces `dir` by rename. Contents: `model.safetensors`, `optim.safetensors`,
    /// `state.json` (config, counters, RNG streams, episode window), `actions.bin` (the env
    /// replay log), `hook/` (the reward hook's own state).
    pub fn save_checkpoint(&self, dir: &Path) -> Result<()> {
        let name = dir.file_name().and_then(|s| s.to_str()).unwrap_or("checkpoint").to_string();
        let parent = dir.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        }
        std::fs::create_dir_all(tmp.join("hook")).map_err(|e| Error::io(&tmp, e))?;
        let model = tmp.join("model.safetensors");
        self.agent
            .varmap
            .save(&model)
            .map_err(|e| Error::Backend(format!("{}: {}", model.display(), hire_nn::candle_error(e))))?;
        self.opt.save(&tmp.join("optim.safetensors"))?;
        self.hook.save(&tmp.join("hook"))?;
        let meta = CheckpointMeta { format: FORMAT, config: self.cfg.clone(), state: self.st.clone() };
        let json = serde_json::to_string_pretty(&meta).map_err(|e| Error::Backend(e.to_string()))?;
        let sp = tmp.join("state.json");
        std::fs::write(&sp, json).map_err(|e| Error::io(&sp, e))?;
        let ap = tmp.join("actions.bin");
        let bytes: Vec<u8> = self.action_log.iter().flat_map(|a| a.to_le_bytes()).collect();
        std::fs::write(&ap, bytes).map_err(|e| Error::io(&ap, e))?;
        // Swap in: a directory cannot be renamed over a non-empty one, so move the old aside first
        // (a kill between the two renames is undone by `recover_checkpoint`).
        if dir.exists() {
            let old = parent.join(format!(".{name}.old-{}", std::process::id()));
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
            }
            std::fs::rename(dir, &old).map_err(|e| Error::io(dir, e))?;
            std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, e))?;
            std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
        } else {
            std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, e))?;
        }
        Ok(())
    }

    /// Finish a swap that [`save_checkpoint`](Self::save_checkpoint) did not: a process killed
    /// between its two renames leaves no `dir`, the previous checkpoint as `.<name>.old-<pid>` and
    /// the new, complete one as `.<name>.tmp-<pid>` beside it. Moves the new one (or, lacking it,
    /// the old one) into place; returns whether it did. Leaves anything else alone: a lone temp
    /// dir is a checkpoint killed while being written, and may be incomplete.
    pub fn recover_checkpoint(dir: &Path) -> Result<bool> {
        if dir.exists() {
            return Ok(false);
        }
        let (Some(parent), Some(name)) = (dir.parent(), dir.file_name().and_then(|s| s.to_str())) else {
            return Ok(false);
        };
        let Ok(entries) = std::fs::read_dir(parent) else {
            return Ok(false);
        };
        let prefix = format!(".{name}.old-");
        for e in entries.flatten() {
            let file = e.file_name();
            let Some(pid) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
                continue;
            };
            let (old, tmp) = (e.path(), parent.join(format!(".{name}.tmp-{pid}")));
            let from = if tmp.join("state.json").exists() { &tmp } else { &old };
            if !from.join("state.json").exists() {
                continue;
            }
            std::fs::rename(from, dir).map_err(|e| Error::io(dir, e))?;
            for leftover in [&old, &tmp] {
                if leftover.exists() {
                    std::fs::remove_dir_all(leftover).map_err(|e| Error::io(leftover, e))?;
                }
            }
            return Ok(true);
        }
        Ok(false)
    }

    /// Continue from a checkpoint written by [`save_checkpoint`](Self::save_checkpoint), with a
    /// freshly built env and hook of the same kind. The env is brought back to its state by
    /// resetting it with the recorded seed and replaying the recorded actions, so on CPU with
    /// the same thread count the continued run equals the uninterrupted one.
    pub fn resume(dir: &Path, env: Box<dyn VecEnv>, hook: Box<dyn RewardHook>) -> Result<Self> {
        let sp = dir.join("state.json");
        let text = std::fs::read_to_string(&sp).map_err(|e| Error::io(&sp, e))?;
        let meta: CheckpointMeta =
            serde_json::from_str(&text).map_err(|e| Error::Config(format!("{}: {e}", sp.display())))?;
        if meta.format != FORMAT {
            return Err(Error::Config(format!(
                "{}: checkpoint format {} (this build reads {FORMAT})",
                sp.display(),
                meta.format
            )));
        }
        let mut t = Self::new(meta.config, env, hook)?;
        let model = dir.join("model.safetensors");
        t.agent
            .varmap
            .load(&model)
            .map_err(|e| Error::Backend(format!("{}: {}", model.display(), hire_nn::candle_error(e))))?;
        t.opt.load(&dir.join("optim.safetensors"))?;
        t.hook.load(&dir.join("hook"))?;
        let ap = dir.join("actions.bin");
        let bytes = std::fs::read(&ap).map_err(|e| Error::io(&ap, e))?;
        t.action_log = bytes.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        t.st = meta.state;
        if t.st.episode_start.len() != t.cfg.num_envs || !t.action_log.len().is_multiple_of(t.cfg.num_envs) {
            return Err(Error::Config(format!("{}: checkpoint does not match {} envs", dir.display(), t.cfg.num_envs)));
        }
        if t.st.started {
            t.env.reset(t.st.env_seed)?;
            for chunk in t.action_log.chunks(t.cfg.num_envs) {
                t.env.step(chunk)?;
            }
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, what: &str) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("state.json"), what).unwrap();
    }

    fn read(dir: &Path) -> String {
        std::fs::read_to_string(dir.join("state.json")).unwrap()
    }

    /// Each place a kill can leave `save_checkpoint`'s swap, and what recovery makes of it.
    #[test]
    fn recover_checkpoint_finishes_an_interrupted_swap_only() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path();
        let last = p.join("last");
        // Killed between the renames: the new checkpoint goes into place, the old one away.
        write(&p.join(".last.old-7"), "old");
        write(&p.join(".last.tmp-7"), "new");
        assert!(Trainer::recover_checkpoint(&last).unwrap());
        assert_eq!(read(&last), "new");
        assert!(!p.join(".last.old-7").exists() && !p.join(".last.tmp-7").exists());
        // With a checkpoint in place there is nothing to do, whatever else lies beside it.
        write(&p.join(".last.tmp-8"), "half");
        assert!(!Trainer::recover_checkpoint(&last).unwrap());
        assert_eq!(read(&last), "new");
        // Killed while writing the first checkpoint: a lone temp dir may be incomplete, so no
        // checkpoint is made of it.
        std::fs::remove_dir_all(&last).unwrap();
        assert!(!Trainer::recover_checkpoint(&last).unwrap());
        assert!(!last.exists());
        // An old one without its new one (never left by the swap, but complete): it comes back.
        std::fs::remove_dir_all(p.join(".last.tmp-8")).unwrap();
        write(&p.join(".last.old-9"), "old");
        assert!(Trainer::recover_checkpoint(&last).unwrap());
        assert_eq!(read(&last), "old");
    }
}

//! What a run shows while it trains (a progress bar on a terminal, else a line every 10 s) and
//! the per-component means its summary keeps.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::time::Instant;

use hire_ppo::MetricsRecord;

/// What progress and final lines say instead of a return before the first episode ends.
pub const NO_EPISODE: &str = "no episode finished yet";

pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    last_line: Instant,
    start: Instant,
    start_step: u64,
}

impl Progress {
    pub fn new(total: u64, done: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_position(done);
            b
        });
        Self { bar, last_line: Instant::now(), start: Instant::now(), start_step: done }
    }

    pub fn update(&mut self, r: &MetricsRecord, total: u64) {
        let sps = (r.global_step - self.start_step) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let episodes = match (r.return_mean, r.success_rate) {
            (Some(ret), succ) => {
                let succ = succ.map(|x| format!("{:.0}%", 100.0 * x)).unwrap_or_else(|| "-".into());
                format!("return {ret:.3}  success {succ}")
            }
            (None, _) => NO_EPISODE.to_string(),
        };
        let msg = format!("{} sps {sps:.0}  {episodes}  episodes {}", r.phase.name(), r.episodes);
        match &self.bar {
            Some(b) => {
                b.set_position(r.global_step);
                b.set_message(msg);
            }
            None => {
                if self.last_line.elapsed().as_secs_f64() >= 10.0 || r.global_step >= total || r.update == 0 {
                    eprintln!("step {}/{total}  {msg}", r.global_step);
                    self.last_line = Instant::now();
                }
            }
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Running means of each component over the run (for summary.json).
#[derive(Default)]
pub struct ComponentMeans {
    sums: BTreeMap<String, (f64, u64)>,
}

impl ComponentMeans {
    pub fn add(&mut self, r: &MetricsRecord) {
        for c in &r.components {
            let e = self.sums.entry(c.name.clone()).or_default();
            e.0 += c.mean as f64;
            e.1 += 1;
        }
    }
    pub fn means(&self) -> BTreeMap<String, f64> {
        self.sums.iter().map(|(k, (s, n))| (k.clone(), s / (*n).max(1) as f64)).collect()
    }
}

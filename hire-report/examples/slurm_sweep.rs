//! Plan a small sweep as a Slurm job array, submit it, and later check it; used by
//! `scripts/slurm-local-test.sh` until `hire sweep --slurm` is wired in the CLI.
//!
//! ```text
//! slurm_sweep submit OUT HIRE_BIN [SPECS] [ENVS] [SEEDS]   # writes OUT/sweep.sbatch, runs sbatch, prints the job id
//! slurm_sweep check OUT                                   # exit 0 iff every run of OUT/manifest.json has its summary.json
//! ```
//! Spec planning needs the paper's reward and strategy names in the registry; this example
//! registers the same stand-ins as the tests (the real `hire` binary parses the specs itself).

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::PathBuf;
use std::process::ExitCode;

use hire_report::sweep::{Manifest, RunState, expand, parse_seeds, submit, write_slurm};
use hire_report::{RunSummary, SlurmOptions};

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("submit") if args.len() >= 3 => {
            let out = PathBuf::from(&args[1]);
            let specs = args.get(3).map_or("HIRE-C2;N;extrinsic", String::as_str);
            let envs: Vec<String> =
                args.get(4).map_or("EnvA,EnvB", String::as_str).split(',').map(String::from).collect();
            let seeds = parse_seeds(args.get(5).map_or("0..2", String::as_str)).map_err(|e| e.to_string())?;
            let plan = expand(specs, &envs, seeds).map_err(|e| e.to_string())?;
            let opts = SlurmOptions {
                out_dir: out,
                hire_bin: PathBuf::from(&args[2]),
                time: Some("00:10:00".into()),
                extra_args: vec!["--steps".into(), "256".into()],
                ..SlurmOptions::default()
            };
            let job = write_slurm(&plan, &opts).map_err(|e| e.to_string())?;
            eprintln!("wrote {} ({} array tasks, {} already done)", job.script.display(), job.array_len, job.skipped);
            let id = submit(&job.script).map_err(|e| e.to_string())?;
            println!("{id}");
            Ok(())
        }
        Some("check") if args.len() == 2 => {
            let path = Manifest::path(&PathBuf::from(&args[1]));
            let mut m = Manifest::load(&path).map_err(|e| e.to_string())?;
            m.refresh();
            m.save(&path).map_err(|e| e.to_string())?;
            let mut bad = 0;
            for r in &m.runs {
                let p = r.out_dir.join("summary.json");
                match RunSummary::read(&p) {
                    Ok(s) if s.spec == r.spec && s.env == r.env && s.seed == r.seed => {}
                    Ok(s) => {
                        bad += 1;
                        eprintln!("{}: summary is for {} {} seed{}", p.display(), s.spec, s.env, s.seed);
                    }
                    Err(e) => {
                        bad += 1;
                        eprintln!("missing or bad: {e}");
                    }
                }
            }
            println!("{} runs, {} done, {} bad", m.runs.len(), m.count(RunState::Done), bad);
            if bad == 0 { Ok(()) } else { Err(format!("{bad} runs lack a valid summary.json")) }
        }
        _ => Err("usage: slurm_sweep submit OUT HIRE_BIN [SPECS] [ENVS] [SEEDS] | slurm_sweep check OUT".into()),
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

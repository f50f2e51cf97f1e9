//! `hire run`'s arguments as data: whatever a [`RunRequest`] holds, `hire` parses its
//! `to_args()` back into the same request, so the sweep's command lines (local and Slurm) and
//! `hire bench` describe exactly the run they mean.

use std::path::PathBuf;

use clap::Parser;
use hire_cli::{Cli, Command};
use hire_core::RunRequest;
use proptest::prelude::*;

/// `hire ARGS` through the CLI's own parser, converted as `hire run` converts it.
fn parse(args: &[String]) -> RunRequest {
    let argv = std::iter::once("hire".to_string()).chain(args.iter().cloned());
    match Cli::try_parse_from(argv) {
        Ok(Cli { command: Command::Run(a) }) => RunRequest::from(&a),
        Ok(other) => panic!("{args:?} parsed as {other:?}"),
        Err(e) => panic!("{args:?}: {e}"),
    }
}

fn requests() -> Vec<RunRequest> {
    let base = |spec: &str, env: &str, seed| RunRequest::new(spec, env, seed);
    vec![
        base("C(N,R,I)", "MiniGrid-DoorKey-8x8-v0", 3),
        RunRequest {
            steps: Some(20_000),
            num_envs: Some(8),
            threads: Some(2),
            quiet: true,
            set: vec![
                "re3.k=3".into(),
                "lr=3e-4".into(),
                "network=\"espeholt\"".into(),
                "ngu.obs_norm = 'none'".into(),
                "a=b=c".into(),
                "-starts=with-dash".into(),
                "".into(),
                "say=\"it's a \\\"quote\\\"\"".into(),
            ],
            beta0: Some(-0.25),
            kappa: Some(1e-6),
            ..base("S(0.7*N, 0.3*R)", "DoorKey-8x8", 0)
        },
        RunRequest {
            preset: Some("procgen".into()),
            config: Some(PathBuf::from("cfg dir/my config.toml")),
            out: PathBuf::from("-out dir"),
            force: true,
            ..base("HIRE-C3", "procgen:maze", 7)
        },
        RunRequest {
            pretrain_steps: Some(256),
            finetune_steps: Some(512),
            resume: Some(PathBuf::from("runs/ale_Phoenix/P(N,R)/seed1")),
            threads: Some(1),
            record_rollouts: Some(2),
            ..base("P(N,R)", "ale:Phoenix", 1)
        },
        RunRequest { seed: u64::MAX, out: PathBuf::from("/abs/runs"), ..base("extrinsic", "gym:CartPole-v1", 0) },
    ]
}

#[test]
fn hire_run_parses_to_args_back_into_the_request() {
    for req in requests() {
        let args = req.to_args();
        assert_eq!(args[0], "run");
        assert_eq!(parse(&args), req, "{args:?}");
    }
}

#[test]
fn the_default_request_is_the_default_command_line() {
    // Flags left out on the command line are the request's defaults, and the other way round.
    let a = parse(&["run".into(), "R".into(), "--env".into(), "Empty-5x5".into()]);
    assert_eq!(a, RunRequest::new("R", "Empty-5x5", 0));
}

/// Any text, without NUL (an OS argument cannot hold one).
fn text() -> impl Strategy<Value = String> {
    "[^\u{0}]{0,12}"
}

/// Any path but the empty one (`hire run` refuses an empty path value).
fn path() -> impl Strategy<Value = PathBuf> {
    "[^\u{0}]{1,12}".prop_map(PathBuf::from)
}

fn request() -> impl Strategy<Value = RunRequest> {
    let ids = (
        "[^\u{0}-]{1}[^\u{0}]{0,10}",
        prop_oneof![text(), Just("MiniGrid-DoorKey-8x8-v0".into()), Just("procgen:maze".into())],
        any::<u64>(),
        path(),
        prop::collection::vec(text(), 0..4),
    );
    let numbers = (
        prop::option::of(any::<u64>()),
        prop::option::of(any::<usize>()),
        prop::option::of(any::<usize>()),
        prop::option::of(-1e9f64..1e9),
        prop::option::of(any::<f64>().prop_filter("NaN is not equal to itself", |x| !x.is_nan())),
        (prop::option::of(any::<u64>()), prop::option::of(any::<u64>())),
    );
    let flags = (prop::option::of(text()), prop::option::of(path()), prop::option::of(path()), any::<(bool, bool)>());
    (ids, numbers, flags).prop_map(|((spec, env, seed, out, set), nums, flags)| {
        let (steps, num_envs, threads, beta0, kappa, (pretrain, finetune)) = nums;
        let (preset, config, resume, (force, quiet)) = flags;
        RunRequest {
            steps,
            num_envs,
            preset,
            config,
            set,
            beta0,
            kappa,
            threads,
            out,
            resume,
            force,
            quiet,
            // `--finetune-steps` requires `--pretrain-steps`.
            finetune_steps: pretrain.and(finetune),
            pretrain_steps: pretrain,
            ..RunRequest::new(spec, env, seed)
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn any_request_survives_its_command_line(req in request()) {
        let args = req.to_args();
        prop_assert_eq!(parse(&args), req, "{:?}", args);
    }
}

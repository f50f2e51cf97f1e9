//! `hire spec <SPEC> [--candidates]`.

use clap::Args;
use hire_core::spec::{Member, Spec, candidates, paper_rewards, parse_family};
use hire_core::{Error, registry};

use crate::failure::Failure;

#[derive(Debug, Args)]
pub struct SpecArgs {
    /// A spec: `C(N,R,I)`, `S(0.7*N,0.3*R)`, `HIRE-C3`, `re3`, `extrinsic`.
    pub spec: String,
    /// For a family name (`HIRE-S2`): list every candidate of the paper's table for it.
    #[arg(long)]
    pub candidates: bool,
}

fn describe(spec: &Spec, depth: usize, weight: Option<f32>) {
    let pad = "  ".repeat(depth + 1);
    let w = weight.filter(|w| *w != 1.0).map(|w| format!("{w} * ")).unwrap_or_default();
    match spec {
        Spec::Extrinsic => say!("{pad}extrinsic only (no intrinsic reward)"),
        Spec::Reward(name) => match registry::find_reward(name) {
            Some(e) => say!("{pad}{w}{:<2} {:<13} {} — {}", e.code.unwrap_or("-"), e.name, e.display, e.summary),
            None => say!("{pad}{w}{name}"),
        },
        Spec::Fuse { strategy, members } => {
            let f = registry::find_fusion(strategy);
            say!("{pad}{w}{strategy} {} over {} members:", f.map(|f| f.name).unwrap_or("?"), members.len());
            for Member { weight, spec } in members {
                describe(spec, depth + 1, Some(*weight));
            }
        }
    }
}

/// `HIRE-<T><n>` as (registered strategy code, n), if the text is a family name.
fn family(text: &str) -> Option<(&'static str, usize)> {
    let f = parse_family(text)?;
    Some((f.fusion()?.code, f.n))
}

pub fn run(a: SpecArgs) -> Result<(), Failure> {
    let spec = Spec::parse(&a.spec)?;
    if a.candidates {
        let Some((code, n)) = family(&a.spec) else {
            return Err(Failure::usage(format!(
                "--candidates needs a family name like `HIRE-S2`, not `{}`",
                a.spec.trim()
            )));
        };
        let rw = paper_rewards();
        let list = candidates(code, n, &rw);
        say!("HIRE-{code}{n}: {} candidates over {}", list.len(), rw.join(", "));
        for c in list {
            say!("  {c}");
        }
        return Ok(());
    }
    say!("canonical: {spec}");
    match &spec {
        Spec::Fuse { strategy, .. } => {
            let name = registry::find_fusion(strategy).map(|f| f.name).unwrap_or("?");
            say!("strategy:  {strategy} ({name})");
        }
        Spec::Reward(_) => say!("strategy:  single reward"),
        Spec::Extrinsic => say!("strategy:  none"),
    }
    say!("members:");
    describe(&spec, 0, None);
    if spec.rewards().is_empty() && !matches!(spec, Spec::Extrinsic) {
        return Err(Error::Invalid("spec has no rewards".into()).into());
    }
    Ok(())
}

//! `hire list [rewards|fusions|envs]`.

use clap::{Args, ValueEnum};
use hire_core::registry;

use crate::failure::Failure;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum What {
    Rewards,
    Fusions,
    Envs,
}

#[derive(Debug, Args)]
pub struct ListArgs {
    /// What to list (everything when omitted).
    pub what: Option<What>,
}

pub fn run(a: ListArgs) -> Result<(), Failure> {
    let all = a.what.is_none();
    if all || matches!(a.what, Some(What::Rewards)) {
        say!("rewards:");
        for r in registry::rewards() {
            say!("  {:<2} {:<13} {:<14} {}", r.code.unwrap_or("-"), r.name, format!("[{}]", r.crate_name), r.summary);
        }
    }
    if all || matches!(a.what, Some(What::Fusions)) {
        say!("fusions:");
        for f in registry::fusions() {
            say!("  {:<2} {:<13} {:<14} {}", f.code, f.name, format!("[{}]", f.crate_name), f.summary);
        }
    }
    if all || matches!(a.what, Some(What::Envs)) {
        say!("envs:");
        for e in registry::env_families() {
            let ids = (e.known_ids)();
            let shown: Vec<&str> = ids.iter().take(6).map(|s| s.as_str()).collect();
            let more = if ids.len() > shown.len() { format!(", ... ({} ids)", ids.len()) } else { String::new() };
            say!("  {:<28} preset {:<9} {}", e.name, e.preset, e.summary);
            say!("  {:<28} e.g. {}{more}", "", shown.join(", "));
        }
    }
    Ok(())
}

//! A `hire` binary that also knows the `count` reward.
//!
//! Naming the plugin crate is what links its registration (the inventory linking rule).
use hire_count as _;

fn main() -> std::process::ExitCode {
    hire_cli::main()
}

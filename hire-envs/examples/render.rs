//! Renders an env layout to PNG: `cargo run -p hire-envs --example render -- ID SEED OUT.png [TILE] [pov]`
//! (what `hire env render --env ID --seed S --out map.png` does).

use std::path::Path;

use hire_envs::minigrid::MiniGridEnv;
use hire_envs::render::{render_rgb, render_view, write_png};

fn main() -> hire_core::Result<()> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let id = a.first().map(String::as_str).unwrap_or("MiniGrid-DoorKey-8x8-v0");
    let seed: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let out = a.get(2).map(String::as_str).unwrap_or("map.png");
    let tile: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(32);
    let mut env = MiniGridEnv::new(id)?;
    env.reset(Some(seed))?;
    let img = if a.get(4).is_some_and(|s| s == "pov") { render_view(&env, tile) } else { render_rgb(&env, tile, true) };
    write_png(Path::new(out), &img)?;
    println!("{out}: {} x {}", img.width, img.height);
    Ok(())
}

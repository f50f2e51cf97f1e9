//! MiniGrid throughput (filled in below).
fn main() {}

//! The hire command line as a library.
pub fn main() {}

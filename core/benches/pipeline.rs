//! Placeholder until the pipeline exists.
fn main() {}

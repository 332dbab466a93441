//! Benchmarks of the neural surrogate (filled in with the library).

fn main() {}

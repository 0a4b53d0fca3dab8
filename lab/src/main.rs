//! `teleop-lab`: offline estimation, analysis and fitting; synthetic records; virtual-time runs.
fn main() {}

//! # slave-station — the robot's side
//!
//! One job: `SlaveCore`, the sans-IO state machine of the slave station: it tracks the newest
//! position command, filters x, ẋ and F alike, estimates the contact environment online (EWRLS,
//! thesis ch. 4 and 6) and publishes only the parameters upstream, with the watchdog, limits and
//! e-stop inside. The `slave-station` binary drives this core; so does `teleop-lab`.

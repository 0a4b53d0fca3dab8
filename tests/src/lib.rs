//! # teleop-tests — end-to-end tests over the real binaries
//!
//! One job: tests in `tests/` that run the real programs (`teleop-lab` now; the stations, the
//! `netem` relay, the HTTP API and the dashboard later) as a user would, and check what they
//! print and write. This library only holds helpers for finding and running those binaries.

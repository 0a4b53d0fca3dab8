//! # teleop-netem — the network impairment model
//!
//! One job: a sans-IO, seeded model of an impaired network path (delay, jitter, loss,
//! duplication, reordering, rate limit), driven in the `handle_*`/`poll_*` style with time
//! passed in. The lab runs it in virtual time; the `netem` relay binary runs the very same model
//! between real sockets.

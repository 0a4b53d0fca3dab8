//! # teleop-sim — the simulated physical world
//!
//! One job: deterministic models of everything outside the software — the slave robot and its
//! cascaded position/velocity controller (thesis §3.3.1), contact environments (Kelvin-Voigt,
//! Hunt-Crossley, foam, layered, switching), the force sensor (10 kHz sampling averaged to
//! 200 Hz, noise, quantisation), the human operator and the haptic device (Phantom Omni-like).
//!
//! Pure: time is an argument and every random source is handed a seed. No clock, no socket.
//! The models are filled in by the "simulated world" issue; until then the crate holds only
//! the shared helpers the offline tools need.

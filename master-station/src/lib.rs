//! # master-station — the surgeon's side
//!
//! One job: `MasterCore`, the sans-IO state machine of the master station: it takes haptic
//! device samples and received datagrams, renders the local virtual environment from the
//! parameters the slave estimated (thesis eq. 4.6, 5.4, 5.5), and emits position commands and
//! device forces. The `master-station` binary (device I/O, 1 kHz haptic thread, QUIC, HTTP)
//! drives this core; so does `teleop-lab` in virtual time.

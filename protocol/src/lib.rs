//! # teleop-protocol — what travels between the stations
//!
//! One job: the wire messages (position commands downstream; parameters, forces and wave
//! variables upstream; control messages on a reliable stream), their envelope (version,
//! sequence number, sender timestamp), the one codec module (bincode 2, fixed-width
//! little-endian) and validation of every received value. Later also the QUIC link helpers.

//! The sans-IO link (`teleop_link::sansio::DirectLink`) over real sockets on loopback: mutual
//! TLS, datagrams both ways through the sinks, the stale filter, refusal of a stranger, and a
//! close the peer sees.

mod common;
use common::command;

use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};
use teleop_link::sansio::{DirectLink, Sink, State};
use teleop_link::{KeygenOptions, LinkConfig, LinkError, Pki, TlsIdentity};
use teleop_wire::{Envelope, ForceSample, Message, Role, SeqCounter};

const WAIT: Duration = Duration::from_secs(5);

fn localhost() -> std::net::SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// A sink into a bounded channel (never blocks: a full channel drops, as an exchange would).
fn sink() -> (Sink, Receiver<Envelope>) {
    let (tx, rx) = sync_channel(256);
    (
        Box::new(move |e| {
            let _ = tx.try_send(e);
        }),
        rx,
    )
}

/// Polls `done` every ms until it holds or `WAIT` passes.
fn eventually(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + WAIT;
    while !done() {
        assert!(Instant::now() < deadline, "not within {WAIT:?}: {what}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn datagrams_cross_both_ways_stale_ones_are_dropped_and_a_close_reaches_the_peer() {
    let pki = Pki::generate(&KeygenOptions::default()).unwrap();
    let config = LinkConfig::default();
    let (slave_sink, at_slave) = sink();
    let slave = DirectLink::listen(
        localhost(),
        &pki.identity(Role::Slave).unwrap(),
        &config,
        slave_sink,
    )
    .unwrap();
    let (master_sink, at_master) = sink();
    let master = DirectLink::connect(
        slave.local_addr().unwrap(),
        &pki.identity(Role::Master).unwrap(),
        "slave",
        &config,
        master_sink,
    )
    .unwrap();
    slave.wait_established(WAIT).unwrap();
    assert_eq!(master.state(), State::Established);

    for seq in 1..=10 {
        master.send_datagram(&command(seq)).unwrap();
        assert_eq!(at_slave.recv_timeout(WAIT).unwrap(), command(seq));
    }
    // A duplicate and an older one, then a new one: only the new one reaches the sink.
    master.send_datagram(&command(5)).unwrap();
    master.send_datagram(&command(3)).unwrap();
    master.send_datagram(&command(11)).unwrap();
    assert_eq!(at_slave.recv_timeout(WAIT).unwrap(), command(11));
    let s = slave.stats();
    assert_eq!((s.datagrams_received, s.datagrams_stale), (11, 2));
    let m = master.stats();
    assert_eq!(m.datagrams_sent, 13);
    assert_eq!(m.datagrams_displaced, 0);
    assert!(m.datagrams_sent_inline >= 1, "{m:?}");

    // Upstream, through the master's sink.
    let sent = SeqCounter::default().wrap(
        42,
        Message::ForceSample(ForceSample {
            force_n: 0.5,
            x_s_mm: 1.0,
            xdot_s_mm_s: 0.0,
        }),
    );
    slave.send_datagram(&sent).unwrap();
    assert_eq!(at_master.recv_timeout(WAIT).unwrap(), sent);

    // The sender refuses what the receiver would drop.
    assert!(matches!(
        master.send_datagram(&Envelope::new(13, 0, Message::Reset)),
        Err(LinkError::WrongChannel { kind: "Reset", .. })
    ));

    drop(master);
    eventually("the slave sees the master's close", || {
        matches!(slave.state(), State::Closed(_))
    });
    assert!(matches!(
        slave.send_datagram(&sent),
        Err(LinkError::ConnectionLost(_))
    ));
}

#[test]
fn a_master_from_another_ca_is_refused_by_the_slave() {
    let (ours, theirs) = (
        Pki::generate(&KeygenOptions::default()).unwrap(),
        Pki::generate(&KeygenOptions::default()).unwrap(),
    );
    // The intruder trusts our CA (so it would accept our slave), but its certificate is
    // signed by another CA.
    let intruder = TlsIdentity::from_pem(
        &theirs.master.cert_pem,
        &theirs.master.key_pem,
        &ours.ca_pem,
    )
    .unwrap();
    let config = LinkConfig::default();
    let (slave_sink, _at_slave) = sink();
    let slave = DirectLink::listen(
        localhost(),
        &ours.identity(Role::Slave).unwrap(),
        &config,
        slave_sink,
    )
    .unwrap();
    let (master_sink, _) = sink();
    let refused = DirectLink::connect(
        slave.local_addr().unwrap(),
        &intruder,
        "slave",
        &config,
        master_sink,
    )
    .unwrap_err();
    assert!(refused.is_tls_refusal(), "{refused}");
    let s = slave.wait_established(WAIT).unwrap_err();
    assert!(s.is_tls_refusal(), "{s}");
    assert!(s.to_string().contains("UnknownIssuer"), "{s}");
}

#[test]
fn a_slave_from_another_ca_is_refused_by_the_master() {
    let (ours, theirs) = (
        Pki::generate(&KeygenOptions::default()).unwrap(),
        Pki::generate(&KeygenOptions::default()).unwrap(),
    );
    let impostor =
        TlsIdentity::from_pem(&theirs.slave.cert_pem, &theirs.slave.key_pem, &ours.ca_pem).unwrap();
    let config = LinkConfig::default();
    let (slave_sink, _) = sink();
    let slave = DirectLink::listen(localhost(), &impostor, &config, slave_sink).unwrap();
    let (master_sink, _) = sink();
    let refused = DirectLink::connect(
        slave.local_addr().unwrap(),
        &ours.identity(Role::Master).unwrap(),
        "slave",
        &config,
        master_sink,
    )
    .unwrap_err();
    assert!(refused.is_tls_refusal(), "{refused}");
    assert!(refused.to_string().contains("UnknownIssuer"), "{refused}");
}

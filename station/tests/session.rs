//! `serve_link` over a real QUIC link on 127.0.0.1: bytes cross both ways through the
//! exchanges, each session's items carry its number, and a stop closes the link in order so
//! the peer sees `PeerClosed`.

use std::sync::Arc;
use std::time::Duration;
use teleop_link::{KeygenOptions, Link, Pki};
use teleop_station::{serve_link, Exchange, Inbound, SessionEnd, Shutdown};
use teleop_wire::{
    decode, encode, Channel, Envelope, Heartbeat, Message, PositionCommand, Role, Transmit,
};

fn transmit(channel: Channel, body: Message) -> Transmit {
    Transmit {
        channel,
        bytes: encode(&Envelope::new(0, 1_000, body)),
    }
}

/// Polls `f` every 5 ms for up to 10 s.
async fn eventually<T>(mut f: impl FnMut() -> Option<T>) -> T {
    for _ in 0..2_000 {
        if let Some(v) = f() {
            return v;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    panic!("timed out");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bytes_cross_both_ways_and_a_stop_closes_in_order() {
    let pki = Pki::generate(&KeygenOptions::default()).unwrap();
    let listener = Link::listen(
        "127.0.0.1:0".parse().unwrap(),
        &pki.identity(Role::Slave).unwrap(),
    )
    .unwrap();
    let addr = listener.local_addr().unwrap();
    let master_id = pki.identity(Role::Master).unwrap();
    let (m, s) = tokio::join!(Link::connect(addr, &master_id, "slave"), listener.accept());
    let (m, s) = (m.unwrap(), s.unwrap());

    let (mx, sx) = (Arc::new(Exchange::new()), Arc::new(Exchange::new()));
    let (m_stop, s_stop) = (Shutdown::new(), Shutdown::new());
    let master = tokio::spawn(serve_link(m, 7, Arc::clone(&mx), m_stop.clone()));
    let slave = tokio::spawn(serve_link(s, 3, Arc::clone(&sx), s_stop.clone()));

    // Each side's loop first hears that its session is up.
    let mut ordered = Vec::new();
    for (x, n) in [(&sx, 3), (&mx, 7)] {
        let up = eventually(|| {
            x.take_ordered(&mut ordered);
            ordered.pop()
        })
        .await;
        assert!(
            matches!(up, Inbound::Up { session, .. } if session == n),
            "{up:?}"
        );
    }

    // A command from the master's loop, tagged with its session, reaches the slave's loop
    // tagged with the slave's; one from a stale session is dropped.
    let command = Message::PositionCommand(PositionCommand {
        x_mm: [0.0, 0.0, 1.5],
        xdot_mm_s: [0.0; 3],
        model_version: None,
    });
    mx.send(6, transmit(Channel::Datagram, command));
    mx.send(7, transmit(Channel::Datagram, command));
    mx.send(
        7,
        transmit(
            Channel::Stream,
            Message::Heartbeat(Heartbeat {
                t_send_us: 5,
                echo: None,
            }),
        ),
    );
    let mut datagrams = Vec::new();
    let got = eventually(|| {
        sx.take_datagrams(&mut datagrams);
        datagrams.pop()
    })
    .await;
    assert_eq!(got.session, 3);
    assert_eq!(decode(&got.bytes).unwrap().body, command);
    let stream = eventually(|| {
        sx.take_ordered(&mut ordered);
        ordered.pop()
    })
    .await;
    match stream {
        Inbound::Stream(p) => assert!(matches!(
            decode(&p.bytes).unwrap().body,
            Message::Heartbeat(Heartbeat { t_send_us: 5, .. })
        )),
        other => panic!("{other:?}"),
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    sx.take_datagrams(&mut datagrams);
    assert!(datagrams.is_empty(), "the stale session's datagram leaked");

    // The master stops: its session ends Stopped, the slave's PeerClosed, and the slave's
    // loop is told.
    m_stop.trigger();
    let m_end = tokio::time::timeout(Duration::from_secs(10), master)
        .await
        .unwrap()
        .unwrap();
    let s_end = tokio::time::timeout(Duration::from_secs(10), slave)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(m_end, SessionEnd::Stopped);
    assert_eq!(s_end, SessionEnd::PeerClosed);
    let down = eventually(|| {
        sx.take_ordered(&mut ordered);
        ordered.pop()
    })
    .await;
    assert_eq!(
        down,
        Inbound::Down {
            session: 3,
            end: SessionEnd::PeerClosed
        }
    );
    s_stop.trigger();
}

//! The network side of one established link: three tokio tasks' worth of work that move
//! bytes between the [`Link`] and the [`Exchange`] until the link ends.
//!
//! - receive datagrams → re-encode → [`Exchange::push_datagram`] (the link has already
//!   decoded, validated and newest-wins-filtered them; the cores want bytes and check again);
//! - receive control messages → re-encode → [`Exchange::push_ordered`];
//! - a sender task of its own (sending on the control stream must not be raced in `select!`,
//!   see [`Link::send_control`]): waits for the loop's transmits, decodes them into envelopes
//!   and sends them, dropping any of another session.
//!
//! The session ends when the connection is lost, a ring overflows or the station stops; the
//! loop is told with [`Inbound::Down`]. On a stop the link is shut down in order (the control
//! stream finished and acknowledged, bounded in time) so the peer reads a normal close.

use crate::exchange::{Exchange, Inbound, Packet, SessionEnd};
use crate::shutdown::Shutdown;
use std::sync::Arc;
use std::time::Duration;
use teleop_link::{CloseCode, Link, LinkError, LinkStats};
use teleop_wire::{decode, encode};
use tracing::{debug, info, warn};

/// How often the link's invalid and stale counts are copied into the exchange's counters
/// (which the stations' status and `/metrics` show).
pub const LINK_COUNTS_EVERY: Duration = Duration::from_millis(100);

/// How long an orderly close may wait for the peer to acknowledge the control stream.
const CLOSE_WITHIN: Duration = Duration::from_millis(300);

/// Serves `link` as session number `session` (≥ 1) until it ends; see the module doc.
pub async fn serve_link(
    link: Link,
    session: u64,
    exchange: Arc<Exchange>,
    shutdown: Shutdown,
) -> SessionEnd {
    exchange.clear_outgoing();
    let up = Inbound::Up {
        session,
        peer: link.remote_address(),
    };
    if exchange.push_ordered(up).is_err() {
        link.close();
        return SessionEnd::Overflow;
    }
    let mut sender = tokio::spawn(send_loop(
        link.clone(),
        session,
        Arc::clone(&exchange),
        shutdown.clone(),
    ));
    let mut sender_done = false;
    let mut copied = LinkRejections::default();
    let end = tokio::select! {
        end = receive_datagrams(&link, session, &exchange) => end,
        never = copy_link_rejections(&link, &exchange, &mut copied) => match never {},
        end = receive_control(&link, session, &exchange) => end,
        end = &mut sender => {
            sender_done = true;
            end.unwrap_or_else(|e| SessionEnd::Lost(format!("sender task failed: {e}")))
        }
        () = shutdown.wait() => SessionEnd::Stopped,
    };
    // The link drops invalid and stale datagrams before the core sees them: say how many,
    // so a flood of bad input is accounted for (issue 6). Frames received but in none of the
    // three counts were pushed out of a full receive queue unread.
    let stats = link.stats();
    copied.bring_up_to_date(&stats, &exchange);
    info!(
        session,
        datagrams_received = stats.datagrams_received,
        datagrams_invalid = stats.datagrams_invalid,
        datagrams_stale = stats.datagrams_stale,
        datagram_frames_rx = stats.datagram_frames_rx,
        control_received = stats.control_received,
        control_invalid = stats.control_invalid,
        "link counters at the session's end"
    );
    match end {
        SessionEnd::Stopped => {
            // Let the sender flush what the loop queued last, then close in order.
            exchange.wake_sender();
            if !sender_done
                && tokio::time::timeout(CLOSE_WITHIN, &mut sender)
                    .await
                    .is_err()
            {
                sender.abort();
            }
            link.shutdown(CLOSE_WITHIN).await;
        }
        _ => {
            sender.abort();
            link.close();
        }
    }
    let down = Inbound::Down {
        session,
        end: end.clone(),
    };
    if exchange.push_ordered(down).is_err() {
        warn!(session, "the control loop is not draining its events");
    }
    end
}

/// What of a link's invalid and stale counts is already in the exchange.
#[derive(Debug, Default)]
struct LinkRejections {
    invalid: u64,
    stale: u64,
}

impl LinkRejections {
    fn bring_up_to_date(&mut self, stats: &LinkStats, exchange: &Exchange) {
        let invalid = stats.datagrams_invalid.saturating_sub(self.invalid);
        let stale = stats.datagrams_stale.saturating_sub(self.stale);
        if invalid + stale > 0 {
            exchange.add_link_rejections(invalid, stale);
        }
        self.invalid = stats.datagrams_invalid.max(self.invalid);
        self.stale = stats.datagrams_stale.max(self.stale);
    }
}

/// Calls `publish` at once and then every [`LINK_COUNTS_EVERY`]; never ends. The stations
/// copy their listener's or connector's attempt counts into the exchange with it
/// ([`Exchange::set_handshakes`]), for the status and `/metrics`.
pub async fn every_link_count(mut publish: impl FnMut()) -> std::convert::Infallible {
    let mut every = tokio::time::interval(LINK_COUNTS_EVERY);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        every.tick().await;
        publish();
    }
}

/// Copies the link's rejections into the exchange every [`LINK_COUNTS_EVERY`]; never ends.
async fn copy_link_rejections(
    link: &Link,
    exchange: &Exchange,
    copied: &mut LinkRejections,
) -> std::convert::Infallible {
    every_link_count(|| copied.bring_up_to_date(&link.stats(), exchange)).await
}

async fn receive_datagrams(link: &Link, session: u64, exchange: &Exchange) -> SessionEnd {
    loop {
        match link.recv_datagram().await {
            Ok(envelope) => exchange.push_datagram(Packet {
                session,
                bytes: encode(&envelope),
            }),
            Err(e) => return lost(e),
        }
    }
}

async fn receive_control(link: &Link, session: u64, exchange: &Exchange) -> SessionEnd {
    loop {
        match link.recv_control().await {
            Ok(envelope) => {
                let packet = Packet {
                    session,
                    bytes: encode(&envelope),
                };
                if exchange.push_ordered(Inbound::Stream(packet)).is_err() {
                    return SessionEnd::Overflow;
                }
            }
            Err(e) => return lost(e),
        }
    }
}

fn lost(e: LinkError) -> SessionEnd {
    match &e {
        LinkError::ControlStreamFinished => SessionEnd::PeerClosed,
        LinkError::ConnectionLost(quinn::ConnectionError::ApplicationClosed(c))
            if c.error_code == CloseCode::Normal.into() =>
        {
            SessionEnd::PeerClosed
        }
        _ => SessionEnd::Lost(e.to_string()),
    }
}

async fn send_loop(
    link: Link,
    session: u64,
    exchange: Arc<Exchange>,
    shutdown: Shutdown,
) -> SessionEnd {
    let (mut stream, mut datagrams) = (Vec::new(), Vec::new());
    loop {
        exchange.outgoing_ready().await;
        exchange.take_outgoing(&mut stream, &mut datagrams);
        for p in stream.drain(..).filter(|p| p.session == session) {
            match decode(&p.bytes) {
                Ok(envelope) => {
                    if let Err(e) = link.send_control(&envelope).await {
                        return lost(e);
                    }
                }
                Err(e) => warn!(
                    session,
                    "not sending a control message the core mis-encoded: {e}"
                ),
            }
        }
        for p in datagrams.drain(..).filter(|p| p.session == session) {
            let envelope = match decode(&p.bytes) {
                Ok(envelope) => envelope,
                Err(e) => {
                    warn!(session, "not sending a datagram the core mis-encoded: {e}");
                    continue;
                }
            };
            match link.send_datagram(&envelope) {
                Ok(()) => {}
                Err(e @ LinkError::ConnectionLost(_)) => return lost(e),
                // Too large for the path, or refused as invalid: a local bug, not a lost link.
                Err(e) => debug!(session, "datagram not sent: {e}"),
            }
        }
        if exchange.is_broken(session) {
            return SessionEnd::Overflow;
        }
        if shutdown.is_triggered() {
            return SessionEnd::Stopped;
        }
    }
}

//! The slave's network side: accept one master at a time, serve its link until it ends,
//! turn away any other master meanwhile, and refuse certificates our CA did not sign.
//!
//! One exception to "one at a time": the same master come back. A master that crashed and
//! restarted (or lost its path and reconnected) presents the same certificate on a new
//! connection while the slave still holds the dead one, which would otherwise keep it out
//! until the QUIC idle timeout (10 s; issue 11 measured 9.9 s). If the new connection's
//! certificate is the session's and the session's connection has been silent — not one
//! authenticated frame — for [`TAKEOVER_SILENCE`], the new connection takes the session over
//! at once: the old one is closed ([`TAKEN_OVER`]) and the new one served. A master that is
//! still talking keeps its session, and a second one is turned away ([`BUSY`]), so two
//! masters with one certificate cannot take turns.

use crate::exchange::HandshakeCounts;
use crate::session::every_link_count;
use crate::{serve_link, Exchange, SessionEnd, Shutdown};
use std::sync::Arc;
use std::time::Duration;
use teleop_link::{CloseCode, Link, LinkError, Listener};
use tracing::{info, warn};

/// The close code a second master gets while a session is active.
pub const BUSY: CloseCode = CloseCode::Other(2);

/// The close code of a session's old connection when the same master's new one takes over.
pub const TAKEN_OVER: CloseCode = CloseCode::Other(3);

/// How long the session's connection must have been silent for a new connection with the
/// same certificate to take over: 150 ms. A live master sends a command every 1 ms (and
/// acknowledges the slave's forces), so this is ≫ any gap of a live one, and past the
/// slave's own 100 ms hold (`safety.hold_after_ms`): the old session no longer steers.
pub const TAKEOVER_SILENCE: Duration = Duration::from_millis(150);

/// Accepts and serves masters until the stop flag; the listener's counts go to the exchange
/// as they change.
pub async fn run(listener: Listener, exchange: Arc<Exchange>, shutdown: Shutdown) {
    let publish = || {
        let stats = listener.stats();
        exchange.set_handshakes(HandshakeCounts {
            refused: stats.refused_full + stats.failed + stats.timed_out,
            retried: stats.retried,
            resource_errors: 0,
        });
    };
    tokio::select! {
        () = accept_and_serve(&listener, &exchange, shutdown) => {}
        never = every_link_count(publish) => match never {},
    }
    publish();
    listener.close();
}

async fn accept_and_serve(listener: &Listener, exchange: &Arc<Exchange>, shutdown: Shutdown) {
    let mut session = 0u64;
    let mut next: Option<Link> = None;
    loop {
        let link = match next.take() {
            Some(link) => link,
            None => {
                let accepted = tokio::select! {
                    r = listener.accept() => r,
                    () = shutdown.wait() => break,
                };
                match accepted {
                    Ok(link) => link,
                    Err(LinkError::EndpointClosed) => break,
                    Err(e) => {
                        log_refusal(&e);
                        continue;
                    }
                }
            }
        };
        session += 1;
        info!(peer = %link.remote_address(), session, "accepted a master");
        let serving = serve_link(
            link.clone(),
            session,
            Arc::clone(exchange),
            shutdown.clone(),
        );
        tokio::pin!(serving);
        let end = tokio::select! {
            end = &mut serving => end,
            newcomer = admit_others(listener, &link, exchange) => {
                link.close_with(TAKEN_OVER, "taken over by a new connection of the same master");
                let end = serving.await;
                exchange.count_takeover();
                info!(
                    session,
                    old = %link.remote_address(),
                    new = %newcomer.remote_address(),
                    "the master is back on a new connection: it takes the session over"
                );
                next = Some(newcomer);
                end
            }
        };
        match end {
            SessionEnd::Stopped => break,
            _ if next.is_some() => {}
            SessionEnd::PeerClosed => info!(
                session,
                "the master closed the session; waiting for a master"
            ),
            end => warn!(session, "session ended: {end}; waiting for a master"),
        }
    }
}

/// While a session is active, on `current`: returns a new connection that takes the session
/// over (module doc); turns away any other master.
async fn admit_others(listener: &Listener, current: &Link, exchange: &Exchange) -> Link {
    loop {
        match listener.accept().await {
            Ok(link) if link.same_peer(current) => {
                if silent_for(current, TAKEOVER_SILENCE).await {
                    return link;
                }
                exchange.count_turned_away();
                warn!(
                    peer = %link.remote_address(),
                    "turned away a new connection of the session's master: the current one is \
                     still talking"
                );
                link.close_with(BUSY, "busy: this master is connected already");
            }
            Ok(link) => {
                exchange.count_turned_away();
                warn!(
                    peer = %link.remote_address(),
                    "turned away a second master: a session is already active"
                );
                link.close_with(BUSY, "busy: another master is connected");
            }
            Err(LinkError::EndpointClosed) => std::future::pending::<()>().await,
            Err(e) => log_refusal(&e),
        }
    }
}

/// Whether `link` hears nothing (no authenticated frame) for `window`, or has ended.
async fn silent_for(link: &Link, window: Duration) -> bool {
    let heard = link.frames_heard();
    tokio::time::sleep(window).await;
    link.close_reason().is_some() || link.frames_heard() == heard
}

/// One line on a failed handshake, naming a certificate refusal as such (the link has
/// logged rustls' reason already).
/// Why rustls refused a master's certificate, in words, from its error text.
fn refusal_reason(error: &str) -> &'static str {
    if error.contains("xpired") {
        "its certificate has expired"
    } else if error.contains("NotValidYet") || error.contains("not valid yet") {
        "its certificate is not valid yet"
    } else if error.contains("UnknownIssuer") {
        "its certificate is not signed by our CA"
    } else if error.contains("extended key usage") {
        "its certificate is not for a master (no clientAuth extended key usage)"
    } else {
        "its certificate was not accepted"
    }
}

fn log_refusal(e: &LinkError) {
    match e {
        LinkError::Handshake {
            peer,
            source: quinn::ConnectionError::TransportError(_),
        } if e.is_tls_refusal() => warn!(
            %peer,
            "refused a master: {} ({e})",
            refusal_reason(&e.to_string())
        ),
        LinkError::Handshake { peer, .. } if e.is_tls_refusal() => warn!(
            %peer,
            "a master refused our certificate: its CA did not sign ours ({e})"
        ),
        other => warn!("no link with a master: {other}"),
    }
}

#[cfg(test)]
mod tests {
    use super::refusal_reason;

    #[test]
    fn refusals_are_worded_by_their_cause() {
        assert_eq!(
            refusal_reason("invalid peer certificate: UnknownIssuer"),
            "its certificate is not signed by our CA"
        );
        assert_eq!(
            refusal_reason("invalid peer certificate: certificate expired: verification time 1 (UNIX), but certificate is not valid after 0"),
            "its certificate has expired"
        );
        assert_eq!(
            refusal_reason("invalid peer certificate: Other(OtherError(the master's certificate carries no extended key usage; a master certificate must carry clientAuth (1.3.6.1.5.5.7.3.2)))"),
            "its certificate is not for a master (no clientAuth extended key usage)"
        );
        assert_eq!(
            refusal_reason("invalid peer certificate: certificate does not allow extended key usage for client authentication, allows server authentication"),
            "its certificate is not for a master (no clientAuth extended key usage)"
        );
        assert_eq!(
            refusal_reason("invalid peer certificate: BadSignature"),
            "its certificate was not accepted"
        );
    }
}

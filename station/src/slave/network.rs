//! The slave's network side: accept one master at a time, serve its link until it ends,
//! turn away any other master meanwhile, and refuse certificates our CA did not sign.

use crate::{serve_link, Exchange, SessionEnd, Shutdown};
use std::sync::Arc;
use teleop_link::{CloseCode, LinkError, Listener};
use tracing::{info, warn};

/// The close code a second master gets while a session is active.
pub const BUSY: CloseCode = CloseCode::Other(2);

/// Accepts and serves masters until the stop flag.
pub async fn run(listener: Listener, exchange: Arc<Exchange>, shutdown: Shutdown) {
    let mut session = 0u64;
    loop {
        let accepted = tokio::select! {
            r = listener.accept() => r,
            () = shutdown.wait() => break,
        };
        let link = match accepted {
            Ok(link) => link,
            Err(LinkError::EndpointClosed) => break,
            Err(e) => {
                log_refusal(&e);
                continue;
            }
        };
        session += 1;
        info!(peer = %link.remote_address(), session, "accepted a master");
        let end = tokio::select! {
            end = serve_link(link, session, Arc::clone(&exchange), shutdown.clone()) => end,
            never = turn_away_others(&listener) => match never {},
        };
        match end {
            SessionEnd::Stopped => break,
            SessionEnd::PeerClosed => info!(
                session,
                "the master closed the session; waiting for a master"
            ),
            end => warn!(session, "session ended: {end}; waiting for a master"),
        }
    }
    listener.close();
}

/// While a session is active: accept any other master and close its link at once.
async fn turn_away_others(listener: &Listener) -> std::convert::Infallible {
    loop {
        match listener.accept().await {
            Ok(link) => {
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
            refusal_reason("invalid peer certificate: BadSignature"),
            "its certificate was not accepted"
        );
    }
}

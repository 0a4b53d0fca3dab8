//! Who the relay's client is: whose datagrams go down to the server, and where the server's
//! go up. Anyone who can reach the listen port can send to it; only the client is relayed.
//!
//! Three policies ([`ClientPolicy`]):
//!
//! - **`Quic`** (the default): the client is the first peer that completes a QUIC handshake
//!   with the server through the relay. The relay decrypts nothing; it reads the headers
//!   ([`quic`](crate::quic)):
//!   1. a sender becomes a *candidate* by sending a client's opening datagram — a version-1
//!      Initial padded to 1200 bytes — and is remembered with the connection ID it asked to
//!      be reached at (the Initial's Source Connection ID);
//!   2. a candidate's datagrams go down (at most [`MAX_UNANSWERED`] before the server has
//!      answered it); the server's datagrams go to the candidate whose connection ID they
//!      carry as Destination Connection ID, so replies never go to the wrong peer;
//!   3. the first 1-RTT (short-header) packet the server sends to a candidate's ID shows the
//!      two have been through the TLS handshake — the server holds 1-RTT keys for that peer
//!      only after it — and makes the candidate the client; from then on every server
//!      datagram that is not for another candidate goes to the client;
//!   4. a later candidate takes over only if it completes a handshake the same way while the
//!      client has been silent for [`REBIND_SILENCE_US`] (a master that reconnects opens a
//!      new socket and stops sending from the old one; a live one sends at 1 kHz).
//!
//!   Everything else — a 1-byte flood, datagrams that only look like QUIC, anything from a
//!   sender that is neither client nor candidate — is dropped and counted (`foreign`). A
//!   flood cannot satisfy step 3: it needs the server's answer on its own connection ID, and
//!   the server answers only a real handshake. What this does not stop: a peer that runs a
//!   real QUIC handshake with the server before the master does (it cannot pass the mutual
//!   TLS, but the server's packets closing it are 1-RTT) is taken for the client until it
//!   falls silent. Where that matters, pin the client. `host` limits all of this to one IP.
//! - **`Pinned`**: only this address; everything from it goes down, everything from the
//!   server goes to it.
//! - **`FirstSender`**: the first address that sends anything, for plain UDP that has no
//!   handshake to watch (tests, benchmarks). A 1-byte datagram claims it: use it only where
//!   nobody else can reach the listen port.

use std::fmt;
use std::net::{IpAddr, SocketAddr};
use std::str::FromStr;

use crate::quic::{self, ConnectionId, Header};

/// Candidates remembered at once; when full, the least recently heard one that has not
/// completed a handshake makes room (or, if all have, the least recently heard).
pub const MAX_CANDIDATES: usize = 16;

/// Connection IDs remembered per candidate (its Initials' Source Connection IDs).
const MAX_IDS: usize = 4;

/// Datagrams a candidate may send down before the server has answered it once (a client
/// retransmits its Initial a few times; a flood of look-alikes stops here).
pub const MAX_UNANSWERED: u32 = 64;

/// How long the client must have been silent, µs, before another peer that completed a
/// handshake takes its place (1 s: a station sends at 200 Hz or more).
pub const REBIND_SILENCE_US: u64 = 1_000_000;

/// How the relay decides who its client is (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClientPolicy {
    /// The first peer that completes a QUIC handshake through the relay; with `host`, only
    /// senders from that IP are considered.
    Quic {
        /// Only this IP's senders (any port); `None`: any sender.
        host: Option<IpAddr>,
    },
    /// Exactly this address.
    Pinned(SocketAddr),
    /// The first address that sends anything (plain UDP; see the module docs).
    FirstSender,
}

impl Default for ClientPolicy {
    fn default() -> Self {
        ClientPolicy::Quic { host: None }
    }
}

impl fmt::Display for ClientPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClientPolicy::Quic { host: None } => f.write_str("quic"),
            ClientPolicy::Quic { host: Some(ip) } => write!(f, "{ip}"),
            ClientPolicy::Pinned(addr) => write!(f, "{addr}"),
            ClientPolicy::FirstSender => f.write_str("first-sender"),
        }
    }
}

/// What `--client` accepts, for error messages.
pub const CLIENT_EXPECTED: &str = "expected IP:PORT (only that address), IP (the first peer \
     from that IP to complete a QUIC handshake), `quic` (the first peer to complete a QUIC \
     handshake; the default) or `first-sender` (plain UDP: the first address to send)";

impl FromStr for ClientPolicy {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        match s {
            "quic" => return Ok(ClientPolicy::Quic { host: None }),
            "first-sender" => return Ok(ClientPolicy::FirstSender),
            _ => {}
        }
        if let Ok(addr) = s.parse::<SocketAddr>() {
            return Ok(ClientPolicy::Pinned(addr));
        }
        let ip = s.trim_start_matches('[').trim_end_matches(']');
        if let Ok(ip) = ip.parse::<IpAddr>() {
            return Ok(ClientPolicy::Quic { host: Some(ip) });
        }
        Err(format!("`{s}`: {CLIENT_EXPECTED}"))
    }
}

/// What to do with a datagram that reached the listen socket.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// Relay it down to the server.
    Forward,
    /// Drop it: not from the client (counted as `foreign`).
    Foreign,
}

/// The client, once known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Client {
    addr: SocketAddr,
    /// When a datagram from it last arrived, µs.
    last_heard_us: u64,
}

/// A peer on its way through a handshake.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Candidate {
    addr: SocketAddr,
    ids: Vec<ConnectionId>,
    last_heard_us: u64,
    /// Datagrams it sent before the server first answered it.
    unanswered: u32,
    /// The server has sent it something.
    answered: bool,
    /// The server has sent it a 1-RTT packet.
    completed: bool,
}

impl Candidate {
    fn remember(&mut self, id: ConnectionId) {
        if !self.ids.contains(&id) {
            if self.ids.len() == MAX_IDS {
                self.ids.remove(0);
            }
            self.ids.push(id);
        }
    }
}

/// The relay's knowledge of its client: a sans-IO state machine, time passed in (µs on the
/// relay clock). The receiver of the listen socket asks [`Peers::on_down`] about each
/// datagram; the timer asks [`Peers::route_up`] where each server datagram goes.
#[derive(Debug, Clone)]
pub(crate) struct Peers {
    policy: ClientPolicy,
    client: Option<Client>,
    candidates: Vec<Candidate>,
}

impl Peers {
    pub(crate) fn new(policy: ClientPolicy) -> Self {
        let client = match policy {
            ClientPolicy::Pinned(addr) => Some(Client {
                addr,
                last_heard_us: 0,
            }),
            _ => None,
        };
        Self {
            policy,
            client,
            candidates: Vec::new(),
        }
    }

    /// The client, once known (pinned: from the start).
    pub(crate) fn client(&self) -> Option<SocketAddr> {
        self.client.map(|c| c.addr)
    }

    /// A datagram from `from` arrived at the listen socket at `now_us`.
    pub(crate) fn on_down(&mut self, now_us: u64, from: SocketAddr, datagram: &[u8]) -> Verdict {
        let host = match self.policy {
            ClientPolicy::Pinned(addr) => return verdict(same_addr(from, addr)),
            ClientPolicy::FirstSender => {
                let client = self.client.get_or_insert(Client {
                    addr: from,
                    last_heard_us: now_us,
                });
                return verdict(client.addr == from);
            }
            ClientPolicy::Quic { host } => host,
        };
        if host.is_some_and(|ip| !same_ip(from.ip(), ip)) {
            return Verdict::Foreign;
        }
        if let Some(client) = self.client.as_mut().filter(|c| c.addr == from) {
            client.last_heard_us = client.last_heard_us.max(now_us);
            return Verdict::Forward;
        }
        let opening = quic::client_initial(datagram);
        let i = match self.candidates.iter().position(|c| c.addr == from) {
            Some(i) => i,
            None if opening.is_some() => self.admit(from),
            None => return Verdict::Foreign,
        };
        let c = &mut self.candidates[i];
        c.last_heard_us = c.last_heard_us.max(now_us);
        if let Some(id) = opening {
            c.remember(id);
        }
        if !c.answered {
            if c.unanswered >= MAX_UNANSWERED {
                return Verdict::Foreign;
            }
            c.unanswered += 1;
        }
        if c.completed {
            self.promote_if_free(i, now_us);
        }
        Verdict::Forward
    }

    /// Where a datagram from the server, released at `now_us`, goes: the candidate whose
    /// connection ID it carries, else the client; `None` if there is neither.
    pub(crate) fn route_up(&mut self, now_us: u64, datagram: &[u8]) -> Option<SocketAddr> {
        match self.policy {
            ClientPolicy::Pinned(addr) => return Some(addr),
            ClientPolicy::FirstSender => return self.client(),
            ClientPolicy::Quic { .. } => {}
        }
        let found = match quic::header(datagram) {
            Some(Header::Long { dcid, .. }) => self
                .candidates
                .iter()
                .position(|c| c.ids.contains(&dcid))
                .map(|i| (i, false)),
            Some(Header::Short) => self
                .candidates
                .iter()
                .position(|c| c.ids.iter().any(|id| id.addresses_short(datagram)))
                .map(|i| (i, true)),
            None => None,
        };
        let Some((i, one_rtt)) = found else {
            return self.client();
        };
        let c = &mut self.candidates[i];
        let addr = c.addr;
        c.answered = true;
        if one_rtt {
            c.completed = true;
            self.promote_if_free(i, now_us);
        }
        Some(addr)
    }

    /// Remember a new candidate, making room if needed; its index.
    fn admit(&mut self, addr: SocketAddr) -> usize {
        if self.candidates.len() >= MAX_CANDIDATES {
            let victim = self
                .candidates
                .iter()
                .enumerate()
                .min_by_key(|(_, c)| (c.completed, c.last_heard_us))
                .map(|(i, _)| i)
                .expect("the table is full, so not empty");
            self.candidates.swap_remove(victim);
        }
        self.candidates.push(Candidate {
            addr,
            ids: Vec::with_capacity(1),
            last_heard_us: 0,
            unanswered: 0,
            answered: false,
            completed: false,
        });
        self.candidates.len() - 1
    }

    /// Candidate `i` has completed a handshake: it becomes the client if there is none, or
    /// if the client has been silent for [`REBIND_SILENCE_US`].
    fn promote_if_free(&mut self, i: usize, now_us: u64) {
        let free = self
            .client
            .is_none_or(|c| now_us.saturating_sub(c.last_heard_us) >= REBIND_SILENCE_US);
        if free {
            let c = self.candidates.swap_remove(i);
            self.client = Some(Client {
                addr: c.addr,
                last_heard_us: c.last_heard_us,
            });
        }
    }
}

fn verdict(relay: bool) -> Verdict {
    if relay {
        Verdict::Forward
    } else {
        Verdict::Foreign
    }
}

/// The same IP, an IPv4 address and its IPv4-mapped IPv6 form alike (a dual-stack socket
/// reports IPv4 senders in the mapped form).
fn same_ip(a: IpAddr, b: IpAddr) -> bool {
    a.to_canonical() == b.to_canonical()
}

fn same_addr(a: SocketAddr, b: SocketAddr) -> bool {
    a.port() == b.port() && same_ip(a.ip(), b.ip())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quic::tests::{initial, long, short};

    const MASTER: &str = "127.0.0.1:5001";
    const FOREIGN: &str = "127.0.0.1:6666";
    const MASTER_ID: [u8; 8] = [0xa1; 8];

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    /// The server's reply in a handshake's long header, to `dcid`.
    fn handshake_to(dcid: &[u8]) -> Vec<u8> {
        long(0xe0, 1, dcid, &[0x55; 8], 1200)
    }

    /// A master that has opened and been answered, with the server's first 1-RTT packet.
    fn handshaken(peers: &mut Peers, from: &str, id: &[u8], t: u64) {
        assert_eq!(peers.on_down(t, addr(from), &initial(id)), Verdict::Forward);
        assert_eq!(peers.route_up(t + 10, &handshake_to(id)), Some(addr(from)));
        assert_eq!(
            peers.on_down(t + 20, addr(from), &long(0xe0, 1, &[0x55; 8], id, 100)),
            Verdict::Forward
        );
        assert_eq!(peers.route_up(t + 30, &short(id)), Some(addr(from)));
    }

    #[test]
    fn the_first_peer_to_complete_a_handshake_becomes_the_client() {
        let mut peers = Peers::new(ClientPolicy::default());
        assert_eq!(peers.client(), None);
        handshaken(&mut peers, MASTER, &MASTER_ID, 0);
        assert_eq!(peers.client(), Some(addr(MASTER)));
        // From now on its datagrams go down whatever they are, and the server's go to it.
        assert_eq!(peers.on_down(40, addr(MASTER), &[1]), Verdict::Forward);
        assert_eq!(peers.route_up(50, &short(&[0x99; 8])), Some(addr(MASTER)));
    }

    #[test]
    fn a_flood_is_foreign_and_never_gets_a_reply() {
        let mut peers = Peers::new(ClientPolicy::default());
        // Before the master: 1-byte datagrams and short-header look-alikes are foreign.
        for t in 0..1_000 {
            assert_eq!(peers.on_down(t, addr(FOREIGN), &[0]), Verdict::Foreign);
            assert_eq!(
                peers.on_down(t, addr(FOREIGN), &short(&MASTER_ID)),
                Verdict::Foreign
            );
        }
        handshaken(&mut peers, MASTER, &MASTER_ID, 2_000);
        // Initial look-alikes: a few go down (the server drops them), then foreign.
        let forwarded = (0..1_000)
            .filter(|&t| {
                peers.on_down(3_000 + t, addr(FOREIGN), &initial(&[0xf0; 8])) == Verdict::Forward
            })
            .count();
        assert_eq!(forwarded, MAX_UNANSWERED as usize);
        // The server's packets still all go to the master.
        assert_eq!(
            peers.route_up(5_000, &short(&MASTER_ID)),
            Some(addr(MASTER))
        );
        assert_eq!(
            peers.route_up(5_000, &handshake_to(&MASTER_ID)),
            Some(addr(MASTER))
        );
        assert_eq!(peers.client(), Some(addr(MASTER)));
    }

    #[test]
    fn replies_go_to_the_candidate_they_are_for() {
        let mut peers = Peers::new(ClientPolicy::default());
        let other = "127.0.0.1:5002";
        peers.on_down(0, addr(MASTER), &initial(&MASTER_ID));
        peers.on_down(1, addr(other), &initial(&[0xb2; 8]));
        assert_eq!(
            peers.route_up(2, &handshake_to(&[0xb2; 8])),
            Some(addr(other))
        );
        assert_eq!(
            peers.route_up(3, &handshake_to(&MASTER_ID)),
            Some(addr(MASTER))
        );
        // Not for either, and no client yet: nowhere.
        assert_eq!(peers.route_up(4, &handshake_to(&[0xc3; 8])), None);
        assert_eq!(peers.route_up(4, &[0x41]), None);
        assert_eq!(peers.client(), None);
    }

    #[test]
    fn a_second_handshake_takes_over_only_from_a_silent_client() {
        let mut peers = Peers::new(ClientPolicy::default());
        handshaken(&mut peers, MASTER, &MASTER_ID, 0);
        // Another peer completes a handshake while the master still sends: it gets its own
        // replies, but not the client's place.
        let other = "127.0.0.1:5002";
        let id = [0xb2; 8];
        peers.on_down(500_000, addr(MASTER), &[1]);
        handshaken(&mut peers, other, &id, 600_000);
        assert_eq!(peers.client(), Some(addr(MASTER)));
        assert_eq!(peers.route_up(600_100, &short(&id)), Some(addr(other)));
        assert_eq!(
            peers.route_up(600_100, &short(&MASTER_ID)),
            Some(addr(MASTER))
        );
        // The master falls silent (a reconnecting master has left its old socket): 1 s
        // after its last datagram the new peer is the client.
        assert_eq!(
            peers.route_up(500_000 + REBIND_SILENCE_US - 1, &short(&id)),
            Some(addr(other))
        );
        assert_eq!(peers.client(), Some(addr(MASTER)));
        assert_eq!(
            peers.on_down(500_000 + REBIND_SILENCE_US, addr(other), &[2]),
            Verdict::Forward
        );
        assert_eq!(peers.client(), Some(addr(other)));
        assert_eq!(
            peers.on_down(2_000_000, addr(MASTER), &[3]),
            Verdict::Foreign
        );
    }

    #[test]
    fn a_candidate_the_server_never_answers_is_cut_off() {
        let mut peers = Peers::new(ClientPolicy::default());
        let sent = (0..200)
            .filter(|&t| peers.on_down(t, addr(MASTER), &initial(&MASTER_ID)) == Verdict::Forward)
            .count();
        assert_eq!(sent, MAX_UNANSWERED as usize);
        // Once answered, it is no longer counted.
        peers.route_up(300, &handshake_to(&MASTER_ID));
        assert_eq!(peers.on_down(301, addr(MASTER), &[7]), Verdict::Forward);
    }

    #[test]
    fn the_candidate_table_is_bounded_and_keeps_completed_ones() {
        let mut peers = Peers::new(ClientPolicy::default());
        handshaken(&mut peers, MASTER, &MASTER_ID, 0);
        let early = "127.0.0.1:5002";
        handshaken(&mut peers, early, &[0xb2; 8], 100);
        // The master is the client; `early` completed but waits. A crowd of openers cannot
        // push `early` out.
        for port in 0..(3 * MAX_CANDIDATES as u16) {
            let from = SocketAddr::new("127.0.0.1".parse().unwrap(), 7000 + port);
            peers.on_down(1_000 + u64::from(port), from, &initial(&port.to_be_bytes()));
        }
        assert!(peers.candidates.len() <= MAX_CANDIDATES);
        assert_eq!(peers.route_up(9_000, &short(&[0xb2; 8])), Some(addr(early)));
    }

    #[test]
    fn a_pinned_client_is_the_only_one() {
        let mut peers = Peers::new(ClientPolicy::Pinned(addr(MASTER)));
        assert_eq!(peers.client(), Some(addr(MASTER)));
        assert_eq!(peers.on_down(0, addr(MASTER), &[1]), Verdict::Forward);
        assert_eq!(
            peers.on_down(0, addr(FOREIGN), &initial(&[1; 8])),
            Verdict::Foreign
        );
        assert_eq!(
            peers.route_up(1, &handshake_to(&[1; 8])),
            Some(addr(MASTER))
        );
        // A dual-stack socket sees the mapped form.
        let mapped = addr("[::ffff:127.0.0.1]:5001");
        assert_eq!(peers.on_down(2, mapped, &[1]), Verdict::Forward);
    }

    #[test]
    fn a_pinned_host_filters_then_the_handshake_rule_applies() {
        let mut peers = Peers::new(ClientPolicy::Quic {
            host: Some("127.0.0.1".parse().unwrap()),
        });
        let elsewhere = "10.0.0.9:5001";
        assert_eq!(
            peers.on_down(0, addr(elsewhere), &initial(&[1; 8])),
            Verdict::Foreign
        );
        handshaken(&mut peers, MASTER, &MASTER_ID, 10);
        assert_eq!(peers.client(), Some(addr(MASTER)));
    }

    #[test]
    fn first_sender_keeps_the_first() {
        let mut peers = Peers::new(ClientPolicy::FirstSender);
        assert_eq!(peers.route_up(0, &[1]), None);
        assert_eq!(peers.on_down(1, addr(MASTER), &[1]), Verdict::Forward);
        assert_eq!(peers.on_down(2, addr(FOREIGN), &[1]), Verdict::Foreign);
        assert_eq!(peers.route_up(3, &[1]), Some(addr(MASTER)));
    }

    #[test]
    fn the_policy_parses_from_the_command_line_spellings() {
        let p = |s: &str| s.parse::<ClientPolicy>();
        assert_eq!(p("quic"), Ok(ClientPolicy::default()));
        assert_eq!(p("first-sender"), Ok(ClientPolicy::FirstSender));
        assert_eq!(p(MASTER), Ok(ClientPolicy::Pinned(addr(MASTER))));
        assert_eq!(
            p("[::1]"),
            Ok(ClientPolicy::Quic {
                host: Some("::1".parse().unwrap())
            })
        );
        assert_eq!(
            p("10.1.2.3"),
            Ok(ClientPolicy::Quic {
                host: Some("10.1.2.3".parse().unwrap())
            })
        );
        let e = p("master.local").unwrap_err();
        assert!(e.contains("master.local") && e.contains("IP:PORT"), "{e}");
        for policy in [
            ClientPolicy::default(),
            ClientPolicy::FirstSender,
            ClientPolicy::Pinned(addr(MASTER)),
        ] {
            assert_eq!(p(&policy.to_string()), Ok(policy));
        }
    }
}

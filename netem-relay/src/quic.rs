//! What the relay reads of a QUIC datagram without decrypting anything: the first packet's
//! header form, version, type and connection IDs — the fields RFC 8999 keeps the same in every
//! QUIC version, and the packet types of QUIC version 1 (RFC 9000 §17).
//!
//! The relay uses them to learn its client ([`client`](crate::client)): a client's Initial
//! names the connection ID it wants to be reached at (its Source Connection ID), and every
//! packet the server sends to it carries that ID as its Destination Connection ID.
//!
//! Only the form bit (0x80) is trusted: the fixed bit (0x40) may be greased (RFC 9287), which
//! quinn does when both ends allow it.

/// RFC 9000 §14.1: a client pads every datagram carrying an Initial to at least this many
/// bytes.
pub(crate) const MIN_INITIAL_DATAGRAM: usize = 1200;

/// The longest connection ID QUIC version 1 allows (RFC 9000 §17.2), bytes.
pub(crate) const MAX_CID_LEN: usize = 20;

/// QUIC version 1.
const VERSION_1: u32 = 1;

/// A connection ID of up to [`MAX_CID_LEN`] bytes, stored inline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ConnectionId {
    len: u8,
    bytes: [u8; MAX_CID_LEN],
}

impl ConnectionId {
    /// `bytes` as a connection ID; `None` if longer than [`MAX_CID_LEN`].
    pub(crate) fn new(bytes: &[u8]) -> Option<Self> {
        if bytes.len() > MAX_CID_LEN {
            return None;
        }
        let mut id = ConnectionId {
            len: bytes.len() as u8,
            bytes: [0; MAX_CID_LEN],
        };
        id.bytes[..bytes.len()].copy_from_slice(bytes);
        Some(id)
    }

    /// The ID's bytes.
    pub(crate) fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    /// Whether this (non-empty) ID is the Destination Connection ID of the short-header
    /// packet `datagram` (a short header does not say how long its ID is: the ID's own
    /// length is used).
    pub(crate) fn addresses_short(&self, datagram: &[u8]) -> bool {
        self.len > 0
            && datagram
                .get(1..1 + usize::from(self.len))
                .is_some_and(|dcid| dcid == self.as_bytes())
    }
}

/// The type of a long-header packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LongType {
    /// A version-1 Initial (RFC 9000 §17.2.2).
    Initial,
    /// A version-1 Handshake packet (§17.2.4).
    Handshake,
    /// A version-1 0-RTT or Retry packet, or a packet of another version.
    Other,
    /// Version Negotiation (version 0, §17.2.1).
    VersionNegotiation,
}

/// The header of the first QUIC packet in a datagram, as far as it is readable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Header {
    /// A long header (the handshake): its type and connection IDs.
    Long {
        /// The packet type.
        kind: LongType,
        /// The Destination Connection ID: whom it is for.
        dcid: ConnectionId,
        /// The Source Connection ID: where its sender wants to be reached.
        scid: ConnectionId,
    },
    /// A short header: a 1-RTT packet, sent only with the keys a TLS handshake made (its
    /// Destination Connection ID follows the first byte; its length is not written).
    Short,
}

/// The header of the first packet in `datagram`; `None` if it cannot be a QUIC packet (empty,
/// truncated, or a connection ID longer than QUIC allows).
pub(crate) fn header(datagram: &[u8]) -> Option<Header> {
    let first = *datagram.first()?;
    if first & 0x80 == 0 {
        return (datagram.len() > 1).then_some(Header::Short);
    }
    let version = u32::from_be_bytes(datagram.get(1..5)?.try_into().ok()?);
    let dcid_len = usize::from(*datagram.get(5)?);
    let dcid = ConnectionId::new(datagram.get(6..6 + dcid_len)?)?;
    let at = 6 + dcid_len;
    let scid_len = usize::from(*datagram.get(at)?);
    let scid = ConnectionId::new(datagram.get(at + 1..at + 1 + scid_len)?)?;
    let kind = match (version, (first >> 4) & 0x03) {
        (0, _) => LongType::VersionNegotiation,
        (VERSION_1, 0) => LongType::Initial,
        (VERSION_1, 2) => LongType::Handshake,
        _ => LongType::Other,
    };
    Some(Header::Long { kind, dcid, scid })
}

/// The Source Connection ID of `datagram` if it is a client's opening datagram: a version-1
/// Initial, padded to [`MIN_INITIAL_DATAGRAM`] bytes as clients must.
pub(crate) fn client_initial(datagram: &[u8]) -> Option<ConnectionId> {
    match header(datagram)? {
        Header::Long {
            kind: LongType::Initial,
            scid,
            ..
        } if datagram.len() >= MIN_INITIAL_DATAGRAM => Some(scid),
        _ => None,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A long-header datagram of `len` bytes: first byte, version, DCID, SCID, zero padding.
    pub(crate) fn long(first: u8, version: u32, dcid: &[u8], scid: &[u8], len: usize) -> Vec<u8> {
        let mut d = vec![first];
        d.extend_from_slice(&version.to_be_bytes());
        d.push(dcid.len() as u8);
        d.extend_from_slice(dcid);
        d.push(scid.len() as u8);
        d.extend_from_slice(scid);
        d.resize(len.max(d.len()), 0);
        d
    }

    /// A client Initial from `scid`, 1200 bytes.
    pub(crate) fn initial(scid: &[u8]) -> Vec<u8> {
        long(0xc3, 1, &[9; 8], scid, MIN_INITIAL_DATAGRAM)
    }

    /// A short-header datagram to `dcid`.
    pub(crate) fn short(dcid: &[u8]) -> Vec<u8> {
        let mut d = vec![0x41];
        d.extend_from_slice(dcid);
        d.extend_from_slice(&[0xee; 30]);
        d
    }

    fn cid(b: &[u8]) -> ConnectionId {
        ConnectionId::new(b).unwrap()
    }

    #[test]
    fn long_headers_give_their_type_and_ids() {
        let d = long(0xe0, 1, &[1, 2], &[3, 4, 5], 50);
        assert_eq!(
            header(&d),
            Some(Header::Long {
                kind: LongType::Handshake,
                dcid: cid(&[1, 2]),
                scid: cid(&[3, 4, 5]),
            })
        );
        // The fixed bit does not matter (it may be greased); the type bits do.
        let greased = long(0x80, 1, &[1], &[], 20);
        assert!(matches!(
            header(&greased),
            Some(Header::Long {
                kind: LongType::Initial,
                ..
            })
        ));
        let vn = long(0xc0, 0, &[1], &[2], 20);
        assert!(matches!(
            header(&vn),
            Some(Header::Long {
                kind: LongType::VersionNegotiation,
                ..
            })
        ));
        let v2 = long(0xd0, 0x6b33_43cf, &[1], &[2], 20);
        assert!(matches!(
            header(&v2),
            Some(Header::Long {
                kind: LongType::Other,
                ..
            })
        ));
    }

    #[test]
    fn junk_is_no_header() {
        assert_eq!(header(&[]), None);
        assert_eq!(header(&[0x41]), None, "a 1-byte datagram");
        assert_eq!(header(&[0xc0, 0, 0, 0, 1]), None, "truncated");
        let too_long_cid = long(0xc0, 1, &[7; 21], &[], 100);
        assert_eq!(header(&too_long_cid), None);
        let cut = &long(0xc0, 1, &[7; 8], &[8; 8], 0)[..15];
        assert_eq!(header(cut), None, "the SCID cut short");
    }

    #[test]
    fn only_a_padded_version_1_initial_opens() {
        assert_eq!(client_initial(&initial(&[5; 8])), Some(cid(&[5; 8])));
        let small = long(0xc0, 1, &[9; 8], &[5; 8], 1199);
        assert_eq!(client_initial(&small), None, "not padded to 1200");
        let handshake = long(0xe0, 1, &[9; 8], &[5; 8], 1200);
        assert_eq!(client_initial(&handshake), None);
        assert_eq!(client_initial(&[0xc0; 1200]), None, "version 0xc0c0c0c0");
        assert_eq!(client_initial(&short(&[5; 8])), None);
    }

    #[test]
    fn a_short_header_is_matched_by_the_id_it_starts_with() {
        let id = cid(&[5, 6, 7, 8]);
        assert!(id.addresses_short(&short(&[5, 6, 7, 8])));
        assert!(!id.addresses_short(&short(&[5, 6, 7, 9])));
        assert!(!id.addresses_short(&[0x41, 5, 6]), "too short");
        assert!(
            !cid(&[]).addresses_short(&short(&[5])),
            "an empty ID matches nothing"
        );
    }
}

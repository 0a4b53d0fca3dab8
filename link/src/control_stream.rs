//! Framing on the control stream: one bidirectional QUIC stream per connection, opened by
//! the master right after the handshake.
//!
//! # Format
//!
//! ```text
//! stream   = preface frame*
//! preface  = "teleop/1"                 8 bytes, each way, before any frame
//! frame    = length:u16-le  envelope    1 ≤ length ≤ MAX_ENCODED_LEN (1024)
//! envelope = codec::encode(Envelope)    exactly `length` bytes
//! ```
//!
//! The master writes its preface when it opens the stream (QUIC announces a stream only with
//! its first bytes) and the slave answers with its own once it has accepted the connection, so
//! the master's `connect` returns only after the slave has verified its certificate. The
//! length is little-endian like every integer of the codec.
//!
//! A frame that is empty, longer than [`MAX_ENCODED_LEN`], or whose envelope does not decode
//! and validate is garbage: the reader cannot trust where the next frame starts (or the peer
//! is broken), so the link counts it and closes the connection.
//!
//! [`FrameDecoder`] is sans-IO: it buffers bytes as they arrive in any split and yields whole
//! frames, which also makes reading cancellation-safe (nothing is lost when a read is
//! abandoned mid-frame).

use teleop_wire::codec::{encode_into, MAX_ENCODED_LEN};
use teleop_wire::envelope::Envelope;
use teleop_wire::error::DecodeError;

/// The 8 bytes each side writes first on the control stream.
pub const PREFACE: &[u8; 8] = b"teleop/1";

/// Bytes of the length prefix.
pub const LENGTH_PREFIX_LEN: usize = 2;

/// The largest whole frame: prefix plus the largest envelope.
pub const MAX_FRAME_LEN: usize = LENGTH_PREFIX_LEN + MAX_ENCODED_LEN;

/// Why a control-stream frame was refused. Any of these closes the connection.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The stream did not start with [`PREFACE`].
    #[error("control stream preface is {got:?}, expected {:?}", PREFACE)]
    BadPreface {
        /// The bytes received instead.
        got: Vec<u8>,
    },
    /// A zero length prefix: no envelope is empty.
    #[error("empty control frame")]
    Empty,
    /// A length prefix above [`MAX_ENCODED_LEN`].
    #[error("control frame of {len} bytes exceeds the limit of {max} bytes")]
    Oversize {
        /// The announced length.
        len: usize,
        /// [`MAX_ENCODED_LEN`].
        max: usize,
    },
    /// A frame whose bytes are not a valid envelope.
    #[error("control frame does not decode: {0}")]
    Decode(#[from] DecodeError),
    /// A real-time message on the control stream (it belongs in a datagram).
    #[error("{kind} arrived on the control stream; real-time messages travel as datagrams")]
    WrongChannel {
        /// The message kind.
        kind: &'static str,
    },
    /// The peer finished the stream in the middle of a frame.
    #[error("control stream ended inside a frame ({buffered} bytes buffered)")]
    Truncated {
        /// Bytes of the incomplete frame.
        buffered: usize,
    },
}

/// Appends one frame (length prefix and encoded envelope) to `out`.
///
/// # Panics
///
/// Never for a real envelope (they are under 100 bytes); only if an encoding ever exceeded
/// [`MAX_ENCODED_LEN`], which the codec tests rule out.
pub fn encode_frame(envelope: &Envelope, out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(&[0; LENGTH_PREFIX_LEN]);
    encode_into(envelope, out);
    let len = out.len() - start - LENGTH_PREFIX_LEN;
    assert!(
        (1..=MAX_ENCODED_LEN).contains(&len),
        "an envelope encoded to {len} bytes, outside 1..={MAX_ENCODED_LEN}"
    );
    let len = u16::try_from(len).expect("MAX_ENCODED_LEN fits in u16");
    out[start..start + LENGTH_PREFIX_LEN].copy_from_slice(&len.to_le_bytes());
}

/// Reassembles frames from the bytes of the stream, in whatever pieces they arrive.
#[derive(Debug, Default, Clone)]
pub struct FrameDecoder {
    buf: Vec<u8>,
}

impl FrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        FrameDecoder::default()
    }

    /// Adds bytes read from the stream.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next whole frame's envelope bytes, if one has arrived: `Ok(None)` means "read
    /// more". The length is checked as soon as its prefix is in, so an oversize frame is
    /// refused before its body is buffered.
    pub fn next_frame(&mut self) -> Result<Option<Vec<u8>>, FrameError> {
        if self.buf.len() < LENGTH_PREFIX_LEN {
            return Ok(None);
        }
        let len = usize::from(u16::from_le_bytes([self.buf[0], self.buf[1]]));
        if len == 0 {
            return Err(FrameError::Empty);
        }
        if len > MAX_ENCODED_LEN {
            return Err(FrameError::Oversize {
                len,
                max: MAX_ENCODED_LEN,
            });
        }
        if self.buf.len() < LENGTH_PREFIX_LEN + len {
            return Ok(None);
        }
        let frame = self.buf[LENGTH_PREFIX_LEN..LENGTH_PREFIX_LEN + len].to_vec();
        self.buf.drain(..LENGTH_PREFIX_LEN + len);
        Ok(Some(frame))
    }

    /// Bytes received but not yet returned as a frame.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// The error for a stream that ends now, if it ends inside a frame.
    pub fn finish(&self) -> Result<(), FrameError> {
        match self.buf.len() {
            0 => Ok(()),
            buffered => Err(FrameError::Truncated { buffered }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_wire::codec::decode;
    use teleop_wire::message::{Heartbeat, HeartbeatEcho, Message};

    fn heartbeat(seq: u64) -> Envelope {
        Envelope::new(
            seq,
            seq * 10,
            Message::Heartbeat(Heartbeat {
                t_send_us: 100 + seq,
                echo: Some(HeartbeatEcho {
                    t_echo_us: 1,
                    t_recv_us: 2,
                }),
            }),
        )
    }

    #[test]
    fn frames_survive_any_split_in_order() {
        let mut wire = Vec::new();
        for seq in 0..5 {
            encode_frame(&heartbeat(seq), &mut wire);
        }
        encode_frame(&Envelope::new(5, 50, Message::Reset), &mut wire);
        for piece in [1, 2, 3, 7, wire.len()] {
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            for chunk in wire.chunks(piece) {
                d.push(chunk);
                while let Some(frame) = d.next_frame().unwrap() {
                    got.push(decode(&frame).unwrap());
                }
            }
            assert_eq!(got.len(), 6, "piece size {piece}");
            assert!(got.iter().enumerate().all(|(i, e)| e.seq == i as u64));
            assert_eq!(d.buffered(), 0);
            assert_eq!(d.finish(), Ok(()));
        }
    }

    #[test]
    fn empty_oversize_and_truncated_frames_are_refused() {
        let mut d = FrameDecoder::new();
        d.push(&[0, 0]);
        assert_eq!(d.next_frame(), Err(FrameError::Empty));

        let mut d = FrameDecoder::new();
        d.push(&u16::try_from(MAX_ENCODED_LEN + 1).unwrap().to_le_bytes());
        assert_eq!(
            d.next_frame(),
            Err(FrameError::Oversize {
                len: MAX_ENCODED_LEN + 1,
                max: MAX_ENCODED_LEN
            })
        );

        let mut d = FrameDecoder::new();
        let mut wire = Vec::new();
        encode_frame(&heartbeat(1), &mut wire);
        d.push(&wire[..wire.len() - 1]);
        assert_eq!(d.next_frame(), Ok(None));
        assert_eq!(
            d.finish(),
            Err(FrameError::Truncated {
                buffered: wire.len() - 1
            })
        );
    }

    #[test]
    fn the_length_prefix_is_little_endian() {
        let mut wire = Vec::new();
        encode_frame(&Envelope::new(0, 0, Message::Reset), &mut wire);
        let len = wire.len() - LENGTH_PREFIX_LEN;
        assert_eq!(&wire[..2], &[len as u8, 0]);
    }
}

//! One connection's socket as the server reads and writes it: it holds the connection's
//! [`Slot`] (freed when the socket closes, also after a WebSocket upgrade took it over),
//! notes every byte moved as activity, and fails with `TimedOut` once nothing has moved for
//! the idle timeout — a client that stopped reading a WebSocket or a response, or that
//! never sends, is closed instead of holding its descriptor. Writes are at most
//! [`WRITE_SLICE`] bytes each: a kernel built without preemption (`PREEMPT_NONE`) does not
//! take the CPU from a thread inside a system call, and copying a 1.5 MB history answer
//! through loopback in one call would keep a control loop waiting.

use crate::slots::Slot;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio::time::{Instant, Sleep};

/// The most bytes one write hands the kernel.
pub const WRITE_SLICE: usize = 64 * 1024;

/// A served connection's socket.
#[derive(Debug)]
pub struct ConnIo {
    stream: TcpStream,
    slot: Slot,
    idle: Duration,
    last_progress: Instant,
    deadline: Pin<Box<Sleep>>,
}

impl ConnIo {
    /// `stream` in `slot`, closed after `idle` without a byte moved.
    pub fn new(stream: TcpStream, slot: Slot, idle: Duration) -> Self {
        let now = Instant::now();
        ConnIo {
            stream,
            slot,
            idle,
            last_progress: now,
            deadline: Box::pin(tokio::time::sleep_until(now + idle)),
        }
    }

    /// The connection's slot.
    pub fn slot(&self) -> &Slot {
        &self.slot
    }

    fn progressed(&mut self) {
        self.last_progress = Instant::now();
        self.slot.state().touch();
    }

    /// On a pending read or write: `Err(TimedOut)` once idle too long, else `Pending` with
    /// the deadline's waker registered.
    fn poll_idle(&mut self, cx: &mut Context<'_>) -> Poll<io::Error> {
        loop {
            let due = self.last_progress + self.idle;
            if self.deadline.deadline() != due {
                self.deadline.as_mut().reset(due);
            }
            match self.deadline.as_mut().poll(cx) {
                Poll::Ready(()) if Instant::now() >= self.last_progress + self.idle => {
                    return Poll::Ready(io::Error::new(
                        io::ErrorKind::TimedOut,
                        format!("no byte moved for {:?}: connection closed", self.idle),
                    ));
                }
                // Progress since the timer was set: wait for the new deadline.
                Poll::Ready(()) => continue,
                Poll::Pending => return Poll::Pending,
            }
        }
    }

    /// A read's or write's outcome: progress noted when `moved`, an idle timeout checked
    /// when pending.
    fn after<T>(
        &mut self,
        cx: &mut Context<'_>,
        r: Poll<io::Result<T>>,
        moved: impl FnOnce(&T) -> bool,
    ) -> Poll<io::Result<T>> {
        match r {
            Poll::Ready(Ok(v)) => {
                if moved(&v) {
                    self.progressed();
                }
                Poll::Ready(Ok(v))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            Poll::Pending => self.poll_idle(cx).map(Err),
        }
    }
}

impl AsyncRead for ConnIo {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let r = Pin::new(&mut this.stream).poll_read(cx, buf);
        let after = buf.filled().len();
        this.after(cx, r, |_| after > before)
    }
}

impl AsyncWrite for ConnIo {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let buf = &buf[..buf.len().min(WRITE_SLICE)];
        let r = Pin::new(&mut this.stream).poll_write(cx, buf);
        this.after(cx, r, |&n| n > 0)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        // The leading buffers within WRITE_SLICE (a larger first one goes alone, cut).
        let mut total = 0;
        let take = bufs
            .iter()
            .take_while(|b| {
                total += b.len();
                total <= WRITE_SLICE
            })
            .count();
        let r = if take == 0 {
            let first = bufs
                .first()
                .map_or(&[][..], |b| &b[..b.len().min(WRITE_SLICE)]);
            Pin::new(&mut this.stream).poll_write(cx, first)
        } else {
            Pin::new(&mut this.stream).poll_write_vectored(cx, &bufs[..take])
        };
        this.after(cx, r, |&n| n > 0)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_shutdown(cx)
    }
}

//! Receiving a datagram with the time the kernel took it in.
//!
//! A delay emulator should count a packet's delay from when it reached the host, as tc-netem
//! does (it timestamps at enqueue, in the kernel), not from when the receiver thread got round
//! to it: on a loaded machine that thread may be woken milliseconds late, and the packet would
//! leave late by as much. On Linux the sockets ask for `SO_TIMESTAMPNS`, and `recvmsg` returns
//! each datagram's arrival time (`CLOCK_REALTIME`, ns). Elsewhere, or if the option is refused,
//! the arrival time is the time `recv` returned.
//!
//! The kernel's stamp is on the wall clock, the relay's on the monotonic clock. Rather than
//! map one onto the other (the offset moves when NTP steps the wall clock), we take the
//! packet's *age*, `wall_now − stamp`, and subtract it from `monotonic_now`; an age outside
//! `[0, MAX_AGE]` (the wall clock stepped in between) is ignored.
//!
//! Linux turns early timestamping on asynchronously (a static key flipped from a work queue
//! when the first socket asks): until then, datagrams are stamped when `recvmsg` takes them,
//! an age of about zero, which is the fallback anyway.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

/// Ages beyond this mean the wall clock stepped, not that the packet waited.
const MAX_AGE: Duration = Duration::from_secs(1);

/// One received datagram.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Received {
    /// Payload length (the bytes are in the caller's buffer).
    pub(crate) len: usize,
    /// Sender's address.
    pub(crate) from: SocketAddr,
    /// How long ago the kernel took the datagram in, if it said.
    pub(crate) age: Option<Duration>,
}

/// Ask the kernel to stamp each datagram's arrival time; `false` if it refused (the
/// receiver then uses the time `recv` returned).
pub(crate) fn enable_timestamps(socket: &UdpSocket) -> bool {
    imp::enable_timestamps(socket).is_ok()
}

/// Receive one datagram into `buf` (blocking, subject to the socket's read timeout).
pub(crate) fn recv(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<Received> {
    imp::recv(socket, buf)
}

/// The age of a packet stamped at `stamp` (since the Unix epoch) when the wall clock reads
/// `now`; `None` if the difference is negative or larger than [`MAX_AGE`].
fn age(now: Duration, stamp: Duration) -> Option<Duration> {
    now.checked_sub(stamp).filter(|age| *age <= MAX_AGE)
}

#[cfg(target_os = "linux")]
mod imp {
    use std::io;
    use std::mem::{self, size_of, size_of_val};
    use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr, SocketAddrV4, SocketAddrV6, UdpSocket};
    use std::os::fd::AsRawFd;
    use std::ptr;
    use std::time::{Duration, SystemTime, UNIX_EPOCH};

    use super::{age, Received};

    pub(super) fn enable_timestamps(socket: &UdpSocket) -> io::Result<()> {
        let on: libc::c_int = 1;
        // SAFETY: a valid fd, and an option value of the size passed.
        let rc = unsafe {
            libc::setsockopt(
                socket.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_TIMESTAMPNS,
                ptr::from_ref(&on).cast(),
                size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(io::Error::last_os_error())
        }
    }

    pub(super) fn recv(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<Received> {
        // SAFETY (all blocks below): the structures are plain data, zero-initialised where C
        // expects it; every pointer in `msg` points into a live local or into `buf`, with the
        // length given beside it; the kernel writes at most those lengths; the cmsg walk uses
        // libc's CMSG_* over the control length the kernel reported.
        let mut addr: libc::sockaddr_storage = unsafe { mem::zeroed() };
        let mut iov = libc::iovec {
            iov_base: buf.as_mut_ptr().cast(),
            iov_len: buf.len(),
        };
        // Room for one SCM_TIMESTAMPNS (a timespec) and then some, aligned for cmsghdr.
        let mut control = [0u64; 8];
        let mut msg: libc::msghdr = unsafe { mem::zeroed() };
        msg.msg_name = ptr::from_mut(&mut addr).cast();
        msg.msg_namelen = size_of::<libc::sockaddr_storage>() as libc::socklen_t;
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control.as_mut_ptr().cast();
        msg.msg_controllen = size_of_val(&control) as _;

        let n = unsafe { libc::recvmsg(socket.as_raw_fd(), &mut msg, 0) };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        let wall_now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();

        let mut stamp = None;
        let mut cmsg = unsafe { libc::CMSG_FIRSTHDR(&msg) };
        while !cmsg.is_null() {
            let header = unsafe { &*cmsg };
            if header.cmsg_level == libc::SOL_SOCKET && header.cmsg_type == libc::SCM_TIMESTAMPNS {
                let ts: libc::timespec =
                    unsafe { ptr::read_unaligned(libc::CMSG_DATA(cmsg).cast()) };
                if let (Ok(secs), Ok(nanos)) = (u64::try_from(ts.tv_sec), u32::try_from(ts.tv_nsec))
                {
                    if nanos < 1_000_000_000 {
                        stamp = Some(Duration::new(secs, nanos));
                    }
                }
            }
            cmsg = unsafe { libc::CMSG_NXTHDR(&msg, cmsg) };
        }

        let from = socket_addr(&addr).ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidData, "datagram from a non-IP address")
        })?;
        Ok(Received {
            len: n as usize,
            from,
            age: stamp.and_then(|stamp| age(wall_now, stamp)),
        })
    }

    /// The `SocketAddr` in a `sockaddr_storage` filled by the kernel.
    fn socket_addr(addr: &libc::sockaddr_storage) -> Option<SocketAddr> {
        match libc::c_int::from(addr.ss_family) {
            libc::AF_INET => {
                // SAFETY: the family says the storage holds a sockaddr_in, which it is large
                // and aligned enough for.
                let a = unsafe { &*ptr::from_ref(addr).cast::<libc::sockaddr_in>() };
                let ip = Ipv4Addr::from(u32::from_be(a.sin_addr.s_addr));
                Some(SocketAddrV4::new(ip, u16::from_be(a.sin_port)).into())
            }
            libc::AF_INET6 => {
                // SAFETY: as above, for sockaddr_in6.
                let a = unsafe { &*ptr::from_ref(addr).cast::<libc::sockaddr_in6>() };
                let ip = Ipv6Addr::from(a.sin6_addr.s6_addr);
                Some(
                    SocketAddrV6::new(
                        ip,
                        u16::from_be(a.sin6_port),
                        a.sin6_flowinfo,
                        a.sin6_scope_id,
                    )
                    .into(),
                )
            }
            _ => None,
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    use std::io;
    use std::net::UdpSocket;

    use super::Received;

    pub(super) fn enable_timestamps(_socket: &UdpSocket) -> io::Result<()> {
        Err(io::Error::from(io::ErrorKind::Unsupported))
    }

    pub(super) fn recv(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<Received> {
        let (len, from) = socket.recv_from(buf)?;
        Ok(Received {
            len,
            from,
            age: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn age_ignores_clock_steps() {
        let s = Duration::from_secs;
        assert_eq!(age(s(100), s(100)), Some(Duration::ZERO));
        assert_eq!(
            age(s(100), s(100) - Duration::from_micros(70)),
            Some(Duration::from_micros(70))
        );
        assert_eq!(age(s(100), s(101)), None, "stamp in the future");
        assert_eq!(age(s(100), s(98)), None, "older than MAX_AGE");
    }

    #[test]
    fn receives_payload_sender_and_a_plausible_age() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let stamped = enable_timestamps(&rx);
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut buf = [0u8; 64];
        // The kernel may take a moment to start stamping (see the module docs): retry.
        let mut real_stamp = false;
        for _ in 0..100 {
            tx.send_to(b"stamp me", rx.local_addr().unwrap()).unwrap();
            std::thread::sleep(Duration::from_millis(5));
            let got = recv(&rx, &mut buf).unwrap();
            assert_eq!(&buf[..got.len], b"stamp me");
            assert_eq!(got.from, tx.local_addr().unwrap());
            if let Some(age) = got.age {
                assert!(age < MAX_AGE, "age {age:?}");
                if age >= Duration::from_millis(4) {
                    real_stamp = true;
                    break;
                }
            }
        }
        if cfg!(target_os = "linux") {
            assert!(stamped);
            assert!(real_stamp, "no datagram carried its arrival time");
        }
    }

    #[test]
    fn ipv6_sender_address_is_decoded() {
        let Ok(rx) = UdpSocket::bind("[::1]:0") else {
            return; // no IPv6 loopback here
        };
        rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        enable_timestamps(&rx);
        let tx = UdpSocket::bind("[::1]:0").unwrap();
        tx.send_to(b"v6", rx.local_addr().unwrap()).unwrap();
        let mut buf = [0u8; 8];
        let got = recv(&rx, &mut buf).unwrap();
        assert_eq!(got.from, tx.local_addr().unwrap());
    }
}

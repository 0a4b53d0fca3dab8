//! The relay's two directions, [`Direction::Down`] (client → server) and [`Direction::Up`].

/// One direction of the relay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Direction {
    /// Client → server: in at the listen socket, out at the forward socket.
    Down,
    /// Server → client: in at the forward socket, out at the listen socket.
    Up,
}

impl Direction {
    /// 0 for down, 1 for up.
    pub(crate) fn index(self) -> usize {
        match self {
            Direction::Down => 0,
            Direction::Up => 1,
        }
    }

    /// The name of the direction's receiver thread.
    pub(crate) fn receiver_name(self) -> &'static str {
        match self {
            Direction::Down => "netem-rx-listen",
            Direction::Up => "netem-rx-forward",
        }
    }
}

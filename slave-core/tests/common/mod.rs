//! Shared setup of the slave core's tests: a rig that drives a [`SlaveCore`] with encoded
//! envelopes, as the lab and the live binary drive it, with the robot following its target.
#![allow(dead_code)] // each test binary uses its own subset

use teleop_slave_core::{SlaveConfig, SlaveCore, SlaveEvent, SlaveSample};
use teleop_wire::{
    decode, encode, Hello, Message, PositionCommand, Role, SeqCounter, SessionCore, SessionId,
    PROTOCOL_VERSION, TOOL_AXIS,
};

/// The session the rig's core starts in.
pub const SESSION: SessionId = SessionId(7);

/// A default core (session [`SESSION`]), the master's sequence counter, and the robot.
pub struct Rig {
    /// The core under test.
    pub core: SlaveCore,
    /// Numbers what the rig sends as the master.
    pub seq: SeqCounter,
    /// Where the robot is: at its last target.
    pub x_mm: f64,
    /// The force the sensor measures at the next sample, N.
    pub force_n: f64,
}

impl Rig {
    /// A fresh default core; the robot at 0 mm, no force.
    pub fn new() -> Self {
        Rig {
            core: SlaveCore::new(SlaveConfig::default(), SESSION).unwrap(),
            seq: SeqCounter::default(),
            x_mm: 0.0,
            force_n: 0.0,
        }
    }

    /// A position command to `x` as a datagram; returns its sequence number.
    pub fn command(&mut self, now_us: u64, x: f64) -> u64 {
        self.command_rendering(now_us, x, None)
    }

    /// A position command to `x` that says the master renders the model `model_version`.
    pub fn command_rendering(&mut self, now_us: u64, x: f64, model_version: Option<u64>) -> u64 {
        let mut pos = [0.0; 3];
        pos[TOOL_AXIS] = x;
        let env = self.seq.wrap(
            now_us,
            Message::PositionCommand(PositionCommand {
                x_mm: pos,
                xdot_mm_s: [0.0; 3],
                model_version,
            }),
        );
        self.core.handle_datagram(now_us, &encode(&env));
        env.seq
    }

    /// `body` on the control stream.
    pub fn stream(&mut self, now_us: u64, body: Message) {
        let env = self.seq.wrap(now_us, body);
        self.core.handle_stream(now_us, &encode(&env));
    }

    /// One sample with the robot exactly at its last target and `force_n` measured; returns
    /// the new target (where the robot then is). What the core sent stays queued.
    pub fn sample(&mut self, now_us: u64) -> f64 {
        self.core.handle_sample(
            now_us,
            SlaveSample {
                x_mm: self.x_mm,
                xdot_mm_s: 0.0,
                force_n: self.force_n,
            },
        );
        let t = self
            .core
            .poll_actuation()
            .expect("one actuation per sample")
            .x_target_mm;
        assert!(t.is_finite());
        self.x_mm = t;
        t
    }

    /// [`Rig::sample`], then drops what the core sent.
    pub fn step(&mut self, now_us: u64) -> f64 {
        let t = self.sample(now_us);
        while self.core.poll_transmit().is_some() {}
        t
    }

    /// `samples` 5 ms periods from `from_us`, each a command to `x_mm` and a sample at the
    /// same µs; returns the last target.
    pub fn track(&mut self, from_us: u64, samples: u64, x_mm: f64) -> f64 {
        let mut last = self.x_mm;
        for i in 0..samples {
            let t = from_us + i * 5000;
            self.command(t, x_mm);
            last = self.sample(t);
        }
        last
    }

    /// The messages the core queued, decoded.
    pub fn sent(&mut self) -> Vec<Message> {
        std::iter::from_fn(|| self.core.poll_transmit())
            .map(|t| decode(&t.bytes).unwrap().body)
            .collect()
    }

    /// The events the core queued.
    pub fn events(&mut self) -> Vec<SlaveEvent> {
        std::iter::from_fn(|| self.core.poll_event()).collect()
    }
}

/// The master's Hello for [`SESSION`].
pub fn master_hello() -> Message {
    Message::Hello(Hello {
        protocol_version: PROTOCOL_VERSION,
        session_id: SESSION,
        role: Role::Master,
    })
}

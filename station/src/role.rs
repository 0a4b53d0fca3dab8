//! What differs between the two stations, as the one runtime sees it: a [`Role`] (the
//! master or the slave) names its file, flags, commands, recording, API and network, and
//! its [`RoleLoop`] is its half of the control loop — the core and the devices.
//!
//! Everything else is written once: the command line (`cli`), the file's shared sections
//! (`config_file`), the loop's skeleton (`control_loop`), the recording (`recording`), the
//! start-up and shut-down (`run`). The implementations are `master::Master` and `slave::Slave`.

use crate::api::{ApiCommands, ApiFeed};
use crate::config_file::StationFile;
use crate::tap::Tap;
use crate::{Exchange, PeriodSummary, Ring, SessionEnd, Shutdown, Tick};
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use teleop_link::TlsIdentity;
use teleop_record::Sample;
use teleop_wire::{SessionCore, SessionId};

/// A role's own flags.
pub trait RoleFlags: clap::Args + std::fmt::Debug {
    /// The file they override.
    type File: StationFile;
    /// The program's `--help`.
    const HELP: Help;
    /// Applies them, and `--seed` (whose key is the role's), to `file`.
    fn apply(&self, seed: Option<u64>, file: &mut Self::File);
}

/// The `--help` texts of a role's program.
#[derive(Debug, Clone, Copy)]
pub struct Help {
    /// The first line.
    pub about: &'static str,
    /// The rest of the description, after the first line.
    pub long_about: &'static str,
    /// The examples after the flags.
    pub examples: &'static str,
    /// The help of the shared flags whose text names the role's keys, by id: `mode`,
    /// `seed`, `device`.
    pub flags: &'static [(&'static str, &'static str)],
}

/// A role's facts, as data: which station and its loop's name.
#[derive(Debug, Clone, Copy)]
pub struct RoleSpec {
    /// Which station: the certificate it presents, its name and program.
    pub wire: teleop_wire::Role,
    /// The loop, for log lines (`haptic loop`, `control loop`); its thread is named the same
    /// with a dash.
    pub loop_name: &'static str,
}

impl RoleSpec {
    /// The facts of station `wire`, whose loop is called `loop_name`.
    pub const fn new(wire: teleop_wire::Role, loop_name: &'static str) -> Self {
        RoleSpec { wire, loop_name }
    }

    /// `master` or `slave`: log lines, thread names.
    pub const fn name(&self) -> &'static str {
        self.wire.as_str()
    }

    /// The program, `master-station` or `slave-station`.
    pub const fn program(&self) -> &'static str {
        match self.wire {
            teleop_wire::Role::Master => "master-station",
            teleop_wire::Role::Slave => "slave-station",
        }
    }

    /// Which station the HTTP API's status is of.
    pub const fn api_role(&self) -> teleop_api::status::Role {
        match self.wire {
            teleop_wire::Role::Master => teleop_api::status::Role::Master,
            teleop_wire::Role::Slave => teleop_api::status::Role::Slave,
        }
    }

    /// The loop thread's name (`haptic-loop`, `control-loop`).
    pub fn loop_thread(&self) -> String {
        self.loop_name.replace(' ', "-")
    }
}

/// The master station: the surgeon's side (its role is in `crate::master`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Master;

/// The slave station: the robot's side (its role is in `crate::slave`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Slave;

/// One station role: the master or the slave. What else differs hangs off its flags (the
/// file they override: [`StationFile`], with its default text and recorded seed) and off its
/// loop half ([`RoleLoop`]: the core, the recorded sample, the API side and its commands).
pub trait Role: Sized + 'static {
    /// The role's names and certificate.
    const SPEC: RoleSpec;

    /// The role's own flags, and through them ([`RoleFlags::File`]) the whole TOML file.
    type Flags: RoleFlags;
    /// The role's half of the loop.
    type Loop: RoleLoop<Self>;
    /// What the network side is given to run (a target to connect to, a bound listener).
    type Network: Send + 'static;

    /// Starts what else queues commands (the master's stdin console).
    fn start_console(commands: &Arc<Ring<CommandOf<Self>>>);

    /// Prepares the network side in the station's runtime (the slave binds and says where).
    fn open_network(
        settings: &FileOf<Self>,
        identity: TlsIdentity,
        runtime: &tokio::runtime::Runtime,
    ) -> anyhow::Result<Self::Network>;

    /// Runs the network side until the stop flag; an error ends the station.
    fn serve(
        network: Self::Network,
        exchange: Arc<Exchange>,
        shutdown: Shutdown,
    ) -> impl Future<Output = anyhow::Result<()>> + Send + 'static;
}

/// A role's loop command ([`RoleApi::Command`]).
pub type CommandOf<R> = <ApiOf<R> as RoleApi>::Command;
/// A role's recorded tick ([`SansIoCore::Sample`]).
pub type SampleOf<R> = <<<R as Role>::Loop as RoleLoop<R>>::Core as SansIoCore>::Sample;
/// A role's loop side of the HTTP API ([`RoleLoop::Api`]).
pub type ApiOf<R> = <<R as Role>::Loop as RoleLoop<R>>::Api;
/// A role's own flags ([`Role::Flags`]).
pub type FlagsOf<R> = <R as Role>::Flags;
/// A role's whole TOML file ([`RoleFlags::File`]).
pub type FileOf<R> = <<R as Role>::Flags as RoleFlags>::File;

/// What one tick's publishing needs from the loop's skeleton.
pub struct Publish<'a, R: Role> {
    /// The tick.
    pub tick: &'a Tick,
    /// Whether the session's link is up.
    pub link_up: bool,
    /// Whether the control stream spoke this tick.
    pub heard_stream: bool,
    /// The exchange (its counters).
    pub exchange: &'a Exchange,
    /// The recording.
    pub tap: &'a mut Tap<SampleOf<R>>,
    /// The HTTP API's side (absent with `--http off`).
    pub api: Option<&'a mut ApiOf<R>>,
}

/// What a role's loop half is built from.
pub struct LoopStart<'a, R: Role> {
    /// The station's configuration.
    pub settings: &'a FileOf<R>,
    /// Station time when the loop starts, µs.
    pub start_us: u64,
    /// The loop period, µs.
    pub period_us: u64,
}

/// A role's half of the loop: the core, the devices and what the role logs and publishes.
/// The skeleton (`control_loop`) hands the received messages and the session events to the
/// core and the API itself; it calls, per tick: the session events and the commands in order, then
/// [`RoleLoop::step`], the core's transmits, [`RoleLoop::after_transmit`],
/// [`RoleLoop::publish`], and now and then [`RoleLoop::log_status`].
pub trait RoleLoop<R: Role>: Sized {
    /// The sans-IO core.
    type Core: SansIoCore;
    /// The loop's side of the HTTP API (and the commands it queues).
    type Api: RoleApi<File = FileOf<R>> + Send + 'static;

    /// Builds the core and the devices; logs that the loop runs.
    fn new(start: LoopStart<'_, R>) -> anyhow::Result<Self>;

    /// The station's core: one for its whole life, across sessions.
    fn core(&mut self) -> &mut Self::Core;

    /// The id of session `session` (the master draws one; the slave takes what it is given).
    fn session_id(&self, session: u64) -> SessionId;

    /// Session `session` is up with `peer`, and the core and the HTTP API's side know it
    /// (the core's `handle_connected` keeps what must outlive a session): the role's own
    /// bookkeeping and log lines.
    fn session_up(&mut self, now_us: u64, session: u64, peer: SocketAddr);

    /// The current session's link ended, and the core knows it (`handle_disconnected`): the
    /// role's log lines.
    fn session_down(&mut self, session: u64, end: &SessionEnd);

    /// A command from the console or the HTTP API.
    fn handle_command(&mut self, now_us: u64, command: CommandOf<R>);

    /// The devices and the core for this tick.
    fn step(&mut self, now_us: u64, tick: &Tick);

    /// What follows the transmits (the slave's actuation).
    fn after_transmit(&mut self) {}

    /// The station is stopping: called on every tick from the stop flag on (then
    /// [`RoleLoop::after_transmit`]), until it returns true or the skeleton's bound
    /// ([`STOP_BOUND_US`](crate::control_loop::STOP_BOUND_US)) passes. The role stops its core
    /// (`handle_shutdown`) and leaves its devices safe: the master ramps the force to 0 and
    /// ends with a zero, the slave sends the robot a hold.
    fn stopping(&mut self, now_us: u64, tick: &Tick) -> bool;

    /// Records, publishes to the API and logs changes.
    fn publish(&mut self, now_us: u64, p: Publish<'_, R>);

    /// The status line.
    fn log_status(&self, now_us: u64, session: u64, link_up: bool, period: &PeriodSummary);

    /// The loop's last line, after [`RoleLoop::stopping`].
    fn stopped(&mut self, overruns: u64);
}

/// The calls both sans-IO cores take alike: encoded envelopes in, transmits out (what
/// passes straight to the session, and the receiving path: [`SessionCore`]).
pub trait SansIoCore: SessionCore<Event: std::fmt::Debug> {
    /// One loop tick of a station around this core, as recorded.
    type Sample: Sample;
    /// Session `session` is up (the core keeps what must outlive a session).
    fn handle_connected(&mut self, now_us: u64, session: SessionId);
    /// The current session's link ended.
    fn handle_disconnected(&mut self, now_us: u64);
    /// When the core next wants [`SansIoCore::handle_timeout`], µs (None: nothing pending).
    fn poll_timeout(&self) -> Option<u64>;
    /// Time alone has passed: heartbeats, the watchdog, the fade, staleness.
    fn handle_timeout(&mut self, now_us: u64);
    /// Logs (at debug level) and forgets what happened inside the core since the last call.
    fn log_events(&mut self) {
        while let Some(event) = self.poll_event() {
            tracing::debug!(?event, "core event");
        }
    }
}

macro_rules! sans_io_core {
    ($($core:ty => $sample:ty),*) => {$(
        impl SansIoCore for $core {
            type Sample = $sample;
            fn handle_connected(&mut self, now_us: u64, session: SessionId) {
                <$core>::handle_connected(self, now_us, session)
            }
            fn handle_disconnected(&mut self, now_us: u64) {
                <$core>::handle_disconnected(self, now_us)
            }
            fn poll_timeout(&self) -> Option<u64> {
                <$core>::poll_timeout(self)
            }
            fn handle_timeout(&mut self, now_us: u64) {
                <$core>::handle_timeout(self, now_us)
            }
        }
    )*};
}
sans_io_core!(
    teleop_master_core::core::MasterCore => teleop_record::MasterSample,
    teleop_slave_core::core::SlaveCore => teleop_record::SlaveSample
);

/// The loop's side of a role's HTTP API.
pub trait RoleApi: Sized {
    /// The whole file.
    type File;
    /// A command for the loop (from the HTTP API, and the master's console).
    type Command: ApiCommands;
    /// The loop's API side of this configuration around its `feed`.
    fn new(feed: ApiFeed, settings: &Self::File) -> Self;
    /// Session `session` (id `id`) begins, with a fresh core.
    fn new_session(&mut self, session: u64, id: SessionId);
    /// An envelope received on the current session; `stream` when it came on the control
    /// stream.
    fn received(&mut self, now_us: u64, bytes: &[u8], stream: bool);
}

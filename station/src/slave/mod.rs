//! The slave station ([`Slave`]): what differs from the master, around the sans-IO
//! [`SlaveCore`](teleop_slave_core::core::SlaveCore). The runtime itself (command line,
//! file, loop skeleton, start-up) is shared: [`crate::role`].
//!
//! | file | job |
//! |---|---|
//! | [`cli`] | `--listen`, `--env`; the `--help` texts |
//! | [`config_file`] | `[network]`, `[devices]`, `[environment]`; [`SlaveFile`] |
//! | [`devices`] | the simulated robot, force sensor and tissue (10 kHz physics per tick), or the external controller |
//! | [`bridge`] | `[devices] kind = "udp"`: an external robot controller over the UDP bridge |
//! | [`core_loop`] | the 200 Hz control and estimation loop's half that owns the core |
//! | [`network`] | accept one master at a time, serve its link (tokio) |
//! | [`api`] | the HTTP API: e-stop commands into the loop's ring, the loop's 100 Hz status |

pub mod api;
pub mod bridge;
pub mod cli;
pub mod config_file;
pub mod core_loop;
pub mod devices;
pub mod network;

use crate::role::{Role, RoleSpec};
use crate::{Exchange, Ring, Shutdown};
use config_file::SlaveFile;
use std::io::Write;
use std::sync::Arc;
use teleop_link::{Link, Listener, TlsIdentity};

pub use crate::role::Slave;

impl Role for Slave {
    const SPEC: RoleSpec = RoleSpec::new(teleop_wire::Role::Slave, "control loop");

    type Flags = cli::SlaveFlags;
    type Loop = core_loop::SlaveLoop;
    type Network = Listener;

    /// The slave has no console: its commands come over HTTP only.
    fn start_console(_commands: &Arc<Ring<api::Command>>) {}

    /// Binds, and says where on stdout: the one line there, which scripts and tests read
    /// the port from.
    fn open_network(
        settings: &SlaveFile,
        identity: TlsIdentity,
        runtime: &tokio::runtime::Runtime,
    ) -> anyhow::Result<Listener> {
        let listener =
            runtime.block_on(async { Link::listen(settings.network.listen, &identity) })?;
        let bound = listener.local_addr()?;
        let mut out = std::io::stdout().lock();
        writeln!(out, "listening on {bound}")?;
        out.flush()?;
        Ok(listener)
    }

    /// Serves masters until the stop flag (an endpoint that closes early leaves the
    /// station running until then, its loop holding the tool).
    async fn serve(
        listener: Listener,
        exchange: Arc<Exchange>,
        shutdown: Shutdown,
    ) -> anyhow::Result<()> {
        network::run(listener, exchange, shutdown.clone()).await;
        shutdown.wait().await;
        Ok(())
    }
}

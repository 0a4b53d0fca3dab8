//! The master station ([`Master`]): what differs from the slave, around the sans-IO
//! [`MasterCore`](teleop_master_core::core::MasterCore). The runtime itself (command line,
//! file, loop skeleton, start-up) is shared: [`crate::role`].
//!
//! | file | job |
//! |---|---|
//! | [`cli`] | `--connect`, `--operator`; the `--help` texts |
//! | [`config_file`] | `[network]`, `[devices]`, `[operator]`; [`MasterFile`] |
//! | [`devices`] | the simulated surgeon and Phantom Omni, or the external device |
//! | [`bridge`] | `[devices] kind = "udp"`: an external haptic device over the UDP bridge |
//! | [`core_loop`] | the 1 kHz haptic loop's half that owns the core |
//! | [`network`] | connect, serve the link, reconnect (tokio) |
//! | [`console`] | `mode NAME`, `estop`, `reset` on stdin |
//! | [`api`] | the HTTP API: commands into the console's ring, the loop's 100 Hz status |

pub mod api;
pub mod bridge;
pub mod cli;
pub mod config_file;
pub mod console;
pub mod core_loop;
pub mod devices;
pub mod network;

use crate::role::{Role, RoleSpec};
use crate::{Exchange, Ring, Shutdown};
use config_file::MasterFile;
use std::future::Future;
use std::sync::Arc;
use teleop_link::{Connector, LinkConfig, TlsIdentity};

pub use crate::role::Master;

impl Role for Master {
    const SPEC: RoleSpec = RoleSpec::new(teleop_wire::Role::Master, "haptic loop");

    type Flags = cli::MasterFlags;
    type Loop = core_loop::MasterLoop;
    type Network = network::Target;

    fn start_console(commands: &Arc<Ring<console::Command>>) {
        console::spawn(Arc::clone(commands));
    }

    fn open_network(
        settings: &MasterFile,
        identity: TlsIdentity,
        _runtime: &tokio::runtime::Runtime,
    ) -> anyhow::Result<network::Target> {
        // Everything that can be checked before connecting, checked: an error here ends the
        // station at start-up (network.rs).
        let connector = Connector::new(
            settings.connect_addr()?,
            &identity,
            &settings.network.server_name,
            &LinkConfig::default(),
        )?;
        Ok(network::Target {
            connector,
            seed: settings.operator.seed,
        })
    }

    fn serve(
        network: network::Target,
        exchange: Arc<Exchange>,
        shutdown: Shutdown,
    ) -> impl Future<Output = anyhow::Result<()>> + Send + 'static {
        network::run(network, exchange, shutdown)
    }
}

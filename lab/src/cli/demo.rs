//! The arguments of `teleop-lab demo`.

use super::{parse_ms, ImpairmentBesidesDelay, ModeArg, OperatorArg};
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// Help text after the options.
pub const DEMO_AFTER_HELP: &str = "\
What it starts (every child a real process on 127.0.0.1, QUIC with mutual TLS):
  slave-station   --listen 127.0.0.1:0 (any free port), the simulated robot and tissue
  netem           --listen 127.0.0.1:0 --forward SLAVE: each direction's impairment as its
                  --down-* and --up-* options (--delay-ms and the relay's own options
                  given to the demo, merged as the relay merges them), seeded
  master-station  --connect NETEM: the simulated surgeon palpating through the relay

Each child also serves its HTTP API on a free loopback port (--http 127.0.0.1:0; with
--ports P the master's on P, the slave's on P+1, the relay's on P+2) with one
fresh token (32 hex characters from /dev/urandom) in DIR/api-token (mode 0600), given to all
three with --api-token-file. The demo prints the dashboard URL — the master's page with both
other APIs in the query string and the token in the fragment:
  open http://127.0.0.1:M/?slave=http://127.0.0.1:S&netem=http://127.0.0.1:N#token=… in a browser

Certificates: made with keygen into DIR/certs unless --certs names a folder holding ca.pem,
master.pem, master.key, slave.pem and slave.key.

Seeds: --seed S gives the master's operator and the slave's force sensor the seeds that
`teleop-lab run --seed S` gives them (the lab's derivations), so the simulated surgeon makes
the same strokes as in the lab; a derived seed above 2^63 - 1 (which the stations' TOML
cannot hold) is passed with its top bit cleared, and the demo says so.

Files in DIR (default: ./runs/demo-YYYYmmdd-HHMMSS, UTC):
  slave.log, netem.log, master.log   each child's stdout and stderr, written as it runs
                                     (`tail -f DIR/master.log` to watch the status lines)
  endpoints.json                     addresses, ports, PIDs, log and recording paths, and
                                     master_http, slave_http, netem_http, dashboard, token;
                                     written once all three are up
  prometheus.yml                     a Prometheus scrape configuration for these ports
                                     (docs/API.md#prometheus-and-grafana)
  api-token                          the API token (mode 0600)
  slave.mcap, master.mcap            the stations' recordings, when they support --record
  summary.json                       at the end: prediction RMSE (over the operator's
                                     palpation phase, recovered from the recordings), max
                                     force, uplink rate, the settings, where they came from

Readiness: the slave has printed `listening on ADDR`, the relay has logged `netem relay
started`, the master has logged `connected to the slave`. Every few seconds a progress line
shows the elapsed time and the master's last status. Lines typed on the demo's stdin go to the
master's console: `mode NAME`, `estop`, `reset`.

Stopping: after --duration-s, on Ctrl-C (SIGINT) or SIGTERM, or when a child exits (then
the demo exits 1): each child gets SIGINT (master first, then the relay and the slave) and
5 s to exit, then SIGKILL. The summary is written either way. A second Ctrl-C exits at once
without a summary; on Linux the children get SIGTERM whenever the demo dies.

Logs: the children run with RUST_LOG=info (the demo reads their info lines); set
TELEOP_DEMO_LOG to give them another filter, e.g. TELEOP_DEMO_LOG=info,teleop_wire=debug.

Network: --delay-ms (default 300) and the relay's options — --jitter-ms, --jitter-dist,
--correlation, --loss (0.01 or 1%), --gemodel, --reorder, --duplicate, --rate-kbit,
--queue-limit — apply to each direction; each has a --down-* (master → slave) and an --up-*
(slave → master) form that overrides it for one direction (`netem --help` explains them).
They are checked by the relay's own code, so a value netem refuses is refused here.

Binaries: slave-station, master-station and netem are taken from the folder of teleop-lab
itself (target/release/ after `cargo build --release --workspace`). Run from a workspace
build, the demo first brings them up to date with cargo (a no-op when they are). An
installed teleop-lab, or --no-build, never runs cargo: each program comes from beside
teleop-lab, else from PATH.

Examples:
  # The quick start: 300 ms each way, hc, until Ctrl-C.
  cargo run --release -p teleop-lab -- demo

  # One minute at 800 ms with jitter and loss, the foam swapped for tissue.
  teleop-lab demo --mode auto --delay-ms 800 --jitter-ms 20 --loss 0.05 \\
      --env foam-to-tissue --duration-s 60 --out runs/auto-800

  # Direct force feedback at 200 ms, the open-loop sine operator, own certificates.
  teleop-lab demo --mode direct --delay-ms 200 --operator sine --certs certs

  # Asymmetric: 20 ms down, 150 ms up with bursty loss, a 2 Mbit/s uplink; fixed HTTP ports
  # (dashboard on http://127.0.0.1:8400/) and the installed binaries.
  teleop-lab demo --down-delay-ms 20 --up-delay-ms 150 --up-gemodel 1%,25% \
      --up-rate-kbit 2000 --ports 8400 --no-build

Bad arguments exit with status 2 and name the value and what was expected.";

/// `teleop-lab demo`.
#[derive(Debug, Clone, Args)]
pub struct DemoArgs {
    /// Feedback mode of both stations. The design's default is auto (Hunt-Crossley with a
    /// wave-variable fallback), which is not yet passive; the stations' default, hc, is used.
    #[arg(long, value_enum, default_value_t = ModeArg::Hc)]
    pub mode: ModeArg,
    /// One-way delay of the relay in each direction, ms (the round trip is twice this);
    /// --down-delay-ms and --up-delay-ms override it for one direction.
    #[arg(long, value_name = "MS", default_value_t = 300.0, value_parser = parse_ms)]
    pub delay_ms: f64,
    /// The relay's other impairment options, as `netem` takes them (`--jitter-ms`,
    /// `--loss 1%`, `--gemodel`, `--reorder`, `--rate-kbit`, …, each with its `--down-*` and
    /// `--up-*` form), checked by the relay's own parsers and passed on to it.
    #[command(flatten)]
    pub netem: ImpairmentBesidesDelay,
    /// Run this many seconds once all three are up, then stop. Default: until Ctrl-C.
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Seed of the slave's sensor noise, the master's operator and the relay's draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The simulated tissue: a preset (foam, tissue, foam-to-tissue) or an environment
    /// FILE.toml.
    #[arg(long, value_name = "NAME|FILE.toml", default_value = "foam")]
    pub env: String,
    /// The simulated operator: a closed-loop palpating hand, or the open-loop eq. 4.11 sine.
    #[arg(long, value_enum, default_value_t = OperatorArg::Palpation)]
    pub operator: OperatorArg,
    /// Certificate folder (as `teleop-lab keygen --out DIR` writes it). Default: a fresh set
    /// in DIR/certs.
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Output folder (created). Default: ./runs/demo-YYYYmmdd-HHMMSS (UTC).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Fixed HTTP ports: the master's API and dashboard on PORT, the slave's on PORT+1, the
    /// relay's on PORT+2 (all on 127.0.0.1). Default: free ports, new each run.
    #[arg(long, value_name = "PORT", value_parser = clap::value_parser!(u16).range(1..=65533))]
    pub ports: Option<u16>,
    /// Never run cargo: use the slave-station, master-station and netem found beside
    /// teleop-lab or on PATH as they are (see Binaries below).
    #[arg(long)]
    pub no_build: bool,
}

impl DemoArgs {
    /// The mode's name as the stations spell it.
    pub fn mode_name(&self) -> String {
        value_name(self.mode)
    }

    /// The relay's jitter σ in each direction, ms ([`super::general_jitter_ms`]).
    pub fn jitter_ms(&self) -> f64 {
        super::general_jitter_ms(&self.netem)
    }

    /// The relay's independent loss in each direction ([`super::general_loss`]).
    pub fn loss(&self) -> f64 {
        super::general_loss(&self.netem)
    }

    /// The operator's name as master-station spells it.
    pub fn operator_name(&self) -> String {
        value_name(self.operator)
    }
}

fn value_name(v: impl ValueEnum) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_owned())
        .unwrap_or_default()
}

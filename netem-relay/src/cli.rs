//! The `netem` binary's command line: tc-netem-like options, per direction.
//!
//! Every impairment option exists three times: `--delay-ms` (both directions, one-way each),
//! `--down-delay-ms` (client → server only) and `--up-delay-ms` (server → client only); a
//! direction's own option overrides the general one. The options are generated from one
//! table ([`Impairment`] implements clap's [`Args`] by hand), so the three sets cannot drift
//! apart. Every value is range-checked while parsing, so a bad one is reported by clap with
//! the option's name and exit status 2.

use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

use clap::builder::EnumValueParser;
use clap::error::ErrorKind;
use clap::{Arg, ArgMatches, Args, Command, CommandFactory, FromArgMatches, Parser};
use teleop_api::HttpListen;

use teleop_netem::{GilbertElliott, JitterDistribution, LinkConfig, Loss, PathConfig};

use crate::client::{ClientPolicy, CLIENT_EXPECTED};
pub use crate::impairment::JitterDist;
use crate::impairment::PathImpairmentPatch;
use crate::options::{
    check_correlation, check_gemodel, check_ms, check_probability, check_queue_limit, check_rate,
};
use crate::relay::RelayConfig;

mod to_args;
pub use to_args::path_config_args;

const ABOUT: &str = "UDP relay that impairs traffic like tc-netem: delay, jitter, loss, \
                     bursty loss, reordering, duplication, rate, per direction.";

const LONG_ABOUT: &str = "\
UDP relay that impairs traffic like tc-netem: delay, jitter, loss, bursty loss, reordering, \
duplication and rate, per direction, seeded.

Put it between a client (the master station) and a server (the slave station): point the \
client at --listen instead of the server. Datagrams from the client go down to --forward; the \
server's replies go up to the client. A packet's delay counts from the kernel's arrival \
timestamp, and a dedicated timer thread releases it on time to within microseconds when it \
gets a CPU (it sleeps, then spins against an absolute deadline); on a machine busy with other \
work, see --rt-priority.

Directions: down = client → server (master → slave), up = server → client (slave → master). \
An impairment option without a direction applies to each direction (one-way: --delay-ms 50 \
makes a 100 ms round trip); its --down-* or --up-* form overrides it for one direction.

One client: anyone can send to --listen, but only the client's datagrams are relayed; the \
others are dropped and counted (`foreign`). By default the client is the first peer that \
completes a QUIC handshake with the server through the relay: the first to which the server \
sends a 1-RTT packet on the connection ID that peer's Initial asked for (a flood of junk or \
of QUIC look-alikes never gets one). Until then the server's packets go to the peer whose \
connection ID they carry. A new peer takes over only after completing a handshake while \
the client has been silent for 1 s (a master that reconnects does so from a new socket). \
--client pins it instead (see --client). Up-direction packets with nowhere to go are dropped \
(`no_peer`).

Probabilities are fractions (0.01) or percentages (1%). Every value has a range, the same \
on the command line, in --config and in the HTTP API: delays and jitter 0–60000 ms, rates \
1–100000000 kbit/s, queue limits 1–100000 packets.

The impairment can be changed while the relay runs, per direction, through the HTTP API \
(--http, default 127.0.0.1:7082; see below). A change applies to packets that arrive after \
it; packets already held keep their release times.";

const AFTER_HELP: &str = "\
Each impairment option also has --down-* and --up-* forms for one direction: see --help.";

const AFTER_LONG_HELP: &str = "\
Examples:
  # 50 ms each way (100 ms round trip); the master connects to 127.0.0.1:5000, not the slave
  netem --listen 127.0.0.1:5000 --forward 127.0.0.1:4433 --delay-ms 50

  # 20 ± 5 ms with correlated jitter, 1 % loss down, bursty loss up (mean burst 4 packets)
  netem --listen 127.0.0.1:5000 --forward 127.0.0.1:4433 \\
        --delay-ms 20 --jitter-ms 5 --correlation 0.25 --down-loss 1% --up-gemodel 0.01,0.25

  # asymmetric: 10 ms down, 80 ms up at 2 Mbit/s; counters every 5 s; reproducible draws
  netem --listen [::1]:5000 --forward [::1]:4433 --down-delay-ms 10 --up-delay-ms 80 \\
        --up-rate-kbit 2000 --stats-every-s 5 --seed 7

  # the impairment from a file (see Config file below), for ten minutes, then the counters
  netem --listen 127.0.0.1:5000 --forward 127.0.0.1:4433 --config wan.toml --duration-s 600

  # on a machine busy with other work, keep release times precise (as root)
  sudo netem --listen 127.0.0.1:5000 --forward 127.0.0.1:4433 --delay-ms 50 --rt-priority 10

QUIC between the stations passes unchanged: it is UDP, and the relay keeps each datagram whole.

Output: logs on stderr (RUST_LOG=debug for more); with --stats-every-s a counter line on \
stderr every period; on SIGINT or SIGTERM, or after --duration-s, the final counters as JSON \
on stdout, then exit 0 (a second signal exits at once, status 1). Packets still held at exit are not sent.

Counters, per direction (`down`, `up`): received, delivered (released by the model), \
dropped_loss, dropped_queue, duplicated, reordered, in_queue; sent, send_errors, unreachable \
(ICMP port unreachable), no_peer, foreign (datagrams from others than the client, dropped), \
recv_errors; late_max_us and late_over_200us (how late the timer released packets against \
their schedule). Also: elapsed_s, seed, client.

Config file (--config FILE.toml): the HTTP API's fields (below) per direction, in TOML; the \
options given on the command line override it.
  [down]
  delay_ms = 20
  loss = 0.01
  [up]
  delay_ms = 80
  rate_kbit = 2000
  gemodel = { p = 0.01, r = 0.25 }

HTTP API (--http ADDR, default 127.0.0.1:7082; port 0 picks a free port; --http off disables \
it). Once bound it logs `http api listening on ADDR` on stderr. Bind it to 127.0.0.1 (the \
default) unless the network is trusted. Requests naming another Host, or from a page of \
another origin than the relay's own and --http-allow-origin's, are refused with 403; at most \
64 connections are held (docs/API.md#limits).
  GET /api/status          role, version, uptime_s, listen, forward, both directions' impairment
  GET /api/netem           the impairment: {\"down\": {...}, \"up\": {...}} (down = master → slave)
  PUT /api/netem           change it live (needs the token); fields left out stay unchanged
  GET /api/netem/stats     the counters per direction
  GET /metrics             the counters, Prometheus text format
  GET /api/openapi.json    the OpenAPI document of all of these
The impairment fields are the options above with _ for -: delay_ms, jitter_ms, jitter_dist, \
correlation, loss (a fraction 0–1), gemodel ({\"p\", \"r\", \"loss_bad\", \"loss_good\"} or \
null), reorder, duplicate, rate_kbit (null: unlimited), queue_limit; the same ranges apply, and \
a bad value is answered 400 naming it. What GET returns, PUT accepts.
  curl -X PUT -H \"Authorization: Bearer $TOKEN\" -H 'Content-Type: application/json' \\
       -d '{\"down\": {\"delay_ms\": 80}, \"up\": {\"loss\": 0.05}}' http://127.0.0.1:7082/api/netem

Token: PUT needs `Authorization: Bearer <token>`. The token is read from --api-token-file \
PATH (trimmed), else the TELEOP_API_TOKEN environment variable, else generated (32 random \
hex characters) and printed once on stdout as `api token: <token>`. It is never logged.

Exit status: 0 after SIGINT/SIGTERM or --duration-s; 2 for a bad option (the message names it); 1 if the \
relay cannot start (e.g. an address is in use, or the token file cannot be read) or fails.";

/// The `netem` command line.
#[derive(Debug, Clone, PartialEq, Parser)]
#[command(
    name = "netem",
    version,
    about = ABOUT,
    long_about = LONG_ABOUT,
    after_help = AFTER_HELP,
    after_long_help = AFTER_LONG_HELP
)]
pub struct Cli {
    /// Address to receive the client's (master's) datagrams on, e.g. 127.0.0.1:5000, or
    /// 0.0.0.0:5000 for every interface (port 0: any free port).
    #[arg(long, value_name = "ADDR", value_parser = parse_addr)]
    pub listen: SocketAddr,

    /// Address of the server (slave) to forward to, e.g. 127.0.0.1:4433 or localhost:4433.
    #[arg(long, value_name = "ADDR", value_parser = parse_addr)]
    pub forward: SocketAddr,

    /// Who the client is: IP:PORT (only that address), IP (the first peer from that IP to
    /// complete a QUIC handshake), `quic` (the first peer to complete a QUIC handshake
    /// through the relay), or `first-sender` (plain UDP: the first address that sends
    /// anything; only where no one else can reach --listen). [default: quic]
    #[arg(long, value_name = "ADDR|IP|quic|first-sender", value_parser = parse_client)]
    pub client: Option<ClientPolicy>,

    /// Read the impairment from this TOML file (`[down]` and `[up]` tables with the HTTP
    /// API's fields); the impairment options given here override it.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,

    /// The impairment options (generated per direction).
    #[command(flatten)]
    pub impairment: Impairment,

    /// Seed of every random draw (loss, jitter, duplication, reordering); the same seed and
    /// packets give the same fates. [default: from the clock; logged at start and in the
    /// final counters]
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,

    /// Run the relay's threads under SCHED_FIFO at this priority (1-99; needs root or
    /// CAP_SYS_NICE): keeps release times precise while other processes load every core.
    #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,

    /// Print the counters on stderr every SECONDS (e.g. 1 or 0.5).
    #[arg(long, value_name = "SECONDS", value_parser = parse_period)]
    pub stats_every_s: Option<f64>,

    /// Stop after SECONDS as on SIGINT (the final counters on stdout, exit 0), e.g. 60 or
    /// 0.5. [default: run until a signal]
    #[arg(long, value_name = "SECONDS", value_parser = parse_period)]
    pub duration_s: Option<f64>,

    /// Serve the HTTP API (read and change the impairment live, counters, metrics) at
    /// IP:PORT (port 0: any free port), or `off`.
    #[arg(
        long,
        value_name = "ADDR|off",
        default_value = teleop_api::server::NETEM_DEFAULT,
        help_heading = "HTTP API"
    )]
    pub http: HttpListen,

    /// Read the API token (for PUT /api/netem) from this file, trimmed. [default: the
    /// TELEOP_API_TOKEN environment variable, else a random token, printed once on stdout]
    #[arg(long, value_name = "PATH", help_heading = "HTTP API")]
    pub api_token_file: Option<PathBuf>,

    /// Let pages of this origin (http://HOST:PORT, e.g. the master's dashboard) call the API,
    /// with CORS for it. Repeatable. [default: none; pages of the relay's own address only]
    #[arg(long, value_name = "ORIGIN", help_heading = "HTTP API")]
    pub http_allow_origin: Vec<teleop_api::Origin>,

    /// Answer requests naming this host (NAME or NAME:PORT) besides the relay's own
    /// addresses. Repeatable. [default: none]
    #[arg(long, value_name = "HOST", help_heading = "HTTP API")]
    pub http_allow_host: Vec<teleop_api::AllowedHost>,
}

impl Cli {
    /// The HTTP server's limits (the defaults) and allow-lists (the flags).
    pub fn http_options(&self) -> teleop_api::ServeOptions {
        teleop_api::ServeOptions {
            access: teleop_api::AccessRules {
                allowed_origins: self.http_allow_origin.clone(),
                allowed_hosts: self.http_allow_host.clone(),
            },
            ..teleop_api::ServeOptions::default()
        }
    }

    /// The relay to start: addresses, the client policy, the merged per-direction
    /// impairment (the `--config` file, then the options), the seed (drawn from the clock
    /// when not given).
    ///
    /// The values were range-checked while parsing (the file's while reading it); the merged
    /// config is validated again, and an error comes back as a clap error (exit status 2)
    /// naming the option or the file and field.
    pub fn relay_config(&self) -> Result<RelayConfig, clap::Error> {
        let base = match &self.config {
            Some(file) => load_config_file(file).map_err(|err| {
                Cli::command().error(
                    ErrorKind::ValueValidation,
                    format!("--config {}: {err}", file.display()),
                )
            })?,
            None => PathConfig::default(),
        };
        let path = self.impairment.path_config_over(base);
        for (direction, link) in [("down", &path.down), ("up", &path.up)] {
            if let Err(err) = link.validate() {
                let options = option_for_field(err.field())
                    .map(|opt| match direction {
                        "down" => format!("--{} / --{}", opt.both, opt.down),
                        _ => format!("--{} / --{}", opt.both, opt.up),
                    })
                    .unwrap_or_else(|| "an impairment option".to_owned());
                return Err(Cli::command().error(
                    ErrorKind::ValueValidation,
                    format!("{options}: invalid for the {direction} direction: {err}"),
                ));
            }
        }
        Ok(RelayConfig {
            listen: self.listen,
            forward: self.forward,
            client: self.client.unwrap_or_default(),
            path,
            seed: self.seed.unwrap_or_else(seed_from_clock),
        })
    }
}

/// The impairment in a `--config` file: TOML in the shape of `PUT /api/netem`'s body, applied
/// to the ideal link and checked as the API checks it.
pub fn load_config_file(path: &std::path::Path) -> Result<PathConfig, String> {
    let text = std::fs::read_to_string(path).map_err(|err| format!("cannot be read: {err}"))?;
    let patch: PathImpairmentPatch = toml::from_str(&text).map_err(|err| err.to_string())?;
    patch
        .apply(&PathConfig::default())
        .map_err(|err| err.to_string())
}

/// A seed for runs that did not ask for one: the wall clock's nanoseconds mixed with the pid.
fn seed_from_clock() -> u64 {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    teleop_netem::derive_seed(nanos, u64::from(std::process::id()))
}

/// The impairment options of one scope (both directions, or one); `None`: not given.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkArgs {
    /// `--delay-ms`.
    pub delay_ms: Option<f64>,
    /// `--jitter-ms`.
    pub jitter_ms: Option<f64>,
    /// `--jitter-dist`.
    pub jitter_dist: Option<JitterDistribution>,
    /// `--correlation`.
    pub correlation: Option<f64>,
    /// `--loss` or `--gemodel` (one loss model per scope).
    pub loss: Option<Loss>,
    /// `--reorder`.
    pub reorder: Option<f64>,
    /// `--duplicate`.
    pub duplicate: Option<f64>,
    /// `--rate-kbit`.
    pub rate_kbit: Option<f64>,
    /// `--queue-limit`.
    pub queue_limit: Option<usize>,
}

impl LinkArgs {
    /// Overwrite the fields of `link` that were given.
    pub fn apply_to(&self, link: &mut LinkConfig) {
        fn set<T: Clone>(field: &mut T, value: &Option<T>) {
            if let Some(value) = value {
                *field = value.clone();
            }
        }
        set(&mut link.delay_ms, &self.delay_ms);
        set(&mut link.jitter_ms, &self.jitter_ms);
        set(&mut link.jitter_distribution, &self.jitter_dist);
        set(&mut link.jitter_correlation, &self.correlation);
        set(&mut link.loss, &self.loss);
        set(&mut link.reorder_probability, &self.reorder);
        set(&mut link.duplicate_probability, &self.duplicate);
        if self.rate_kbit.is_some() {
            link.rate_kbit = self.rate_kbit;
        }
        set(&mut link.queue_limit_packets, &self.queue_limit);
    }

    /// The options of `scope` found in `m` (an option the command does not define, as
    /// [`ImpairmentBesidesDelay`]'s general `--delay-ms`, counts as not given).
    fn from_matches(m: &ArgMatches, scope: Scope) -> Self {
        fn get<T: Clone + Send + Sync + 'static>(m: &ArgMatches, name: &str) -> Option<T> {
            m.try_get_one::<T>(name).ok().flatten().cloned()
        }
        let f64_of = |opt: Opt| get::<f64>(m, opt.name(scope));
        let loss = get::<f64>(m, LOSS.name(scope))
            .map(Loss::random)
            .or_else(|| get::<GilbertElliott>(m, GEMODEL.name(scope)).map(Loss::GilbertElliott));
        Self {
            delay_ms: f64_of(DELAY),
            jitter_ms: f64_of(JITTER),
            jitter_dist: get::<JitterDist>(m, JITTER_DIST.name(scope)).map(Into::into),
            correlation: f64_of(CORRELATION),
            loss,
            reorder: f64_of(REORDER),
            duplicate: f64_of(DUPLICATE),
            rate_kbit: f64_of(RATE),
            queue_limit: get::<usize>(m, QUEUE.name(scope)),
        }
    }

    /// Take the options given in `other`.
    fn update(&mut self, other: LinkArgs) {
        fn take<T>(field: &mut Option<T>, value: Option<T>) {
            if value.is_some() {
                *field = value;
            }
        }
        take(&mut self.delay_ms, other.delay_ms);
        take(&mut self.jitter_ms, other.jitter_ms);
        take(&mut self.jitter_dist, other.jitter_dist);
        take(&mut self.correlation, other.correlation);
        take(&mut self.loss, other.loss);
        take(&mut self.reorder, other.reorder);
        take(&mut self.duplicate, other.duplicate);
        take(&mut self.rate_kbit, other.rate_kbit);
        take(&mut self.queue_limit, other.queue_limit);
    }
}

/// All impairment options: the general ones and the per-direction overrides.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Impairment {
    /// `--delay-ms` etc.: each direction.
    pub both: LinkArgs,
    /// `--down-delay-ms` etc.: client → server only.
    pub down: LinkArgs,
    /// `--up-delay-ms` etc.: server → client only.
    pub up: LinkArgs,
}

impl Impairment {
    /// Defaults, then the general options, then each direction's own.
    pub fn path_config(&self) -> PathConfig {
        self.path_config_over(PathConfig::default())
    }

    /// `base` (e.g. from a file), then the general options, then each direction's own.
    pub fn path_config_over(&self, base: PathConfig) -> PathConfig {
        let mut path = base;
        for (link, own) in [(&mut path.down, &self.down), (&mut path.up, &self.up)] {
            self.both.apply_to(link);
            own.apply_to(link);
        }
        path
    }
}

impl Args for Impairment {
    fn augment_args(cmd: Command) -> Command {
        Scope::ALL
            .into_iter()
            .fold(cmd, |cmd, scope| cmd.args(link_args(scope)))
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

impl FromArgMatches for Impairment {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        Ok(Self {
            both: LinkArgs::from_matches(m, Scope::Both),
            down: LinkArgs::from_matches(m, Scope::Down),
            up: LinkArgs::from_matches(m, Scope::Up),
        })
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        self.both.update(LinkArgs::from_matches(m, Scope::Both));
        self.down.update(LinkArgs::from_matches(m, Scope::Down));
        self.up.update(LinkArgs::from_matches(m, Scope::Up));
        Ok(())
    }
}

/// The impairment options for a front end that defines its own general `--delay-ms` (the
/// lab: its default is 300 ms, and `sweep` sweeps the delay): every option of [`Impairment`]
/// but that one, parsed and range-checked by the same code as the relay's. The `--down-*` and
/// `--up-*` forms (including `--down-delay-ms` and `--up-delay-ms`) are all there;
/// `both.delay_ms` is always `None`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImpairmentBesidesDelay(pub Impairment);

impl Args for ImpairmentBesidesDelay {
    fn augment_args(cmd: Command) -> Command {
        Scope::ALL.into_iter().fold(cmd, |cmd, scope| {
            cmd.args(
                link_args(scope)
                    .into_iter()
                    .filter(|arg| !(scope == Scope::Both && arg.get_id() == DELAY.both)),
            )
        })
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

impl FromArgMatches for ImpairmentBesidesDelay {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        Impairment::from_arg_matches(m).map(ImpairmentBesidesDelay)
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        self.0.update_from_arg_matches(m)
    }
}

/// Which directions an option applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scope {
    Both,
    Down,
    Up,
}

impl Scope {
    const ALL: [Scope; 3] = [Scope::Both, Scope::Down, Scope::Up];

    fn heading(self) -> &'static str {
        match self {
            Scope::Both => "Impairment, each direction (one-way)",
            Scope::Down => "Down only: client → server (master → slave); overrides the above",
            Scope::Up => "Up only: server → client (slave → master); overrides the above",
        }
    }
}

/// The three spellings of one option (without the leading `--`).
#[derive(Debug, Clone, Copy)]
struct Opt {
    both: &'static str,
    down: &'static str,
    up: &'static str,
}

impl Opt {
    fn name(self, scope: Scope) -> &'static str {
        match scope {
            Scope::Both => self.both,
            Scope::Down => self.down,
            Scope::Up => self.up,
        }
    }
}

macro_rules! opt {
    ($name:literal) => {
        Opt {
            both: $name,
            down: concat!("down-", $name),
            up: concat!("up-", $name),
        }
    };
}

const DELAY: Opt = opt!("delay-ms");
const JITTER: Opt = opt!("jitter-ms");
const JITTER_DIST: Opt = opt!("jitter-dist");
const CORRELATION: Opt = opt!("correlation");
const LOSS: Opt = opt!("loss");
const GEMODEL: Opt = opt!("gemodel");
const REORDER: Opt = opt!("reorder");
const DUPLICATE: Opt = opt!("duplicate");
const RATE: Opt = opt!("rate-kbit");
const QUEUE: Opt = opt!("queue-limit");

/// Every impairment option's name for both directions (`delay-ms`, ...), in help order: the
/// HTTP API's field names are these with `_` for `-`.
#[cfg(test)]
pub(crate) const IMPAIRMENT_OPTIONS: [&str; 10] = [
    DELAY.both,
    JITTER.both,
    JITTER_DIST.both,
    CORRELATION.both,
    LOSS.both,
    GEMODEL.both,
    REORDER.both,
    DUPLICATE.both,
    RATE.both,
    QUEUE.both,
];

/// The option that sets a [`LinkConfig`] field (as [`ConfigError::field`](teleop_netem::ConfigError::field) names it).
fn option_for_field(field: &str) -> Option<Opt> {
    Some(match field {
        "delay_ms" => DELAY,
        "jitter_ms" => JITTER,
        "jitter_correlation" => CORRELATION,
        "loss.probability" => LOSS,
        f if f.starts_with("loss.") => GEMODEL,
        "duplicate_probability" => DUPLICATE,
        "reorder_probability" => REORDER,
        "rate_kbit" => RATE,
        "queue_limit_packets" => QUEUE,
        _ => return None,
    })
}

/// The ten impairment options of `scope`.
fn link_args(scope: Scope) -> Vec<Arg> {
    let arg = |opt: Opt, value_name: &'static str, help: &'static str| {
        let arg = Arg::new(opt.name(scope))
            .long(opt.name(scope))
            .value_name(value_name)
            // So that `--delay-ms -3` is a bad value (named), not an unknown option.
            .allow_negative_numbers(true)
            .help_heading(scope.heading());
        match scope {
            Scope::Both => arg.help(help),
            Scope::Down | Scope::Up => arg
                .hide_possible_values(true)
                .help(format!(
                    "As --{}, {} only",
                    opt.both,
                    if scope == Scope::Down { "down" } else { "up" }
                ))
                .hide_short_help(true),
        }
    };
    vec![
        arg(
            DELAY,
            "MS",
            "One-way delay, ms (round trip = twice that) [default: 0]",
        )
        .value_parser(parse_ms),
        arg(
            JITTER,
            "MS",
            "Jitter, ms: σ (normal, pareto, paretonormal) or half-width (uniform); zero mean, \
             never reorders on its own [default: 0]",
        )
        .value_parser(parse_ms),
        arg(JITTER_DIST, "DIST", "Jitter distribution [default: normal]")
            .value_parser(EnumValueParser::<JitterDist>::new()),
        arg(
            CORRELATION,
            "RHO",
            "Correlation of successive jitter samples, in [0, 1); keeps the distribution \
             exact [default: 0]",
        )
        .value_parser(parse_correlation),
        arg(
            LOSS,
            "FRACTION",
            "Independent loss probability, e.g. 0.01 or 1% [default: 0]",
        )
        .value_parser(parse_probability)
        .conflicts_with(GEMODEL.name(scope)),
        arg(
            GEMODEL,
            "P,R[,1-H[,1-K]]",
            "Gilbert-Elliott bursty loss, as tc's `loss gemodel`: P = P(good→bad), \
             R = P(bad→good), 1-H = loss when bad [1], 1-K = loss when good [0]; \
             mean burst 1/R packets, e.g. 0.01,0.25",
        )
        .value_parser(parse_gemodel),
        arg(
            REORDER,
            "FRACTION",
            "Probability that a packet skips the delay and overtakes those in flight, as \
             tc's reorder [default: 0]",
        )
        .value_parser(parse_probability),
        arg(
            DUPLICATE,
            "FRACTION",
            "Probability that a packet is delivered twice [default: 0]",
        )
        .value_parser(parse_probability),
        arg(
            RATE,
            "KBIT",
            "Link rate, kbit/s (1 kbit = 1000 bit, IP and UDP headers counted); packets \
             queue behind each other [default: unlimited]",
        )
        .value_parser(parse_rate),
        arg(
            QUEUE,
            "PACKETS",
            "Most packets held per direction, as tc's limit; arrivals beyond it are dropped \
             [default: 10000]",
        )
        .value_parser(parse_queue_limit),
    ]
}

/// `HOST:PORT`: an IP socket address, or a name resolved now (first address).
fn parse_addr(s: &str) -> Result<SocketAddr, String> {
    if let Ok(addr) = s.parse() {
        return Ok(addr);
    }
    const EXPECTED: &str = "expected HOST:PORT, e.g. 127.0.0.1:5000, [::1]:5000 or localhost:5000";
    let mut addrs = s
        .to_socket_addrs()
        .map_err(|err| format!("{EXPECTED} ({err})"))?;
    addrs
        .next()
        .ok_or_else(|| format!("{EXPECTED} (no address found)"))
}

fn parse_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| "expected a number".to_owned())?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err("expected a finite number".to_owned())
    }
}

/// A delay or jitter in ms, as `--delay-ms` takes it: a finite number in `[0, 60000]`.
pub fn parse_ms(s: &str) -> Result<f64, String> {
    check_ms(parse_f64(s)?)
}

/// A fraction (`0.3`) or a percentage (`30%`).
fn parse_fraction(s: &str) -> Result<f64, String> {
    match s.trim().strip_suffix('%') {
        Some(percent) => Ok(parse_f64(percent)? / 100.0),
        None => parse_f64(s),
    }
}

/// A probability as `--loss` takes it: a fraction (`0.01`) or a percentage (`1%`) in `[0, 1]`.
pub fn parse_probability(s: &str) -> Result<f64, String> {
    check_probability(parse_fraction(s)?).map_err(|err| format!("{err} (or 0%–100%)"))
}

fn parse_correlation(s: &str) -> Result<f64, String> {
    check_correlation(parse_fraction(s)?).map_err(|err| format!("{err} (or 0%–99.9%)"))
}

fn parse_rate(s: &str) -> Result<f64, String> {
    check_rate(parse_f64(s)?)
}

fn parse_queue_limit(s: &str) -> Result<usize, String> {
    let n: u64 = s
        .trim()
        .parse()
        .map_err(|_| check_queue_limit(0).unwrap_err())?;
    check_queue_limit(n)
}

fn parse_client(s: &str) -> Result<ClientPolicy, String> {
    s.parse::<ClientPolicy>()
        .map_err(|_| CLIENT_EXPECTED.to_owned())
}

fn parse_period(s: &str) -> Result<f64, String> {
    let v = parse_f64(s)?;
    if v >= 0.001 {
        Ok(v)
    } else {
        Err("expected a period ≥ 0.001 s".to_owned())
    }
}

/// `P,R[,1-H[,1-K]]`, each a fraction or a percentage.
fn parse_gemodel(s: &str) -> Result<GilbertElliott, String> {
    const EXPECTED: &str = "expected P,R[,1-H[,1-K]], probabilities, e.g. 0.01,0.25";
    let parts: Vec<&str> = s.split(',').collect();
    if !(2..=4).contains(&parts.len()) {
        return Err(format!("{EXPECTED}: got {} values", parts.len()));
    }
    let mut values = [0.0; 4];
    for (i, part) in parts.iter().enumerate() {
        values[i] =
            parse_probability(part).map_err(|err| format!("{EXPECTED}: {part:?}: {err}"))?;
    }
    let defaults = GilbertElliott::default();
    let ge = GilbertElliott {
        p: values[0],
        r: values[1],
        loss_bad: if parts.len() > 2 {
            values[2]
        } else {
            defaults.loss_bad
        },
        loss_good: if parts.len() > 3 {
            values[3]
        } else {
            defaults.loss_good
        },
    };
    check_gemodel(ge).map_err(|(name, err)| format!("{EXPECTED}: {name}: {err}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_names_are_the_command_line_options() {
        let view = serde_json::to_value(crate::impairment::LinkImpairment::from(
            &teleop_netem::LinkConfig::default(),
        ))
        .unwrap();
        let mut fields: Vec<String> = view.as_object().unwrap().keys().cloned().collect();
        let mut options: Vec<String> = IMPAIRMENT_OPTIONS
            .iter()
            .map(|o| o.replace('-', "_"))
            .collect();
        fields.sort();
        options.sort();
        assert_eq!(fields, options);
    }

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        let mut argv = vec![
            "netem",
            "--listen",
            "127.0.0.1:0",
            "--forward",
            "127.0.0.1:9",
        ];
        argv.extend_from_slice(args);
        Cli::try_parse_from(argv)
    }

    fn path(args: &[&str]) -> PathConfig {
        parse(args).unwrap().relay_config().unwrap().path
    }

    #[test]
    fn clap_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn no_options_is_an_ideal_path() {
        assert_eq!(path(&[]), PathConfig::default());
    }

    #[test]
    fn general_options_apply_to_each_direction() {
        let p = path(&[
            "--delay-ms",
            "20",
            "--jitter-ms",
            "2.5",
            "--jitter-dist",
            "paretonormal",
            "--correlation",
            "25%",
            "--loss",
            "0.01",
            "--reorder",
            "0.1",
            "--duplicate",
            "1%",
            "--rate-kbit",
            "1000",
            "--queue-limit",
            "50",
        ]);
        let expected = LinkConfig {
            delay_ms: 20.0,
            jitter_ms: 2.5,
            jitter_distribution: JitterDistribution::ParetoNormal,
            jitter_correlation: 0.25,
            loss: Loss::random(0.01),
            reorder_probability: 0.1,
            duplicate_probability: 0.01,
            rate_kbit: Some(1000.0),
            queue_limit_packets: 50,
        };
        assert_eq!(p, PathConfig::symmetric(expected));
    }

    #[test]
    fn direction_options_override_the_general_ones() {
        let p = path(&[
            "--delay-ms",
            "20",
            "--loss",
            "0.1",
            "--up-delay-ms",
            "80",
            "--down-gemodel",
            "0.01,0.25",
            "--up-rate-kbit",
            "2000",
        ]);
        assert_eq!(p.down.delay_ms, 20.0);
        assert_eq!(p.up.delay_ms, 80.0);
        assert_eq!(
            p.down.loss,
            Loss::GilbertElliott(GilbertElliott::simple(0.01, 0.25))
        );
        assert_eq!(p.up.loss, Loss::random(0.1));
        assert_eq!(p.down.rate_kbit, None);
        assert_eq!(p.up.rate_kbit, Some(2000.0));
    }

    #[test]
    fn gemodel_takes_two_to_four_values() {
        assert_eq!(
            parse_gemodel("0.01,0.25,0.9,1%").unwrap(),
            GilbertElliott {
                p: 0.01,
                r: 0.25,
                loss_bad: 0.9,
                loss_good: 0.01
            }
        );
        assert_eq!(parse_gemodel("1%,25%,50%").unwrap().loss_bad, 0.5);
        for bad in ["0.1", "0.1,0.2,0.3,0.4,0.5", "0.1,0", "0.1,x", "2,0.5"] {
            assert!(parse_gemodel(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn bad_values_name_the_option_and_value() {
        for (args, option, value) in [
            (vec!["--loss", "1.5"], "--loss", "1.5"),
            (vec!["--down-delay-ms", "-3"], "--down-delay-ms", "-3"),
            (vec!["--up-correlation", "1"], "--up-correlation", "1"),
            (vec!["--jitter-ms", "NaN"], "--jitter-ms", "NaN"),
            (vec!["--rate-kbit", "0"], "--rate-kbit", "0"),
            (vec!["--rate-kbit", "1e-300"], "--rate-kbit", "1e-300"),
            (vec!["--up-rate-kbit", "-5"], "--up-rate-kbit", "-5"),
            (vec!["--rate-kbit", "NaN"], "--rate-kbit", "NaN"),
            (vec!["--delay-ms", "60001"], "--delay-ms", "60001"),
            (vec!["--queue-limit", "100001"], "--queue-limit", "100001"),
            (vec!["--client", "somewhere"], "--client", "somewhere"),
            (vec!["--queue-limit", "0"], "--queue-limit", "0"),
            (vec!["--gemodel", "0.1"], "--gemodel", "0.1"),
            (vec!["--jitter-dist", "gamma"], "--jitter-dist", "gamma"),
        ] {
            let err = parse(&args).unwrap_err();
            assert_eq!(err.exit_code(), 2);
            let msg = err.to_string();
            assert!(msg.contains(option), "{msg}");
            assert!(msg.contains(&format!("'{value}'")), "{msg}");
        }
    }

    #[test]
    fn loss_and_gemodel_conflict_within_a_scope_only() {
        let err = parse(&["--loss", "0.1", "--gemodel", "0.1,0.2"]).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::ArgumentConflict);
        assert!(parse(&["--loss", "0.1", "--up-gemodel", "0.1,0.2"]).is_ok());
    }

    #[test]
    fn invalid_merged_config_is_reported_with_its_options() {
        let cli = Cli {
            impairment: Impairment {
                up: LinkArgs {
                    delay_ms: Some(-1.0),
                    ..LinkArgs::default()
                },
                ..Impairment::default()
            },
            ..parse(&[]).unwrap()
        };
        let err = cli.relay_config().unwrap_err();
        assert_eq!(err.exit_code(), 2);
        let msg = err.to_string();
        assert!(msg.contains("--up-delay-ms"), "{msg}");
        assert!(msg.contains("up direction"), "{msg}");
    }

    #[test]
    fn the_config_file_is_the_api_body_in_toml_and_options_override_it() {
        let dir = std::env::temp_dir().join(format!("netem-cli-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("good.toml");
        std::fs::write(
            &file,
            "[down]\ndelay_ms = 20\nloss = 0.01\n[up]\ndelay_ms = 80\nrate_kbit = 2000\n\
             gemodel = { p = 0.01, r = 0.25 }\n",
        )
        .unwrap();
        let f = file.to_str().unwrap();
        let p = path(&["--config", f, "--up-delay-ms", "5"]);
        assert_eq!(p.down.delay_ms, 20.0);
        assert_eq!(p.down.loss, Loss::random(0.01));
        assert_eq!(p.up.delay_ms, 5.0, "the option overrides the file");
        assert_eq!(p.up.rate_kbit, Some(2000.0));
        assert_eq!(
            p.up.loss,
            Loss::GilbertElliott(GilbertElliott::simple(0.01, 0.25))
        );
        // Out of range in the file: refused like the option, naming the file and the field.
        for (text, field, range) in [
            (
                "[down]\nrate_kbit = 1e-300\n",
                "down.rate_kbit",
                "[1, 100000000]",
            ),
            ("[up]\nrate_kbit = 0\n", "up.rate_kbit", "[1, 100000000]"),
            ("[up]\nrate_kbit = -3\n", "up.rate_kbit", "[1, 100000000]"),
            ("[up]\nrate_kbit = nan\n", "up.rate_kbit", "[1, 100000000]"),
            ("[down]\ndelay_ms = 60001\n", "down.delay_ms", "[0, 60000]"),
            ("[down]\ndelay = 5\n", "delay", "unknown field"),
        ] {
            let bad = dir.join("bad.toml");
            std::fs::write(&bad, text).unwrap();
            let err = parse(&["--config", bad.to_str().unwrap()])
                .unwrap()
                .relay_config()
                .unwrap_err();
            assert_eq!(err.exit_code(), 2);
            let msg = err.to_string();
            assert!(
                msg.contains("bad.toml") && msg.contains(field) && msg.contains(range),
                "{text}: {msg}"
            );
        }
        let missing = parse(&["--config", "/nonexistent/netem.toml"])
            .unwrap()
            .relay_config()
            .unwrap_err();
        assert!(missing.to_string().contains("cannot be read"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_client_option_picks_the_policy() {
        let cfg = parse(&[]).unwrap().relay_config().unwrap();
        assert_eq!(cfg.client, ClientPolicy::default());
        let cfg = parse(&["--client", "127.0.0.1:5001"])
            .unwrap()
            .relay_config()
            .unwrap();
        assert_eq!(
            cfg.client,
            ClientPolicy::Pinned("127.0.0.1:5001".parse().unwrap())
        );
        let cfg = parse(&["--client", "first-sender"])
            .unwrap()
            .relay_config()
            .unwrap();
        assert_eq!(cfg.client, ClientPolicy::FirstSender);
    }

    #[test]
    fn seed_and_addresses_pass_through() {
        let cfg = parse(&["--seed", "7"]).unwrap().relay_config().unwrap();
        assert_eq!(cfg.seed, 7);
        assert_eq!(cfg.forward, "127.0.0.1:9".parse::<SocketAddr>().unwrap());
        assert!(parse(&["--stats-every-s", "0"]).is_err());
        let cli = Cli::try_parse_from(["netem", "--listen", "[::1]:0", "--forward", "localhost:9"])
            .unwrap();
        assert!(cli.listen.is_ipv6());
        assert_eq!(cli.forward.port(), 9);
    }

    #[test]
    fn every_config_field_has_an_option() {
        for field in [
            "delay_ms",
            "jitter_ms",
            "jitter_correlation",
            "loss.probability",
            "loss.p",
            "loss.r",
            "loss.loss_bad",
            "loss.loss_good",
            "duplicate_probability",
            "reorder_probability",
            "rate_kbit",
            "queue_limit_packets",
        ] {
            assert!(option_for_field(field).is_some(), "{field}");
        }
    }
}

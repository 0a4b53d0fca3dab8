//! The command line of either station: the flags both have, the role's own flags
//! ([`RoleFlags`], flattened in), and the role's `--help` texts ([`Help`]).
//!
//! Flags override the file: [`Cli::settings`] loads `--config` (or the defaults), applies
//! the flags and validates the result.
//!
//! The doc comments of [`Cli`]'s fields are the `--help` text, so `[station] mode` names a
//! file section, not a Rust item.
#![allow(rustdoc::broken_intra_doc_links)]

use crate::config_file::StationFile;
use crate::role::{Help, Role, RoleFlags};
use clap::{CommandFactory, FromArgMatches, Parser};
use std::ffi::OsString;
use std::path::PathBuf;
use teleop_api::http_section::StationDefaults;
use teleop_wire::Mode;

/// The command line; `F` the role's own flags. Build it with [`Cli::parse_for`] (or
/// [`Cli::try_parse_from_for`]), which puts in the role's name and help texts.
#[derive(Debug, Parser)]
#[command(version, verbatim_doc_comment)]
pub struct Cli<F: RoleFlags> {
    /// The configuration file (TOML). Without it, the defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the default configuration, every key documented, and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// The role's own flags.
    #[command(flatten)]
    pub role: F,
    /// Certificate directory. Overrides [network] cert_dir (default ./certs).
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Use the private key even if other users can read it (mode 0644); without it such a
    /// key is refused at start-up. Sets [network] allow_readable_keys.
    #[arg(long)]
    pub allow_readable_keys: bool,
    /// Mode at start-up. Overrides [station] mode (default hc).
    #[arg(long, value_name = "MODE")]
    pub mode: Option<Mode>,
    /// Seed of the simulation.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// The devices: sim or udp. Overrides [devices] kind.
    #[arg(long, value_name = "KIND")]
    pub device: Option<teleop_wire::bridge::DeviceKind>,
    /// Run this many seconds, then stop and exit 0. Default: until Ctrl-C or SIGTERM.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Record every loop sample and message to this MCAP file. Overrides [record] path.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the HTTP API on this ip:port, or `off`. Overrides [http] listen.
    #[arg(long, value_name = "ADDR|off")]
    pub http: Option<String>,
    /// The file holding the API's bearer token. Overrides $TELEOP_API_TOKEN and [http]
    /// token_file; without any of them a token is generated and printed once on stdout.
    #[arg(long, value_name = "PATH")]
    pub api_token_file: Option<PathBuf>,
    /// Let pages of this origin (http://HOST:PORT) call the API, with CORS for it; the
    /// dashboard served here sends the token to it. Repeatable; added to [http]
    /// allowed_origins.
    #[arg(long, value_name = "ORIGIN")]
    pub http_allow_origin: Vec<teleop_api::Origin>,
    /// Answer requests naming this host (NAME or NAME:PORT) besides the station's own
    /// addresses. Repeatable; added to [http] allowed_hosts.
    #[arg(long, value_name = "HOST")]
    pub http_allow_host: Vec<teleop_api::AllowedHost>,
    /// Run the loop thread under SCHED_FIFO at this priority (1-99; Linux, needs root,
    /// CAP_SYS_NICE or an rtprio limit: docs/DEPLOY.md). Sets [realtime] enabled and
    /// priority; the station refuses to start, saying how to grant it, when not permitted.
    #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
    /// Pin the real-time loop thread to this CPU (0-based). Sets [realtime] cpu; needs
    /// --rt-priority or [realtime] enabled.
    #[arg(long, value_name = "CPU")]
    pub rt_cpu: Option<usize>,
}

impl<F: RoleFlags> Cli<F> {
    /// The clap command of role `R`: its name and help texts.
    pub fn command_for<R: Role<Flags = F>>() -> clap::Command {
        let Help {
            about,
            long_about,
            examples,
            flags,
        } = F::HELP;
        let mut cmd = Self::command()
            .name(R::SPEC.program())
            .bin_name(R::SPEC.program())
            .about(about)
            .long_about(format!("{about}\n\n{long_about}"))
            .after_help(examples);
        for &(id, help) in flags {
            cmd = cmd.mut_arg(id, |a| a.help(help));
        }
        let name = R::SPEC.name();
        let certs = format!(
            "Certificate directory: ca.pem, {name}.pem, {name}.key, as `teleop-lab keygen --out \
             DIR` writes them. Overrides [network] cert_dir (default ./certs)"
        );
        let http = format!(
            "Serve the HTTP API (docs/API.md) on this ip:port (port 0: any free port; the log \
             says `http api listening on ADDR`), or `off`. Overrides [http] listen (default \
             {})",
            <<F::File as StationFile>::Http as StationDefaults>::LISTEN
        );
        cmd.mut_arg("certs", |a| a.help(certs))
            .mut_arg("http", |a| a.help(http))
    }

    /// Parses the process's arguments for role `R` (exits on `--help` or an error).
    pub fn parse_for<R: Role<Flags = F>>() -> Self {
        Self::parse_from_for::<R, _, _>(std::env::args_os())
    }

    /// Parses `args` (the program name first) for role `R` (exits on `--help` or an
    /// error).
    pub fn parse_from_for<R, I, T>(args: I) -> Self
    where
        R: Role<Flags = F>,
        I: IntoIterator<Item = T>,
        T: Into<OsString> + Clone,
    {
        Self::try_parse_from_for::<R, _, _>(args).unwrap_or_else(|e| e.exit())
    }

    /// Parses `args` (the program name first) for role `R`.
    pub fn try_parse_from_for<R, I, T>(args: I) -> Result<Self, clap::Error>
    where
        R: Role<Flags = F>,
        I: IntoIterator<Item = T>,
        T: Into<OsString> + Clone,
    {
        let mut matches = Self::command_for::<R>().try_get_matches_from(args)?;
        Self::from_arg_matches_mut(&mut matches)
    }

    /// The configuration: the file (or the defaults) with the flags applied, validated.
    pub fn settings(&self) -> anyhow::Result<F::File> {
        let mut file = match &self.config {
            Some(path) => F::File::load(path)?,
            None => F::File::default(),
        };
        self.role.apply(self.seed, &mut file);
        let keys = file.shared_keys();
        if let Some(dir) = &self.certs {
            *keys.cert_dir = dir.clone();
        }
        if self.allow_readable_keys {
            *keys.allow_readable_keys = true;
        }
        if let Some(mode) = self.mode {
            *keys.mode = mode;
        }
        if let Some(kind) = self.device {
            *keys.device = kind;
        }
        if let Some(path) = &self.record {
            *keys.record = Some(path.clone());
        }
        if let Some(listen) = &self.http {
            listen
                .parse::<teleop_api::HttpListen>()
                .map_err(|e| anyhow::anyhow!("--http: {e}"))?;
            *keys.http_listen = listen.clone();
        }
        keys.http_allowed_origins
            .extend(self.http_allow_origin.iter().cloned());
        keys.http_allowed_hosts
            .extend(self.http_allow_host.iter().cloned());
        if let Some(priority) = self.rt_priority {
            keys.realtime.enabled = true;
            keys.realtime.priority = priority;
        }
        if let Some(cpu) = self.rt_cpu {
            keys.realtime.cpu = Some(cpu);
        }
        if let Some(d) = self.duration_s {
            anyhow::ensure!(
                d.is_finite() && d > 0.0,
                "--duration-s {d}: expected seconds > 0"
            );
        }
        file.validate()?;
        Ok(file)
    }
}

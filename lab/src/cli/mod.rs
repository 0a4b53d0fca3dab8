//! The command line of `teleop-lab`: every subcommand's arguments ([`demo`] and [`soak`] for
//! the live ones), parsed by clap.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use teleop_control::model::Model;
use teleop_netem::Loss;
pub use teleop_netem_relay::cli::{parse_ms, parse_probability, ImpairmentBesidesDelay};

pub mod demo;
pub mod soak;

/// The default `sweep --modes`: all six.
pub const DEFAULT_MODES: &str = "direct,spring,kv,hc,wave,auto";
/// The default `sweep --delays-ms` (one-way, ms): the list plus 300 ms, where the
/// targets are set.
pub const DEFAULT_DELAYS_MS: &str = "0,50,100,200,300,400,800,1200,2000";

/// teleop-lab: the laboratory of the teleop haptic-teleoperation service.
///
/// Offline tools for the environment estimation – force prediction method (model-mediated
/// teleoperation) of the thesis "Predictive Force Feedback in a Teleoperated Robotic Surgical
/// System": estimate contact parameters from a record, measure the prediction error between a
/// master and a slave record, fit the optimal solution, and make synthetic records; run trials
/// of the station cores in virtual time, sweep them over modes, delays and seeds (sharded over
/// many machines if need be) and merge the shards into one report.
///
/// Records are CSV with the header `time_s,x_mm,xdot_mm_s,force_n` (s, mm, mm/s, N; x is the
/// penetration, positive inside the tissue). Bad input exits with status 2 and a message that
/// names the file, line and column.
#[derive(Debug, Parser)]
#[command(name = "teleop-lab", version, about, long_about, after_help = EXAMPLES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

const EXAMPLES: &str = "\
Examples:
  teleop-lab synth --env hc:k=0.08,b=1.5e-4,n=1.6 --seed 1 --out foam.csv
  teleop-lab estimate --input foam.csv --model hc --adaptive --out est.csv
  teleop-lab fit --input foam.csv --model hc
  teleop-lab analyze --slave slave.csv --master master.csv --from-s 10
  teleop-lab export --mcap slave.mcap --out rec
  teleop-lab analyze --slave-mcap slave.mcap --master-mcap master.mcap
  teleop-lab run --mode hc --delay-ms 300 --out runs/hc-300
  teleop-lab sweep --seeds 3 --out sweeps/foam
  teleop-lab merge shards/* --out sweeps/foam
  teleop-lab demo --delay-ms 300 --duration-s 60";

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Estimate the contact parameters of a record with EWRLS (reference mode by default).
    ///
    /// Runs the estimator of docs/ESTIMATION.md sample by sample and writes
    /// `time_s,k,b,n,lambda,e_est_n` (one row per input sample, values after that sample's
    /// update; n is `nan` for kv) to --out or stdout. A summary (final parameters, estimation
    /// RMSE over the gated samples) goes to stderr.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  teleop-lab estimate --input foam.csv --model hc --lambda 0.995\n  teleop-lab estimate --input foam.csv --model hc --adaptive --e-max 0.2 --out est.csv\n  teleop-lab estimate --input foam.csv --model kv --lambda 0.999 --filter-hz 5"
    )]
    Estimate(EstimateArgs),
    /// Prediction error of a master record against a slave record (thesis §4.2.2).
    ///
    /// For each slave sample, finds the most recent master sample (within --lookback-s, 2 s,
    /// before it) at the same position moving the same way, and takes e_pred = F_m − F_s. Prints
    /// `{"prediction_rmse_all_n":…, "matched":…, "unmatched":…, "prediction_rmse_palpation_n":…,
    /// "palpation_matched":…, "palpation_s":[from, to]}` on stdout (all: every slave sample from
    /// --from-s; palpation: those of the phase the master record marks, its `phase` column or
    /// the recorded phase, null when unmarked); --out writes
    /// `time_s,k_m,e_pred_n` (k_m is the 0-based master row, −1 when unmatched). Both records
    /// must be on one clock; extra columns after the first four are ignored. Give either the
    /// two CSVs (--slave, --master) or the two stations' MCAP recordings (--slave-mcap,
    /// --master-mcap): the slave's times are then put on the master's clock with the median
    /// clock offset the master recorded from the heartbeats, and --from-s is master time.
    #[command(allow_negative_numbers = true)]
    Analyze(AnalyzeArgs),
    /// Export a station's MCAP recording (`--record FILE.mcap`) as the record CSV.
    ///
    /// Writes the files `teleop-lab run` writes, with the same columns, time in s on the
    /// station's clock: DIR/master.csv for a master's recording (the raw stylus position, the
    /// predicted force, then rendered_n, energy_mj, blend_hc, fade, mode, phase), DIR/slave.csv
    /// and DIR/params.csv for a slave's (the penetration below the simulated environment's
    /// true surface, the measured force, then target_mm, in_contact, surface_mm, k, b, n,
    /// lambda, e_est_n, confidence, model_version; the estimator's in-contact samples), plus
    /// DIR/clock.csv (the heartbeats' clock samples), DIR/safety.csv (the safety events) and
    /// DIR/manifest.toml (role, git commit, seeds, versions, the configuration). A recording cut short (the
    /// station was killed) is read up to its last complete chunk, with a note on stderr.
    #[command(
        after_help = "Examples:\n  teleop-lab export --mcap master.mcap --out rec\n  teleop-lab export --mcap slave.mcap --out rec"
    )]
    Export(ExportArgs),
    /// Rewrite a killed station's recording as a complete MCAP file.
    ///
    /// A station killed with SIGKILL (or a power loss) leaves its recording without the
    /// summary section and footer, its last chunk half-written: readers that seek to the
    /// summary (the Python `mcap` package's `make_reader`, Foxglove) refuse it. `recover`
    /// copies every schema, channel, message and metadata record up to the last complete chunk
    /// (the recorder completes one at least every 0.5 s) into OUT.mcap, with a summary and
    /// footer, and prints `{"messages":…, "input_complete":…, "stopped_early":…}`.
    #[command(after_help = "Example:\n  teleop-lab recover slave.mcap slave-recovered.mcap")]
    Recover(RecoverArgs),
    /// The optimal solution (thesis §4.2.3): one parameter set fitted to a whole record.
    ///
    /// Fits the in-contact samples (x > 0 mm, F > 0.1 N): kv by linear least squares, hc by
    /// nonlinear least squares in newtons started from the log-linear fit. Prints JSON with k,
    /// b, n, rmse_n, r2 and the number of samples.
    Fit(FitArgs),
    /// Make a synthetic record: the eq. 4.11 trajectory in a given environment.
    ///
    /// x(t) = x0 + 1.2 sin(2π0.6t) + 2.3 sin(2π1.5t) + 1.6 sin(2π2.4t) mm at 200 Hz; the force
    /// of the environment (never negative) plus Gaussian noise, quantised, never negative.
    /// Writes the record CSV that `estimate`, `fit` and `analyze` read.
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  teleop-lab synth --env hc:k=0.08,b=1.5e-4,n=1.6 --seed 1 --out foam.csv\n  teleop-lab synth --env hc:k=0.08,b=1.5e-4,n=1.6 --switch-at-s 30 --to hc:k=0.15,b=2e-4,n=1.3 --seed 2"
    )]
    Synth(SynthArgs),
    /// Run one trial in virtual time: both station cores, the simulated world and netem.
    ///
    /// The master and slave cores that the live stations run are driven from a virtual clock:
    /// an operator palpates (or follows eq. 4.11) on a simulated Phantom Omni, the robot
    /// touches a simulated material through the force sensor, and every message crosses the
    /// impairment model as bytes. Writes DIR/summary.json (identical for the same arguments),
    /// DIR/master.csv, DIR/slave.csv (record format, extra columns after the first four) and
    /// DIR/params.csv (the slave's estimates).
    #[command(
        allow_negative_numbers = true,
        after_help = "Examples:\n  teleop-lab run --mode hc --delay-ms 300 --out runs/hc-300\n  teleop-lab run --mode auto --delay-ms 800 --jitter-ms 20 --loss 5% --env foam-to-tissue --out runs/auto\n  teleop-lab run --mode direct --delay-ms 200 --operator sine --out runs/direct\n  teleop-lab run --mode hc --delay-ms 20 --up-delay-ms 300 --up-gemodel 1%,20% --out runs/asym\n\nThe network is the netem relay's model with the relay's options: --delay-ms (here 300 by\ndefault) and --jitter-ms, --loss (0.01 or 1%), --gemodel, --reorder, --duplicate,\n--rate-kbit, --queue-limit, each with a --down-* (master → slave) and an --up-* form that\noverrides it for one direction (`netem --help`); the same ranges are checked."
    )]
    Run(RunArgs),
    /// Make a private CA and a master and a slave certificate for mutual TLS.
    ///
    /// Writes ca.pem, master.pem, master.key, slave.pem and slave.key into DIR (keys mode
    /// 0600). Each station loads its own certificate and key and the CA, and refuses a peer the
    /// CA did not sign. Certificates name localhost, 127.0.0.1, ::1 and the role; add the
    /// stations' real host names or addresses with --san for a deployment across sites.
    #[command(
        after_help = "Examples:\n  teleop-lab keygen --out certs\n  teleop-lab keygen --out certs --san master.lab.example --san 10.1.2.3 --days 90"
    )]
    Keygen(KeygenArgs),
    /// Run a latency sweep: every mode at every delay over several seeds, with a report.
    ///
    /// Runs the grid env × mode × delay × seed as `teleop-lab run` trials in virtual time,
    /// on --jobs threads, and writes into --out:
    ///
    ///   results.csv  one row per trial (the summary.json figures and wall_ms)
    ///   report.md    targets (met or MISSED), coverage, mean ± std over seeds per
    ///                (env, mode, delay), figures; byte-identical for identical inputs
    ///   *.svg        prediction RMSE and passivity against delay, one line per mode; per
    ///                mode at the swept delay closest to 300 ms (first seed): force–
    ///                indentation, master against slave (thesis Fig. 5.2, 5.5, 5.8, 5.11),
    ///                and force–time; on a switching environment (foam-to-tissue) the hc
    ///                and auto estimates K, B, n and λ over time (Fig. 6.14, 6.15)
    ///   uplink/      with --compare-uplink: the hc trials again with that uplink policy
    ///   sweep.json   the settings, which `teleop-lab merge` checks and uses
    ///   timing.txt   total and per-trial wall time (also printed; not in report.md)
    ///
    /// The trial list is fixed by the settings alone, so --shard K/N runs the same K-th of N
    /// disjoint slices on any machine (trial i belongs to slice i mod N + 1). Run every slice
    /// into its own folder and join them with `teleop-lab merge`: the merged report is the
    /// one the unsharded sweep writes. A progress bar goes to stderr (hidden when stderr is
    /// not a terminal or TELEOP_NO_PROGRESS is set).
    ///
    /// With --live the same grid runs over the real processes in real time (see --live),
    /// one trial after another, with a line per trial; Ctrl-C stops the running trial
    /// cleanly and writes the report of the trials finished so far.
    #[command(verbatim_doc_comment)]
    #[command(allow_negative_numbers = true, after_help = SWEEP_EXAMPLES)]
    Sweep(SweepArgs),
    /// Join the shards of one sweep (`teleop-lab sweep --shard K/N`) into one report.
    ///
    /// Reads results.csv, sweep.json (and uplink/results.csv) from every DIR, checks that they
    /// come from one sweep (the same settings, each trial once), and writes into --out what the
    /// unsharded sweep would have written: results.csv, report.md with the targets judged anew
    /// on all rows, the delay figures, the shards' detail figures, sweep.json and timing.txt
    /// (per-trial wall times from results.csv). Shards missing from the set are named on
    /// stderr, and the report then says how many of the sweep's trials it holds.
    #[command(after_help = MERGE_EXAMPLES)]
    Merge(MergeArgs),
    /// Reproduce the thesis's comparisons in simulation, each table beside the thesis's numbers.
    ///
    /// Runs the filter study (Tables 4.3–4.4), the feedback-mode study (Tables 5.2–5.5,
    /// Fig. 5.13) and the forgetting-factor study (Table 6.3) in virtual time and writes
    /// DIR/thesis.md, a CSV per table and SVG figures.
    #[command(after_help = crate::thesis::cli::THESIS_AFTER_HELP)]
    Thesis(crate::thesis::cli::ThesisArgs),
    /// Start the live stack on this machine: slave-station, the netem relay, master-station.
    ///
    /// Real processes over loopback QUIC with mutual TLS, the relay delaying each direction
    /// by --delay-ms: the quick start. Writes each child's log, endpoints.json (addresses,
    /// PIDs) once all are up and summary.json (prediction RMSE, max force, uplink rate) at
    /// the end; runs --duration-s or until Ctrl-C, which stops every child cleanly.
    #[command(allow_negative_numbers = true, after_help = demo::DEMO_AFTER_HELP)]
    Demo(demo::DemoArgs),
    /// A long live session at a bad network (default 600 s, 300 ms, 5 % loss), watching for
    /// leaks: the children's resident memory (start, after warm-up, end, peak), loop overruns
    /// and datagrams lost, in DIR/soak.json; exits 1 if any child's memory grew by more than
    /// --max-growth-mib after the warm-up, or a child died.
    #[command(
        after_help = "Examples:\n  teleop-lab soak --duration-s 600 --delay-ms 300 --loss 5% --out runs/soak\n  teleop-lab soak --duration-s 60 --mode direct --max-growth-mib 4"
    )]
    Soak(soak::SoakArgs),
}

const SWEEP_EXAMPLES: &str = "\
Examples:
  # The full sweep: 6 modes × 9 delays × 3 seeds = 162 trials on foam.
  teleop-lab sweep --seeds 3 --out sweeps/foam

  # A quick look: two modes, three delays, 15 s trials, both materials.
  teleop-lab sweep --modes hc,direct --delays-ms 0,300,2000 --duration-s 15 \\
      --env foam,tissue --out sweeps/quick

  # Chapter 6: the foam is swapped for tissue mid-trial; plots the estimates and λ over time.
  teleop-lab sweep --modes hc,auto --delays-ms 300 --env foam-to-tissue --out sweeps/switch

  # The same grid live (real processes, real time), beside a lab sweep of it.
  teleop-lab sweep --modes hc,direct --delays-ms 0,100 --duration-s 10 --out sweeps/lab
  teleop-lab sweep --modes hc,direct --delays-ms 0,100 --duration-s 10 --live \\
      --compare-lab sweeps/lab --out sweeps/live

  # Only the uplink swept: the downlink fixed at 20 ms; 5 % bursty loss up, as netem takes it.
  teleop-lab sweep --modes hc,auto --delays-ms 0,300,800 --down-delay-ms 20 \\
      --up-gemodel 1%,20% --out sweeps/uplink-delay

  # The deadband uplink against 200 Hz parameters (judged in the report's targets).
  teleop-lab sweep --modes hc --delays-ms 0,300,2000 --compare-uplink deadband:0.05 \\
      --out sweeps/uplink

Spreading a sweep over machines (--shard K/N, K = 1..N):
  # Slurm array job, e.g. `sbatch --array=1-8 sweep.sh`, where sweep.sh runs
  teleop-lab sweep --seeds 20 --shard ${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT} \\
      --out shards/${SLURM_ARRAY_TASK_ID}
  # (with --array=0-7 the task id is 0-based: use $((SLURM_ARRAY_TASK_ID + 1))/8)
  # Kubernetes indexed Job (JOB_COMPLETION_INDEX is 0-based), completions: 8:
  teleop-lab sweep --seeds 20 --shard $((JOB_COMPLETION_INDEX + 1))/8 \\
      --out /results/shard-$JOB_COMPLETION_INDEX
  # Then, once every slice is done (e.g. sbatch --dependency=afterok:JOBID):
  teleop-lab merge shards/* --out sweeps/foam

The network: --delays-ms is swept in each direction; the relay's options (--jitter-ms,
--loss 0.01 or 1%, --gemodel, --reorder, --duplicate, --rate-kbit, --queue-limit, and each
one's --down-* and --up-* form, including --down-delay-ms and --up-delay-ms) apply to every
trial, with the ranges `netem` checks (see `netem --help`).

Every slice must be run with the same settings (all options but --shard, --jobs, --out).
Bad arguments exit with status 2 and name the value and what was expected.";

const MERGE_EXAMPLES: &str = "\
Examples:
  teleop-lab merge shards/1 shards/2 shards/3 shards/4 --out sweeps/foam
  teleop-lab merge shards/* --out sweeps/foam

Overlapping shards (a trial twice), shards of different sweeps (settings that differ) or
an --out that is one of the shards exit with status 2 and say which.";

/// The force model to estimate or fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// Kelvin-Voigt, F = K x + B ẋ (eq. 4.1)
    Kv,
    /// Hunt-Crossley, F = K xⁿ + B xⁿ ẋ, estimated log-linearised (eq. 4.2–4.3)
    Hc,
}

impl From<ModelArg> for Model {
    fn from(m: ModelArg) -> Model {
        match m {
            ModelArg::Kv => Model::Kv,
            ModelArg::Hc => Model::Hc,
        }
    }
}

/// `teleop-lab estimate`.
#[derive(Debug, Args)]
pub struct EstimateArgs {
    /// The input record (CSV: time_s,x_mm,xdot_mm_s,force_n).
    #[arg(long, value_name = "IN.csv")]
    pub input: PathBuf,
    /// The force model.
    #[arg(long, value_enum)]
    pub model: ModelArg,
    /// Static or adaptive forgetting factor.
    #[command(flatten)]
    pub forgetting: ForgettingArgs,
    /// Adaptive λ: the error in N at which λ reaches λ_min (eq. 6.7).
    #[arg(long, value_name = "N", default_value_t = 0.1, requires = "adaptive")]
    pub e_max: f64,
    /// Adaptive λ: the steepness factor SF (eq. 6.5).
    #[arg(long, default_value_t = 10.0, requires = "adaptive")]
    pub sf: f64,
    /// Adaptive λ: the floor λ_min (eq. 6.8).
    #[arg(long, default_value_t = 0.985, requires = "adaptive")]
    pub lambda_min: f64,
    /// Low-pass x, ẋ and F alike with a first-order Butterworth at this cut-off (Hz) before
    /// estimating. Off by default (reference mode). The sample rate is read from the record.
    #[arg(long, value_name = "HZ")]
    pub filter_hz: Option<f64>,
    /// Turn on the live stations' guards (covariance bound, passivity projection, eq. 2.22a
    /// validity gate). Off by default: the output then no longer follows docs/ESTIMATION.md.
    #[arg(long)]
    pub robust: bool,
    /// Where to write the estimate CSV (default: stdout).
    #[arg(long = "out", alias = "output", value_name = "OUT.csv")]
    pub output: Option<PathBuf>,
}

/// Exactly one of --lambda or --adaptive.
#[derive(Debug, Args)]
#[group(required = true, multiple = false)]
pub struct ForgettingArgs {
    /// A static forgetting factor, 0 < λ ≤ 1 (thesis: 0.999 in ch. 4, 0.995 in ch. 5).
    #[arg(long, value_name = "L")]
    pub lambda: Option<f64>,
    /// Adapt λ to the estimation error (eq. 6.7; chapter 6's best: e_max 0.1 N, SF 10, λ_min 0.985).
    #[arg(long)]
    pub adaptive: bool,
}

/// `teleop-lab analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// The slave record (measured force F_s).
    #[arg(long, value_name = "S.csv")]
    pub slave: Option<PathBuf>,
    /// The master record (predicted force F_m in force_n).
    #[arg(long, value_name = "M.csv")]
    pub master: Option<PathBuf>,
    /// The slave's MCAP recording (instead of --slave).
    #[arg(long, value_name = "S.mcap")]
    pub slave_mcap: Option<PathBuf>,
    /// The master's MCAP recording (instead of --master).
    #[arg(long, value_name = "M.mcap")]
    pub master_mcap: Option<PathBuf>,
    /// Evaluate only slave samples at or after this time (s), e.g. the start of palpation.
    #[arg(long, value_name = "T", default_value_t = f64::NEG_INFINITY, hide_default_value = true)]
    pub from_s: f64,
    /// The session's one-way delay D, ms: score delay-aware, as `teleop-lab run`, `sweep`
    /// and `demo` score their trials — the slave samples of each window shifted by D (the
    /// slave is there D later) and a look-back of max(2 s, 2D + 0.5 s). 0 (the default) is the
    /// reference scoring of docs/ESTIMATION.md.
    #[arg(long = "delay-ms", value_name = "D", default_value_t = 0.0)]
    pub delay_ms: f64,
    /// How far back (s) the search for a matching master sample looks (the look-back L of
    /// docs/ESTIMATION.md): overrides the one `--delay-ms` implies (2 s at 0 ms).
    /// `--window-s` is the old name.
    #[arg(long = "lookback-s", alias = "window-s", value_name = "S")]
    pub lookback_s: Option<f64>,
    /// Where to write `time_s,k_m,e_pred_n`.
    #[arg(long = "out", alias = "output", value_name = "E.csv")]
    pub output: Option<PathBuf>,
}

/// `teleop-lab export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The station's recording (`master-station --record` or `slave-station --record`).
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap: PathBuf,
    /// Output folder (created): DIR/master.csv, or DIR/slave.csv and DIR/params.csv (the
    /// columns `teleop-lab run` writes), DIR/clock.csv, DIR/safety.csv and DIR/manifest.toml.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `teleop-lab recover`.
#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged recording.
    #[arg(value_name = "IN.mcap")]
    pub input: PathBuf,
    /// The complete file to write (replaced if it exists).
    #[arg(value_name = "OUT.mcap")]
    pub output: PathBuf,
}

/// `teleop-lab fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// The input record.
    #[arg(long, value_name = "IN.csv")]
    pub input: PathBuf,
    /// The force model.
    #[arg(long, value_enum)]
    pub model: ModelArg,
}

/// `teleop-lab synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// The environment: `hc:k=…,b=…,n=…` (K N/mm^n, B N·s/mm^(n+1)) or `kv:k=…,b=…` (N/mm, N·s/mm).
    #[arg(long, value_name = "SPEC")]
    pub env: String,
    /// Switch to the --to environment at this time (s), as in chapter 6's foam→tissue swap.
    #[arg(long, value_name = "T", requires = "to")]
    pub switch_at_s: Option<f64>,
    /// The environment after --switch-at-s.
    #[arg(long, value_name = "SPEC", requires = "switch_at_s")]
    pub to: Option<String>,
    /// x0 of eq. 4.11, the mean penetration (mm).
    #[arg(long, value_name = "MM", default_value_t = 4.5)]
    pub x0_mm: f64,
    /// Standard deviation of the Gaussian force noise (N); 0 for none.
    #[arg(long, value_name = "N", default_value_t = 0.02)]
    pub noise_n: f64,
    /// Force quantisation step (N; Table 3.3: 0.0625); 0 for none.
    #[arg(long, value_name = "N", default_value_t = 0.0625)]
    pub quant_n: f64,
    /// Length of the record (s).
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub duration_s: f64,
    /// Sample rate (Hz).
    #[arg(long, value_name = "HZ", default_value_t = 200.0)]
    pub rate_hz: f64,
    /// Seed of the noise (the same seed gives the same file).
    #[arg(long)]
    pub seed: u64,
    /// Where to write the record (default: stdout).
    #[arg(long = "out", alias = "output", value_name = "OUT.csv")]
    pub output: Option<PathBuf>,
}

/// The settings every trial command shares.
#[derive(Debug, Args, Clone)]
pub struct TrialArgs {
    /// The environment: a preset (foam, tissue, foam-to-tissue) or a TOML file.
    #[arg(long, value_name = "NAME|FILE.toml", default_value = "foam")]
    pub env: String,
    /// The operator, the trial's length, the network's jitter and loss, the uplink policy.
    #[command(flatten)]
    pub conditions: Conditions,
}

/// The conditions of a trial besides its environment, mode, delay and seed (`run` and `sweep`).
#[derive(Debug, Args, Clone)]
pub struct Conditions {
    /// The operator: a closed-loop palpating hand, the open-loop eq. 4.11 trajectory, or a hand
    /// that inserts and then holds still at the palpation centre. The RMSE targets are defined
    /// for palpation.
    #[arg(long, value_enum, default_value_t = OperatorArg::Palpation)]
    pub operator: OperatorArg,
    /// Length of each trial, s.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub duration_s: f64,
    /// How the slave sends parameters: `every` sample (200 Hz) or `deadband:R[:MAX_MS]`.
    #[arg(long, value_name = "POLICY", default_value = "every")]
    pub uplink: String,
    /// The network's impairment besides the delay: the `netem` relay's options (`--jitter-ms`,
    /// `--loss 1%`, `--gemodel`, `--reorder`, `--rate-kbit`, …, and each one's `--down-*` and
    /// `--up-*` form), parsed and checked by the relay's own code.
    #[command(flatten)]
    pub netem: ImpairmentBesidesDelay,
}

impl Conditions {
    /// The jitter σ given for each direction, ms ([`general_jitter_ms`]).
    pub fn jitter_ms(&self) -> f64 {
        general_jitter_ms(&self.netem)
    }

    /// The independent loss given for each direction ([`general_loss`]).
    pub fn loss(&self) -> f64 {
        general_loss(&self.netem)
    }
}

/// The jitter σ given for each direction (`--jitter-ms`), ms; 0 when not given.
pub fn general_jitter_ms(netem: &ImpairmentBesidesDelay) -> f64 {
    netem.0.both.jitter_ms.unwrap_or(0.0)
}

/// The independent loss probability given for each direction (`--loss`); 0 when not given
/// or when `--gemodel` gives bursty loss instead.
pub fn general_loss(netem: &ImpairmentBesidesDelay) -> f64 {
    match netem.0.both.loss {
        Some(Loss::Random { probability }) => probability,
        _ => 0.0,
    }
}

/// The operator model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OperatorArg {
    /// Closed-loop hand: insertion to ~2.9 N, palpation strokes, retraction (chapter 5).
    Palpation,
    /// Open-loop eq. 4.11 trajectory (chapter 4).
    Sine,
    /// Closed-loop hand: insertion to ~2.9 N, then still at the palpation centre.
    Hold,
}

/// The feedback mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Direct force feedback, F_m = F_s (eq. 5.1).
    Direct,
    /// Spring adaptor (eq. 5.2–5.3).
    Spring,
    /// Kelvin-Voigt virtual environment (eq. 5.4).
    Kv,
    /// Hunt-Crossley virtual environment (eq. 5.5).
    Hc,
    /// Wave variables.
    Wave,
    /// Hunt-Crossley with wave-variable fallback while the model is not trusted.
    Auto,
}

/// `teleop-lab run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Feedback mode.
    #[arg(long, value_enum, default_value_t = ModeArg::Hc)]
    pub mode: ModeArg,
    /// One-way delay in each direction, ms (the round trip is twice this); --down-delay-ms
    /// and --up-delay-ms override it for one direction.
    #[arg(long, value_name = "MS", default_value_t = 300.0, value_parser = parse_ms)]
    pub delay_ms: f64,
    /// Seed of the trial (operator, sensor noise, network).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Shared trial settings.
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Output folder (created).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `teleop-lab sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Feedback modes, comma-separated: direct, spring, kv, hc, wave, auto.
    #[arg(long, value_name = "LIST", default_value = DEFAULT_MODES)]
    pub modes: String,
    /// One-way delays in each direction, ms, comma-separated (the round trip is twice each).
    #[arg(long, value_name = "LIST", default_value = DEFAULT_DELAYS_MS)]
    pub delays_ms: String,
    /// Seeds per (env, mode, delay): seed-base, seed-base + 1, …, seed-base + N − 1.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seeds: u64,
    /// The first seed.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed_base: u64,
    /// Environments, comma-separated: presets (foam, tissue, foam-to-tissue) or TOML files.
    /// `tissue` is pure Hunt-Crossley (its own RMSE target).
    #[arg(long, value_name = "LIST", default_value = "foam")]
    pub env: String,
    /// The operator, each trial's length, the network's jitter and loss, the uplink policy.
    #[command(flatten)]
    pub conditions: Conditions,
    /// Also run the hc trials with this deadband uplink (`deadband:R[:MAX_MS]`, R a fraction
    /// such as 0.05) into DIR/uplink/, and judge it against --uplink every in the targets
    /// (≥ 90 % fewer packets at ≤ 10 % higher prediction RMSE).
    #[arg(long, value_name = "POLICY")]
    pub compare_uplink: Option<String>,
    /// Trials run at once, on this many threads [default: the available parallelism].
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Run only the K-th of N disjoint slices of the trial list (1 ≤ K ≤ N), e.g. `2/4`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Run every trial live instead of in virtual time: slave-station, the netem relay and
    /// master-station as real processes on loopback, in real time, one trial at a time (each
    /// takes its --duration-s), both stations recording. The rows (same results.csv columns)
    /// come from the recordings through the lab's own metric code; each trial's logs and
    /// recordings stay in DIR/live/<trial>/. Not with --compare-uplink or an --uplink other
    /// than `every` (the stations have no option for them), nor --jobs above 1.
    #[arg(long)]
    pub live: bool,
    /// With --live: a lab sweep's folder whose results.csv rows go beside the live rows in
    /// DIR/lab_vs_live.csv and DIR/lab_vs_live.md, with the live/lab ratio of each figure.
    /// Without it those files use each live trial's virtual-time twin, run in-process.
    #[arg(long, value_name = "LAB_DIR", requires = "live")]
    pub compare_lab: Option<PathBuf>,
    /// With --live: the certificate folder (`teleop-lab keygen --out DIR`). Default: a fresh
    /// set in DIR/certs.
    #[arg(long, value_name = "DIR", requires = "live")]
    pub certs: Option<PathBuf>,
    /// Output folder (created; an earlier sweep's files there are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `teleop-lab merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard folders, each written by `teleop-lab sweep --shard K/N --out DIR`.
    #[arg(value_name = "DIR", required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder (created; an earlier sweep's or merge's files there are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `teleop-lab keygen`.
#[derive(Debug, Args)]
pub struct KeygenArgs {
    /// Output folder (created).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// An extra DNS name or IP address for both certificates (repeatable).
    #[arg(long, value_name = "NAME|IP")]
    pub san: Vec<String>,
    /// Validity of the CA and the certificates, days.
    #[arg(long, default_value_t = 365)]
    pub days: u64,
    /// Overwrite existing files in DIR.
    #[arg(long)]
    pub force: bool,
}

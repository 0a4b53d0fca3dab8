//! One virtual-time trial: the master and slave cores, the simulated world on both sides and the
//! impairment model between them, driven like quinn-proto's test `Pair` — jump to the next
//! wake-up, deliver what is due, tick whoever is due. Every message crosses as bytes through the
//! real codec and the same `netem` model the relay runs.

mod config;
mod harness;
mod lifecycle;
mod metrics;
mod records;

pub use config::{network_path, EnvChoice, TrialConfig};
pub use harness::{run, run_observed, Ticked, TrialOutput};
pub use lifecycle::{run_scenario, Action, MasterTick, Scenario, ScenarioOutput, SlaveTick};
pub use metrics::{
    hold_figures, lab_scoring, master_frame, prediction_over, scoring_json, slave_records,
    slave_records_in, summarize, HoldFigures, HOLD_HIGH_PASS_WINDOW_S,
};
pub use records::{
    params_rows, MasterRow, ParamsRow, Records, SlaveRow, MASTER_HEADER, PARAMS_HEADER,
    SLAVE_HEADER,
};

//! The master station's configuration: validated, with units and defaults in the docs.

use crate::trend::TrendConfig;
use serde::{Deserialize, Serialize};
use teleop_control::ConfigError;
use teleop_wire::validate::WAVE_IMPEDANCE_N_S_MM;
use teleop_wire::Mode;

/// The longest stop ramp, ms: a station that stops takes the force away within this long.
pub const STOP_RAMP_MAX_MS: f64 = 50.0;

/// Everything the master core needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MasterConfig {
    /// Haptic loop rate, Hz (1000).
    pub rate_hz: f64,
    /// The mode at start-up. `hc` until the wave-variable path is passive in closed loop (the
    /// design's default is `auto`; see docs/BENCHMARKS.md, "open problems").
    pub mode: Mode,
    /// Low-pass on the stylus position used for prediction, Hz; `None` = unfiltered. Table 6.2
    /// filters x_m and ẋ_m at 3 Hz; we default x_m to unfiltered because at 1 Hz palpation a
    /// 3 Hz filter lags the position by ~50 ms — ~0.6 mm, or ~0.3 N of prediction error on foam —
    /// while the device's 0.055 mm resolution makes position noise negligible.
    pub filter_x_hz: Option<f64>,
    /// Low-pass on the stylus velocity, Hz (Table 6.2: 3).
    pub filter_xdot_hz: Option<f64>,
    /// Low-pass on the received slave force in `direct` and `spring`, Hz (thesis §5.1.2: 3).
    pub filter_force_hz: Option<f64>,
    /// Device force limit, N (Phantom Omni, Table 3.4: 3.3).
    pub force_max_n: f64,
    /// Largest rate of change of the rendered force, N/s (500 N/s = 0.5 N per ms).
    pub slew_n_per_s: f64,
    /// The slave counts as silent after this long without an upstream datagram, ms.
    pub stale_after_ms: f64,
    /// Once silent, the force fades to zero over this long, ms.
    pub fade_ms: f64,
    /// When the slave is heard again, the force fades back in over this long, ms.
    pub fade_in_ms: f64,
    /// Wave impedance b, N·s/mm (must match the slave's).
    pub wave_b: f64,
    /// The slave's wave-variable period, s (what the first v received counts for; later ones
    /// count for the time between their send stamps, at most four periods).
    pub wave_v_period_s: f64,
    /// How fast the rendered surface may migrate to the estimated one, mm/s (see `render`).
    pub surface_migration_mm_s: f64,
    /// The first contact (`crate::reindex`): when a model arrives with the stylus inside its
    /// surface, render the surface at the stylus and shift the position commands by the
    /// offset, as a clutch does (false: render the estimated surface, the energy tank cuts
    /// what it cannot pay).
    pub reindex: bool,
    /// Largest speed at which the offset closes under a pressed stylus, mm/s.
    pub offset_bleed_mm_s: f64,
    /// The offset closes under the stylus only while the force there is at most this, N.
    pub offset_bleed_force_max_n: f64,
    /// Largest power the offset's closing adds at the stylus, mW.
    pub offset_bleed_power_mw: f64,
    /// Cross-fade between the old and the new mode's force after a switch, ms.
    pub crossfade_ms: f64,
    /// `auto`: largest rate of change of the HC/wave blend weight, 1/s.
    pub blend_rate_per_s: f64,
    /// The energy tank's initial level T₀, mJ (`teleop_control::tank`): what the master may
    /// lend the virtual environment before the rendering's own dissipation has filled the
    /// tank. The port never returns more than T₀ beyond what it absorbed.
    pub tank_initial_mj: f64,
    /// The steepest ramp from the tank's cut to the model's force, N/mm (2: twice the Phantom
    /// Omni's rated z stiffness, Table 3.4; see `teleop_control::tank`).
    pub ramp_n_mm: f64,
    /// The shortest such ramp, mm.
    pub ramp_min_mm: f64,
    /// The device's position resolution, mm (Phantom Omni: 0.055): the tank books the
    /// encoder's quantisation with it.
    pub position_resolution_mm: f64,
    /// Largest damping coefficient rendered (B for KV, B pⁿ for HC), N·s/mm: the estimator's
    /// start-up transient can publish a damping the 1 kHz loop cannot render stably.
    pub damping_max_n_s_mm: f64,
    /// The model's trend (`crate::trend`, beyond the thesis): the time constant over which
    /// the rate of the received model is estimated, s; the rendered model is extrapolated
    /// along it over the round trip and the estimator's lag. 0 = off (the model as sent).
    pub trend_window_s: f64,
    /// The trend: the longest extrapolation horizon, ms.
    pub trend_horizon_max_ms: f64,
    /// The trend: the largest relative softening of the rendered force (a fraction).
    pub trend_soften_max: f64,
    /// The trend: the largest relative stiffening of the rendered force (a fraction). 0 (the
    /// default): only a softening is extrapolated — a stiffening extrapolated over a long
    /// round trip overshoots while the estimate still converges (on `tissue` at 1000 ms,
    /// +7 % palpation RMSE with 0.15; docs/BENCHMARKS.md), and a softer model is free for
    /// the energy tank.
    pub trend_stiffen_max: f64,
    /// The trend: the model is extrapolated only while the slave's mean estimation error is
    /// beyond this, N, of the sign the trend corrects.
    pub trend_dead_band_n: f64,
    /// Spring adaptor cap K_max, N/mm (eq. 5.3: 0.5).
    pub spring_k_max: f64,
    /// Send a position command every this many loop ticks (1 = every tick).
    pub command_every: u32,
    /// Heartbeat (clock sync) interval on the control stream, ms.
    pub heartbeat_ms: f64,
    /// When the station stops ([`MasterCore::handle_shutdown`](crate::MasterCore::handle_shutdown)),
    /// the force ramps linearly to 0 over this long, ms: at most 50, and long enough that the
    /// ramp from `force_max_n` stays within `slew_n_per_s` (6.6 ms at the defaults).
    pub stop_ramp_ms: f64,
}

impl Default for MasterConfig {
    fn default() -> Self {
        MasterConfig {
            rate_hz: 1000.0,
            mode: Mode::Hc,
            filter_x_hz: None,
            filter_xdot_hz: Some(3.0),
            filter_force_hz: Some(3.0),
            force_max_n: 3.3,
            slew_n_per_s: 500.0,
            stale_after_ms: 250.0,
            fade_ms: 50.0,
            fade_in_ms: 200.0,
            wave_b: 0.02,
            wave_v_period_s: 0.005,
            surface_migration_mm_s: 2.0,
            reindex: true,
            offset_bleed_mm_s: 1.5,
            offset_bleed_force_max_n: 1.5,
            offset_bleed_power_mw: 1.0,
            crossfade_ms: 100.0,
            blend_rate_per_s: 2.0,
            tank_initial_mj: 0.02,
            ramp_n_mm: 2.0,
            ramp_min_mm: 0.5,
            position_resolution_mm: 0.055,
            damping_max_n_s_mm: 0.02,
            trend_window_s: 0.5,
            trend_horizon_max_ms: 2000.0,
            trend_soften_max: 0.15,
            trend_stiffen_max: 0.0,
            trend_dead_band_n: 0.01,
            spring_k_max: 0.5,
            command_every: 1,
            heartbeat_ms: 100.0,
            stop_ramp_ms: 20.0,
        }
    }
}

impl MasterConfig {
    /// Checks every value; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let nyquist_hz = self.rate_hz / 2.0;
        #[rustfmt::skip]
        let rate = [
            ("rate_hz", self.rate_hz, self.rate_hz > 0.0 && self.rate_hz <= 20_000.0, "a rate in (0, 20000] Hz"),
        ];
        let cut_offs = [
            ("filter_x_hz", self.filter_x_hz),
            ("filter_xdot_hz", self.filter_xdot_hz),
            ("filter_force_hz", self.filter_force_hz),
        ]
        .into_iter()
        .filter_map(|(name, f)| {
            f.map(|f| {
                (
                    name,
                    f,
                    f > 0.0 && f < nyquist_hz,
                    "a cut-off below rate_hz / 2",
                )
            })
        });
        #[rustfmt::skip]
        let rest = [
            ("force_max_n", self.force_max_n, self.force_max_n > 0.0, "> 0 N"),
            ("slew_n_per_s", self.slew_n_per_s, self.slew_n_per_s > 0.0, "> 0 N/s"),
            ("stale_after_ms", self.stale_after_ms, self.stale_after_ms > 0.0, "> 0 ms"),
            ("fade_ms", self.fade_ms, self.fade_ms > 0.0, "> 0 ms"),
            ("fade_in_ms", self.fade_in_ms, self.fade_in_ms > 0.0, "> 0 ms"),
            ("wave_b", self.wave_b, WAVE_IMPEDANCE_N_S_MM.contains(self.wave_b), "[0.001, 10] N·s/mm"),
            ("wave_v_period_s", self.wave_v_period_s, self.wave_v_period_s > 0.0 && self.wave_v_period_s <= 1.0, "(0, 1] s"),
            ("surface_migration_mm_s", self.surface_migration_mm_s, self.surface_migration_mm_s > 0.0, "> 0 mm/s"),
            ("offset_bleed_mm_s", self.offset_bleed_mm_s, self.offset_bleed_mm_s >= 0.0 && self.offset_bleed_mm_s.is_finite(), "a finite speed >= 0 mm/s"),
            ("offset_bleed_force_max_n", self.offset_bleed_force_max_n, self.offset_bleed_force_max_n >= 0.0 && self.offset_bleed_force_max_n.is_finite(), "a finite force >= 0 N"),
            ("offset_bleed_power_mw", self.offset_bleed_power_mw, self.offset_bleed_power_mw >= 0.0 && self.offset_bleed_power_mw.is_finite(), "a finite power >= 0 mW"),
            ("crossfade_ms", self.crossfade_ms, self.crossfade_ms >= 0.0, ">= 0 ms"),
            ("blend_rate_per_s", self.blend_rate_per_s, self.blend_rate_per_s > 0.0, "> 0 1/s"),
            ("tank_initial_mj", self.tank_initial_mj, self.tank_initial_mj >= 0.0 && self.tank_initial_mj.is_finite(), "a finite level >= 0 mJ"),
            ("ramp_n_mm", self.ramp_n_mm, self.ramp_n_mm > 0.0, "> 0 N/mm"),
            ("ramp_min_mm", self.ramp_min_mm, self.ramp_min_mm > 0.0, "> 0 mm"),
            ("position_resolution_mm", self.position_resolution_mm, self.position_resolution_mm >= 0.0, ">= 0 mm"),
            ("damping_max_n_s_mm", self.damping_max_n_s_mm, self.damping_max_n_s_mm >= 0.0, ">= 0 N·s/mm"),
            ("trend_window_s", self.trend_window_s, self.trend_window_s >= 0.0 && self.trend_window_s <= 60.0, "a time constant in [0, 60] s (0 = off)"),
            ("trend_horizon_max_ms", self.trend_horizon_max_ms, self.trend_horizon_max_ms >= 0.0 && self.trend_horizon_max_ms <= 10_000.0, "a horizon in [0, 10000] ms"),
            ("trend_dead_band_n", self.trend_dead_band_n, self.trend_dead_band_n >= 0.0 && self.trend_dead_band_n.is_finite(), "a finite error >= 0 N"),
            ("trend_soften_max", self.trend_soften_max, self.trend_soften_max >= 0.0 && self.trend_soften_max < 1.0, "a fraction in [0, 1)"),
            ("trend_stiffen_max", self.trend_stiffen_max, self.trend_stiffen_max >= 0.0 && self.trend_stiffen_max <= 1.0, "a fraction in [0, 1]"),
            ("spring_k_max", self.spring_k_max, self.spring_k_max >= 0.0, ">= 0 N/mm"),
            ("command_every", f64::from(self.command_every), self.command_every >= 1, ">= 1"),
            ("heartbeat_ms", self.heartbeat_ms, self.heartbeat_ms > 0.0, "> 0 ms"),
            ("stop_ramp_ms", self.stop_ramp_ms, self.stop_ramp_ms > 0.0 && self.stop_ramp_ms <= STOP_RAMP_MAX_MS, "a ramp in (0, 50] ms"),
            ("stop_ramp_ms", self.stop_ramp_ms, self.slew_n_per_s * self.stop_ramp_ms / 1000.0 >= self.force_max_n, "at least force_max_n / slew_n_per_s, so that the stop ramp keeps within the slew limit"),
        ];
        for (name, value, ok, expected) in rate.into_iter().chain(cut_offs).chain(rest) {
            ConfigError::check(name, value, ok, expected)?;
        }
        Ok(())
    }

    /// The trend's settings (`crate::trend`), `None` when it is off.
    pub fn trend(&self) -> Option<TrendConfig> {
        (self.trend_window_s > 0.0).then(|| TrendConfig {
            window_s: self.trend_window_s,
            horizon_max_s: self.trend_horizon_max_ms / 1000.0,
            soften_max: self.trend_soften_max,
            stiffen_max: self.trend_stiffen_max,
            dead_band_n: self.trend_dead_band_n,
        })
    }
}

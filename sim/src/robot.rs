//! The surgical slave along its tool axis (the linear Z-extension stage, 1 DOF): the cascaded
//! position/velocity controller of thesis §3.3.1 (Fig. 3.4, Table 3.5) over a rigid
//! motor/mechanism model.
//!
//! ## Controller (thesis §3.3.1, Table 3.5)
//! - Position loop, P: `v_ref = K_pp (x_cmd − x)`, `K_pp = 6` 1/s, then clamped to the stage's
//!   speed limit ±92 mm/s (Table 3.1, "constrained in software"). A velocity command
//!   `v_cmd` ([`SlaveRobot::step_velocity`]) enters the velocity loop directly,
//!   `v_ref = v_cmd + K_pp (x_cmd − x)`: the velocity loop tracks it at its own bandwidth
//!   (22 Hz, below) and the position loop only corrects what it missed.
//! - Velocity loop, PI: `u = K_vp (v_ref − ẋ) + K_vi ∫(v_ref − ẋ) dt`, `K_vp = 280`, `K_vi = 1400`.
//!
//! The EPOS2 gains are in drive units the thesis does not give. Here the velocity loop's output
//! `u` is taken as the actuator force at the tool in N, which puts `K_vp` in N·s/mm and `K_vi`
//! in N/mm; the plant's mass and friction are the effective (gear-reflected) values in the same
//! units. The 10 kHz current loop is taken as ideal (force = command).
//!
//! ## Plant: `m ẍ = u − c ẋ − F_env`
//! `F_env` is the environment contact force in N (positive, pushing the tool back out).
//! Defaults `m = 2.0` N·s²/mm, `c = 10` N·s/mm, chosen so that the closed loop shows the
//! thesis's figures (§3.3.1: ~1 Hz bandwidth, no overshoot on a 2 mm step, rise ≈ 0.35 s):
//! - With these values the plant/velocity-loop polynomial `m s² + (c + K_vp) s + K_vi` has a root
//!   at `s = −5` rad/s, exactly the PI zero `K_vi/K_vp = 5` rad/s (50 − 1450 + 1400 = 0). The zero
//!   cancels that pole and the velocity loop becomes first-order, `ẋ/v_ref = 140/(s + 140)`
//!   (22 Hz): a velocity step never overshoots, so the 92 mm/s limit holds on the actual speed.
//! - The position loop is then `x/x_cmd = 840/(s² + 140 s + 840)`, real poles at −6.29 and
//!   −133.7 rad/s: no overshoot, 10–90 % rise 0.351 s, −3 dB at ≈ 0.995 Hz (−3.02 dB at 1 Hz),
//!   as measured by the tests below with 1 kHz steps. The dominant pole −6.29 ≈ K_pp explains the thesis's remark that a larger K_pp
//!   would shorten the rise time.
//! - The 14 Hz structural mode (Table 3.2) is not modelled: the thesis sets the gains so that
//!   it is not excited.
//! - The loop is stiff against contact forces (`K_vi` integrates any force away): a 3 N contact
//!   moves the tool by well under 0.01 mm, as the thesis's "extremely stiff" mechanism.
//!
//! The controller and plant are evaluated together at the internal sub-step (default 0.1 ms,
//! i.e. the continuous-time cascade; the thesis's 200 Hz outer loops add < 5 ms of lag, far below
//! its 200–400 ms position-forward delay). `x_cmd` and `F_env` are held over each call.

use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, ConfigError};

/// Parameters of the slave axis. Defaults are the thesis's gains and the plant chosen above.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Position-loop gain K_pp in 1/s (Table 3.5: 6).
    pub k_pp: f64,
    /// Velocity-loop proportional gain K_vp in N·s/mm (Table 3.5: 280).
    pub k_vp: f64,
    /// Velocity-loop integral gain K_vi in N/mm (Table 3.5: 1400).
    pub k_vi: f64,
    /// Effective moving mass m in N·s²/mm (default 2.0; see the module doc).
    pub mass_n_s2_mm: f64,
    /// Viscous friction c in N·s/mm (default 10; see the module doc).
    pub friction_n_s_mm: f64,
    /// Speed limit on the velocity reference in mm/s (Table 3.1: 92).
    pub v_max_mm_s: f64,
    /// Internal integration step in s (default 1e-4, 10 kHz).
    pub substep_s: f64,
    /// Initial tool position in mm (default 0).
    pub x0_mm: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            k_pp: 6.0,
            k_vp: 280.0,
            k_vi: 1400.0,
            mass_n_s2_mm: 2.0,
            friction_n_s_mm: 10.0,
            v_max_mm_s: 92.0,
            substep_s: 1e-4,
            x0_mm: 0.0,
        }
    }
}

impl RobotConfig {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("robot.k_pp", self.k_pp)?;
        positive("robot.k_vp", self.k_vp)?;
        crate::error::non_negative("robot.k_vi", self.k_vi)?;
        positive("robot.mass_n_s2_mm", self.mass_n_s2_mm)?;
        crate::error::non_negative("robot.friction_n_s_mm", self.friction_n_s_mm)?;
        positive("robot.v_max_mm_s", self.v_max_mm_s)?;
        crate::error::in_range("robot.substep_s", self.substep_s, 1e-6, 1e-2)?;
        finite("robot.x0_mm", self.x0_mm)
    }
}

/// The slave's state after a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// Tool position along its axis in mm (positive into the environment).
    pub x_mm: f64,
    /// Tool velocity in mm/s.
    pub xdot_mm_s: f64,
    /// The (speed-limited) velocity reference of the position loop in mm/s.
    pub v_ref_mm_s: f64,
}

/// The slave axis: cascaded P/PI controller over `m ẍ = u − c ẋ − F_env`. Deterministic.
#[derive(Debug, Clone)]
pub struct SlaveRobot {
    cfg: RobotConfig,
    x_mm: f64,
    xdot_mm_s: f64,
    /// ∫(v_ref − ẋ) dt in mm.
    integral_mm: f64,
    v_ref_mm_s: f64,
    last_cmd_mm: f64,
    /// The last call's split: (dt_s, sub-steps, sub-step length in s). The physics calls
    /// with one dt 600 000 times a trial; the split is computed once.
    split: (f64, usize, f64),
    /// 1 / m: a multiplication per sub-step instead of a division (exact for the default
    /// m = 2, a power of two).
    inv_mass: f64,
}

impl SlaveRobot {
    /// A robot at rest at `cfg.x0_mm`.
    pub fn new(cfg: RobotConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(SlaveRobot {
            cfg,
            x_mm: cfg.x0_mm,
            xdot_mm_s: 0.0,
            integral_mm: 0.0,
            v_ref_mm_s: 0.0,
            last_cmd_mm: cfg.x0_mm,
            split: (f64::NAN, 0, 0.0),
            inv_mass: 1.0 / cfg.mass_n_s2_mm,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RobotConfig {
        &self.cfg
    }

    /// The current state.
    pub fn state(&self) -> RobotState {
        RobotState {
            x_mm: self.x_mm,
            xdot_mm_s: self.xdot_mm_s,
            v_ref_mm_s: self.v_ref_mm_s,
        }
    }

    /// Advance `dt_s` seconds with the position command `x_cmd_mm` (mm) and the environment
    /// contact force `f_env_n` (N, positive pushing the tool back) held over the interval.
    ///
    /// The interval is split into `ceil(dt_s / substep_s)` equal sub-steps (semi-implicit Euler).
    /// A non-finite command holds the last finite one; a non-finite force counts as 0;
    /// `dt_s <= 0` (or non-finite) leaves the state unchanged.
    pub fn step(&mut self, dt_s: f64, x_cmd_mm: f64, f_env_n: f64) -> RobotState {
        self.step_velocity(dt_s, x_cmd_mm, 0.0, f_env_n)
    }

    /// [`SlaveRobot::step`] with a velocity command `v_cmd_mm_s` (mm/s) added to the position
    /// loop's output, ahead of the speed limit: `v_ref = v_cmd + K_pp (x_cmd − x)`. A
    /// non-finite velocity command counts as 0.
    pub fn step_velocity(
        &mut self,
        dt_s: f64,
        x_cmd_mm: f64,
        v_cmd_mm_s: f64,
        f_env_n: f64,
    ) -> RobotState {
        let v_cmd = if v_cmd_mm_s.is_finite() {
            v_cmd_mm_s
        } else {
            0.0
        };
        if x_cmd_mm.is_finite() {
            self.last_cmd_mm = x_cmd_mm;
        }
        let x_cmd = self.last_cmd_mm;
        let f_env = if f_env_n.is_finite() { f_env_n } else { 0.0 };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return self.state();
        }
        if dt_s != self.split.0 {
            let n = (dt_s / self.cfg.substep_s).ceil().max(1.0) as usize;
            self.split = (dt_s, n, dt_s / n as f64);
        }
        let (_, n, h) = self.split;
        let c = &self.cfg;
        for _ in 0..n {
            // Position loop (P) with the speed limit on its output.
            let v_ref = (c.k_pp * (x_cmd - self.x_mm) + v_cmd).clamp(-c.v_max_mm_s, c.v_max_mm_s);
            // Velocity loop (PI).
            let e_v = v_ref - self.xdot_mm_s;
            self.integral_mm += e_v * h;
            let u = c.k_vp * e_v + c.k_vi * self.integral_mm;
            // Plant.
            let xddot = (u - c.friction_n_s_mm * self.xdot_mm_s - f_env) * self.inv_mass;
            self.xdot_mm_s += xddot * h;
            self.x_mm += self.xdot_mm_s * h;
            self.v_ref_mm_s = v_ref;
        }
        self.state()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.001;

    /// Run `secs` of a command function at 1 kHz; returns (t, x, xdot) per step.
    fn run(cmd: impl Fn(f64) -> f64, secs: f64, f_env: f64) -> Vec<(f64, f64, f64)> {
        let mut r = SlaveRobot::new(RobotConfig::default()).unwrap();
        let n = (secs / DT).round() as usize;
        (0..n)
            .map(|i| {
                let t = i as f64 * DT;
                let s = r.step(DT, cmd(t), f_env);
                (t + DT, s.x_mm, s.xdot_mm_s)
            })
            .collect()
    }

    fn crossing(rec: &[(f64, f64, f64)], level: f64) -> f64 {
        rec.iter().find(|r| r.1 >= level).expect("never crossed").0
    }

    #[test]
    fn two_mm_step_has_no_overshoot_and_a_0_35_s_rise() {
        let rec = run(|_| 2.0, 3.0, 0.0);
        let peak = rec.iter().map(|r| r.1).fold(f64::MIN, f64::max);
        assert!(peak <= 2.0 + 1e-6, "overshoot: peak {peak}");
        let rise = crossing(&rec, 1.8) - crossing(&rec, 0.2);
        assert!((0.3..=0.4).contains(&rise), "rise {rise}");
        assert!((rec.last().unwrap().1 - 2.0).abs() < 1e-3);
    }

    /// Steady-state gain of the response to a unit sine at `f_hz`, in dB.
    fn gain_db(f_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let settle = 3.0;
        let secs = settle + 3.0 / f_hz;
        let rec = run(|t| (w * t).sin(), secs, 0.0);
        let tail = rec.iter().filter(|r| r.0 > settle);
        let (lo, hi) = tail.fold((f64::MAX, f64::MIN), |(lo, hi), r| {
            (lo.min(r.1), hi.max(r.1))
        });
        20.0 * ((hi - lo) / 2.0).log10()
    }

    #[test]
    fn minus_3_db_bandwidth_is_about_1_hz() {
        // Bisection on the measured gain between 0.5 and 2 Hz.
        let (mut lo, mut hi) = (0.5, 2.0);
        assert!(gain_db(lo) > -3.0 && gain_db(hi) < -3.0);
        for _ in 0..7 {
            let mid = 0.5 * (lo + hi);
            if gain_db(mid) > -3.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let f3 = 0.5 * (lo + hi);
        assert!((0.8..=1.2).contains(&f3), "-3 dB at {f3} Hz");
        // The thesis's own check: a 1 Hz sine comes out at about 0.707 of its amplitude.
        let g1 = gain_db(1.0);
        assert!((-3.5..=-2.5).contains(&g1), "1 Hz gain {g1} dB");
    }

    #[test]
    fn speed_limit_holds_on_a_large_step() {
        let rec = run(|_| 50.0, 1.5, 0.0);
        let vmax = rec.iter().map(|r| r.2.abs()).fold(0.0, f64::max);
        assert!(vmax <= 92.0 * 1.001, "speed {vmax}");
        assert!(vmax > 90.0, "the limit should be reached: {vmax}");
        // Moving back down too.
        let mut r = SlaveRobot::new(RobotConfig {
            x0_mm: 50.0,
            ..Default::default()
        })
        .unwrap();
        for _ in 0..1500 {
            let s = r.step(DT, 0.0, 0.0);
            assert!(s.xdot_mm_s >= -92.0 * 1.001 && s.v_ref_mm_s >= -92.0);
        }
    }

    #[test]
    fn contact_force_is_rejected_by_the_integral() {
        let rec = run(|_| 5.0, 3.0, 3.0);
        let max_dev = rec
            .iter()
            .filter(|r| r.0 > 1.5)
            .map(|r| (r.1 - 5.0).abs())
            .fold(0.0, f64::max);
        assert!(max_dev < 0.01, "{max_dev}");
        // A force step on a robot at rest moves it by a few µm only.
        let mut r = SlaveRobot::new(RobotConfig::default()).unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..1000 {
            worst = worst.max(r.step(DT, 0.0, 3.0).x_mm.abs());
        }
        assert!(worst < 0.01, "{worst}");
    }

    #[test]
    fn deterministic_and_step_size_independent() {
        let a = run(|t| 3.0 * (t * 4.0).sin(), 2.0, 1.0);
        let b = run(|t| 3.0 * (t * 4.0).sin(), 2.0, 1.0);
        assert_eq!(a, b);
        // 5 ms steps (200 Hz, the slave rate) vs 1 ms steps with the same held command.
        let mut r1 = SlaveRobot::new(RobotConfig::default()).unwrap();
        let mut r5 = SlaveRobot::new(RobotConfig::default()).unwrap();
        for k in 0..400 {
            let s5 = r5.step(0.005, 2.0, 0.0);
            let mut s1 = r1.state();
            for _ in 0..5 {
                s1 = r1.step(0.001, 2.0, 0.0);
            }
            if k % 50 == 0 {
                assert!((s1.x_mm - s5.x_mm).abs() < 1e-9, "{s1:?} {s5:?}");
            }
        }
    }

    #[test]
    fn a_velocity_command_is_tracked_by_the_velocity_loop() {
        // A ramp target at 20 mm/s: through the position loop alone the tool lags by
        // v / K_pp = 3.3 mm; with the ramp's velocity commanded too, by far less.
        let (v, secs) = (20.0, 1.0);
        let mut p = SlaveRobot::new(RobotConfig::default()).unwrap();
        let mut f = SlaveRobot::new(RobotConfig::default()).unwrap();
        let n = (secs / DT).round() as usize;
        let (mut lag_p, mut lag_f) = (0.0, 0.0);
        for i in 1..=n {
            let x_cmd = v * i as f64 * DT;
            lag_p = x_cmd - p.step(DT, x_cmd, 0.0).x_mm;
            lag_f = x_cmd - f.step_velocity(DT, x_cmd, v, 0.0).x_mm;
        }
        assert!((lag_p - v / 6.0).abs() < 0.2, "{lag_p}");
        assert!(lag_f.abs() < 0.05, "{lag_f}");
        assert!((f.state().xdot_mm_s - v).abs() < 0.1);
        // The speed limit holds on the sum; a zero velocity command is `step`.
        let mut r = SlaveRobot::new(RobotConfig::default()).unwrap();
        for _ in 0..500 {
            assert!(r.step_velocity(DT, 0.0, 500.0, 0.0).v_ref_mm_s <= 92.0);
        }
        let mut a = SlaveRobot::new(RobotConfig::default()).unwrap();
        let mut b = SlaveRobot::new(RobotConfig::default()).unwrap();
        for i in 0..300 {
            let x = (i as f64 * 0.01).sin();
            assert_eq!(a.step(DT, x, 0.5), b.step_velocity(DT, x, 0.0, 0.5));
        }
    }

    #[test]
    fn bad_inputs_are_held_or_rejected() {
        let mut r = SlaveRobot::new(RobotConfig::default()).unwrap();
        r.step(0.01, 1.0, 0.0);
        let s = r.step(0.0, 5.0, 0.0);
        assert_eq!(s, r.state());
        let s = r.step(0.01, f64::NAN, f64::INFINITY);
        assert!(s.x_mm.is_finite() && s.xdot_mm_s.is_finite());
        let err = SlaveRobot::new(RobotConfig {
            mass_n_s2_mm: -1.0,
            ..Default::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("robot.mass_n_s2_mm"), "{err}");
    }
}

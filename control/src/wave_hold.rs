//! Passive sampling of a received wave variable: a box average of what arrived since the
//! last tick, held while nothing arrives, never passing on more wave energy than arrived.
//!
//! A wave variable w (√mW, `crate::wave`) carries the power w²/2 (mW): a sample sent for a
//! period Δt_send carries w² Δt_send / 2 (mJ). The receiver runs at its own rate, so it must
//! resample: "newest wins" drops samples when two arrive in one tick and repeats one when a
//! tick has none, and a repeated sample is energy the sender never sent (Niemeyer & Slotine
//! 2004: the sampling and holding of wave variables must not generate energy). Here:
//!
//! - [`WaveHold::push`]: a sample arrived, stamped with the sender's clock; it counts for the
//!   sender's period since the previous sample (at most `max_period_s`, so that a gap after a
//!   lost sample credits at most that much);
//! - [`WaveHold::take`]: the value for a receiver tick of `dt_s` — the time-weighted mean of
//!   the samples since the last tick (a box average: by Jensen its energy never exceeds
//!   theirs), or the last value held when none arrived — limited so that the energy passed on
//!   never exceeds the energy received: Σ w_out² dt / 2 ≤ Σ w_in² Δt_send / 2 at every tick.
//!
//! A tick finds less energy than the held value would pass on only when samples are late or
//! lost; the value then shrinks towards 0 (a silent channel carries no power).

/// The energy-preserving box-average hold of one received wave variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveHold {
    nominal_period_s: f64,
    max_period_s: f64,
    /// The sender's stamp of the newest sample, µs.
    last_sent_us: Option<u64>,
    /// Σ w Δt_send and Σ Δt_send of the samples since the last tick.
    sum: f64,
    span_s: f64,
    /// The value held since the last tick that had samples.
    held: f64,
    /// Wave energy received and not yet passed on, mJ.
    credit_mj: f64,
}

impl WaveHold {
    /// A hold for samples sent every `nominal_period_s` (the first sample's period), each
    /// counted for at most `max_period_s`.
    pub fn new(nominal_period_s: f64, max_period_s: f64) -> Self {
        let nominal = nominal_period_s.max(0.0);
        WaveHold {
            nominal_period_s: nominal,
            max_period_s: max_period_s.max(nominal),
            last_sent_us: None,
            sum: 0.0,
            span_s: 0.0,
            held: 0.0,
            credit_mj: 0.0,
        }
    }

    /// A sample `w` arrived, sent at `sent_us` on the sender's clock (µs). Non-finite samples
    /// are ignored.
    pub fn push(&mut self, sent_us: u64, w: f64) {
        if !w.is_finite() {
            return;
        }
        let period_s = match self.last_sent_us {
            Some(t) => (sent_us.saturating_sub(t) as f64 * 1e-6).min(self.max_period_s),
            None => self.nominal_period_s,
        };
        self.last_sent_us = Some(sent_us);
        self.sum += w * period_s;
        self.span_s += period_s;
        self.credit_mj += 0.5 * w * w * period_s;
    }

    /// The value for a tick of `dt_s` seconds (see the module doc).
    pub fn take(&mut self, dt_s: f64) -> f64 {
        if self.span_s > 0.0 {
            self.held = self.sum / self.span_s;
        }
        self.sum = 0.0;
        self.span_s = 0.0;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return 0.0;
        }
        let need_mj = 0.5 * self.held * self.held * dt_s;
        let out = if need_mj <= self.credit_mj {
            self.held
        } else {
            self.held.signum() * (2.0 * self.credit_mj.max(0.0) / dt_s).sqrt()
        };
        self.credit_mj = (self.credit_mj - 0.5 * out * out * dt_s).max(0.0);
        out
    }

    /// Wave energy received and not yet passed on, mJ.
    pub fn credit_mj(&self) -> f64 {
        self.credit_mj
    }

    /// Forgets everything (a new session: the old sender's stamps mean nothing now).
    pub fn reset(&mut self) {
        *self = WaveHold::new(self.nominal_period_s, self.max_period_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_stream_passes_through_unchanged() {
        // 1 kHz in, 200 Hz out: the mean of each five; 200 Hz in, 1 kHz out: each held five.
        let mut h = WaveHold::new(1e-3, 10e-3);
        for k in 0..5u64 {
            h.push(k * 1000, 2.0 + k as f64);
        }
        assert!((h.take(5e-3) - 4.0).abs() < 1e-12);
        let mut h = WaveHold::new(5e-3, 10e-3);
        h.push(0, -3.0);
        for _ in 0..5 {
            assert!((h.take(1e-3) + 3.0).abs() < 1e-9);
        }
    }

    #[test]
    fn a_silent_channel_passes_on_no_more_than_it_received() {
        let mut h = WaveHold::new(5e-3, 10e-3);
        h.push(0, 4.0);
        let received = 0.5 * 16.0 * 5e-3;
        let mut passed = 0.0;
        let mut last = f64::MAX;
        for _ in 0..50 {
            let w = h.take(1e-3);
            passed += 0.5 * w * w * 1e-3;
            assert!(w.abs() <= last + 1e-12, "the held value only shrinks");
            last = w.abs();
        }
        assert!(passed <= received * (1.0 + 1e-12), "{passed} > {received}");
        assert!(last < 1e-6, "nothing left to pass on: {last}");
        // Newest wins would have passed on ten times what arrived.
        assert!(0.5 * 16.0 * 50e-3 > 9.0 * received);
    }

    #[test]
    fn a_burst_is_averaged_and_a_gap_credits_at_most_max_period() {
        let mut h = WaveHold::new(5e-3, 10e-3);
        h.push(0, 1.0);
        assert!((h.take(5e-3) - 1.0).abs() < 1e-12);
        // Two in one tick (jitter): their mean, not the newest.
        h.push(5_000, 2.0);
        h.push(10_000, 4.0);
        assert!((h.take(5e-3) - 3.0).abs() < 1e-12);
        // A sample after a 1 s gap counts for 10 ms only.
        let before = h.credit_mj();
        h.push(1_010_000, 1.0);
        assert!((h.credit_mj() - before - 0.5 * 10e-3).abs() < 1e-15);
        h.reset();
        assert_eq!(h.take(5e-3), 0.0);
    }
}

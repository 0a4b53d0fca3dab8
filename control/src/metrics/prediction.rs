//! The prediction error (thesis §4.2.2, eq. 4.9–4.10), exactly as `docs/ESTIMATION.md` fixes it.
//!
//! For each slave sample i, the master record is searched backwards in time from t_s[i] for the
//! most recent moment the master passed through the slave's position moving the same way; the
//! prediction error is the master's (predicted) force there minus the slave's measured force.

use super::rmse;
use crate::record::Record;

/// How far back the search looks, in s (`docs/ESTIMATION.md`: 2.0 s).
pub const DEFAULT_WINDOW_S: f64 = 2.0;

/// The margin of the delay-aware look-back beyond the round trip, s (see [`Scoring`]).
pub const DELAY_AWARE_MARGIN_S: f64 = 0.5;

/// Which slave samples of a window are scored, and how far back the search looks.
///
/// The reference ([`Scoring::REFERENCE`], `docs/ESTIMATION.md`) scores the slave samples of the
/// window itself and looks back 2 s. Over a link with a one-way delay D the slave is where the
/// master was D earlier (position commands travel D), so the samples that show the window's
/// motion are those of the window shifted by D; and the master's matching crossing lies D plus
/// the slave servo's lag back, so a fixed 2-s look-back leaves samples unmatched once D nears
/// a second. [`Scoring::delay_aware`] shifts by D and looks back max(2 s, 2D + 0.5 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scoring {
    /// How far the slave samples scored lie after the window, s.
    pub shift_s: f64,
    /// The look-back L of the search, s.
    pub lookback_s: f64,
}

impl Scoring {
    /// The reference: the window's own slave samples, L = 2 s.
    pub const REFERENCE: Scoring = Scoring {
        shift_s: 0.0,
        lookback_s: DEFAULT_WINDOW_S,
    };

    /// For a one-way delay of `one_way_delay_s` (s; each direction): the window shifted by D,
    /// L = max(2 s, 2D + 0.5 s). At D = 0 it is the reference; a non-finite or negative D
    /// counts as 0.
    pub fn delay_aware(one_way_delay_s: f64) -> Scoring {
        let d = if one_way_delay_s.is_finite() {
            one_way_delay_s.max(0.0)
        } else {
            0.0
        };
        Scoring {
            shift_s: d,
            lookback_s: DEFAULT_WINDOW_S.max(2.0 * d + DELAY_AWARE_MARGIN_S),
        }
    }

    /// The window of slave times scored for the master window `(from_s, to_s)`.
    pub fn slave_window(&self, (from_s, to_s): (f64, f64)) -> (f64, f64) {
        (from_s + self.shift_s, to_s + self.shift_s)
    }
}

/// An offset step larger than this between two master samples, mm, is a re-index of the
/// position offset, not its bleed (the bleed moves it at ≤ a few mm/s: micrometres per tick).
pub const REINDEX_STEP_MM: f64 = 0.05;

/// A master record in the *tissue frame*: each position less the master's position offset at
/// that sample (the stylus at x is at the tissue depth x − offset), with the samples at which
/// the offset was re-indexed as [`prediction_error_with_breaks`]'s breaks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TissueFrame {
    /// The records, x in the tissue frame.
    pub records: Vec<Record>,
    /// Sorted indices j where the offset stepped by more than [`REINDEX_STEP_MM`] since j − 1.
    pub breaks: Vec<usize>,
}

impl TissueFrame {
    /// From master records in the master's frame, each with its position offset, mm.
    pub fn new(master: impl IntoIterator<Item = (Record, f64)>) -> Self {
        let mut out = TissueFrame::default();
        let mut last: Option<f64> = None;
        for (mut r, offset_mm) in master {
            if last.is_some_and(|o| (offset_mm - o).abs() > REINDEX_STEP_MM) {
                out.breaks.push(out.records.len());
            }
            last = Some(offset_mm);
            r.x_mm -= offset_mm;
            out.records.push(r);
        }
        out
    }

    /// The prediction error of `slave` against this record ([`prediction_error_with_breaks`]).
    pub fn prediction_error(
        &self,
        slave: &[Record],
        from_s: f64,
        window_s: f64,
    ) -> PredictionError {
        prediction_error_with_breaks(slave, &self.records, &self.breaks, from_s, window_s)
    }
}

/// sgn with sgn(0) = 0 (and NaN mapped to 0, though validated records hold none).
#[inline]
fn sgn(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// The prediction error at one slave sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictionPoint {
    /// The slave sample's time, s.
    pub time_s: f64,
    /// k_m: the 0-based master row index matched, or `None`.
    pub k_m: Option<usize>,
    /// e_pred = F_m[k_m] − F_s[i] in N (eq. 4.9); NaN when unmatched.
    pub e_pred_n: f64,
}

/// The prediction error over a record.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionError {
    /// One point per evaluated slave sample.
    pub points: Vec<PredictionPoint>,
    /// RMSE of e_pred over matched samples, N (NaN when none matched).
    pub rmse_n: f64,
    /// Mean of e_pred over the same samples, N (NaN when none matched): the signed bias, > 0
    /// when the master renders stiffer than the slave measures.
    pub bias_n: f64,
    /// Number of matched slave samples.
    pub matched: usize,
    /// Number of slave samples with no match.
    pub unmatched: usize,
}

/// Finds k_m for slave sample `s` among master rows `[lo, hi]` (all candidates), scanning the
/// pairs (j−1, j) backwards from j = hi (eq. 4.10); the search ends at a pair whose j is in
/// `breaks` (sorted): no crossing, and what lies before it was under another mapping.
#[inline]
fn match_one(
    master: &[Record],
    breaks: &[usize],
    lo: usize,
    hi: usize,
    s: &Record,
) -> Option<usize> {
    let want = sgn(s.xdot_mm_s);
    let mut j = hi;
    while j > lo {
        let (a, b) = (&master[j - 1], &master[j]);
        let da = a.x_mm - s.x_mm;
        let db = b.x_mm - s.x_mm;
        if !breaks.is_empty() && breaks.binary_search(&j).is_ok() {
            return None;
        }
        if da * db <= 0.0 {
            // Brackets x_s: pick the closer endpoint, j on a tie.
            let pick = if da.abs() < db.abs() { j - 1 } else { j };
            if sgn(master[pick].xdot_mm_s) == want {
                return Some(pick);
            }
        }
        j -= 1;
    }
    None
}

/// The prediction error of `slave` against `master` (both sorted by time, on one clock), for
/// the slave samples at or after `from_s`, searching back `window_s` seconds: the reference
/// (docs/ESTIMATION.md).
pub fn prediction_error(
    slave: &[Record],
    master: &[Record],
    from_s: f64,
    window_s: f64,
) -> PredictionError {
    prediction_error_with_breaks(slave, master, &[], from_s, window_s)
}

/// [`prediction_error`] against a master record with `breaks`: the sorted indices j at which
/// the record jumps, as a master record in the tissue frame does where its position offset
/// was re-indexed ([`TissueFrame`]). The search looks back no further than the newest break
/// before the slave sample: the pair (j−1, j) is no crossing (the master never passed
/// through the depths between), and the crossings before it were made under the old
/// master–slave mapping (with a quantised stylus velocity the reference search would
/// otherwise fall back to the approach before the first contact, which passed through the
/// same depths with no model). With no breaks, the reference.
pub fn prediction_error_with_breaks(
    slave: &[Record],
    master: &[Record],
    breaks: &[usize],
    from_s: f64,
    window_s: f64,
) -> PredictionError {
    let mut points = Vec::new();
    // Candidate bounds move forward monotonically with t_s.
    let mut end = 0usize; // first master index with t_m ≥ t_s (so candidates end at end − 1)
    let mut start = 0usize; // first master index with t_m ≥ t_s − window
    for s in slave.iter().filter(|s| s.time_s >= from_s) {
        while end < master.len() && master[end].time_s < s.time_s {
            end += 1;
        }
        while start < end && master[start].time_s < s.time_s - window_s {
            start += 1;
        }
        let k_m = if end >= start + 2 {
            match_one(master, breaks, start, end - 1, s)
        } else {
            None
        };
        points.push(PredictionPoint {
            time_s: s.time_s,
            k_m,
            e_pred_n: k_m.map_or(f64::NAN, |k| master[k].force_n - s.force_n),
        });
    }
    let matched = points.iter().filter(|p| p.k_m.is_some()).count();
    let bias_n = if matched == 0 {
        f64::NAN
    } else {
        points
            .iter()
            .filter(|p| p.k_m.is_some())
            .map(|p| p.e_pred_n)
            .sum::<f64>()
            / matched as f64
    };
    PredictionError {
        bias_n,
        rmse_n: rmse(
            points
                .iter()
                .filter(|p| p.k_m.is_some())
                .map(|p| p.e_pred_n),
        ),
        unmatched: points.len() - matched,
        matched,
        points,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(t: f64, x: f64, xd: f64, f: f64) -> Record {
        Record {
            time_s: t,
            x_mm: x,
            xdot_mm_s: xd,
            force_n: f,
        }
    }

    /// A straightforward second formulation: enumerate every pair, filter, take the newest.
    fn brute(slave: &[Record], master: &[Record], window: f64) -> Vec<Option<usize>> {
        slave
            .iter()
            .map(|s| {
                let cand =
                    |j: usize| master[j].time_s < s.time_s && master[j].time_s >= s.time_s - window;
                let mut best = None;
                for j in 1..master.len() {
                    if !(cand(j) && cand(j - 1)) {
                        continue;
                    }
                    let da = master[j - 1].x_mm - s.x_mm;
                    let db = master[j].x_mm - s.x_mm;
                    if da * db > 0.0 {
                        continue;
                    }
                    let pick = if da.abs() < db.abs() { j - 1 } else { j };
                    if sgn(master[pick].xdot_mm_s) == sgn(s.xdot_mm_s) {
                        best = Some(pick); // later j overwrite: the newest wins
                    }
                }
                best
            })
            .collect()
    }

    #[test]
    fn picks_the_most_recent_crossing_in_the_same_direction() {
        // Master goes in (x up, ẋ > 0) then out (x down, ẋ < 0).
        let master = [
            r(0.0, 0.0, 1.0, 0.0),
            r(0.1, 1.0, 1.0, 1.0),
            r(0.2, 2.0, 1.0, 2.0),
            r(0.3, 1.0, -1.0, 1.5),
            r(0.4, 0.0, -1.0, 0.5),
        ];
        // Slave at x = 1.2 moving in: only the rising crossing (rows 1–2) qualifies, row 1 closer.
        let slave_in = [r(1.0, 1.2, 2.0, 1.1)];
        let p = prediction_error(&slave_in, &master, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, Some(1));
        assert!((p.points[0].e_pred_n - (1.0 - 1.1)).abs() < 1e-15);
        // Moving out: the falling crossing (rows 2–3), row 3 (|1 − 1.2| < |2 − 1.2|).
        let slave_out = [r(1.0, 1.2, -2.0, 1.4)];
        let p = prediction_error(&slave_out, &master, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, Some(3));
        assert!((p.rmse_n - 0.1).abs() < 1e-12);
        assert!(
            (p.bias_n - 0.1).abs() < 1e-12,
            "F_m 1.5 − F_s 1.4: {}",
            p.bias_n
        );
        assert_eq!((p.matched, p.unmatched), (1, 0));
    }

    #[test]
    fn the_bias_is_the_signed_mean_over_the_matched_samples() {
        let master = [
            r(0.0, 0.0, 1.0, 0.0),
            r(0.1, 1.0, 1.0, 1.0),
            r(0.2, 2.0, 1.0, 2.0),
        ];
        // Matched at rows 1 and 2: e = 1.0 − 0.8 = +0.2 and 2.0 − 2.1 = −0.1; one unmatched.
        let slave = [
            r(1.0, 1.0, 1.0, 0.8),
            r(1.0, 2.0, 1.0, 2.1),
            r(1.0, 1.0, -1.0, 5.0),
        ];
        let p = prediction_error(&slave, &master, 0.0, 2.0);
        assert_eq!((p.matched, p.unmatched), (2, 1));
        assert!((p.bias_n - 0.05).abs() < 1e-12, "{}", p.bias_n);
        assert!((p.rmse_n - (0.025f64).sqrt()).abs() < 1e-12, "{}", p.rmse_n);
        assert!(prediction_error(&slave[2..], &master, 0.0, 2.0)
            .bias_n
            .is_nan());
    }

    #[test]
    fn tie_picks_the_later_endpoint() {
        let master = [r(0.0, 1.0, 1.0, 10.0), r(0.1, 3.0, 1.0, 30.0)];
        let p = prediction_error(&[r(0.5, 2.0, 1.0, 0.0)], &master, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, Some(1));
        assert_eq!(p.points[0].e_pred_n, 30.0);
    }

    #[test]
    fn sgn_zero_only_matches_zero() {
        // Master at rest (ẋ = 0) exactly at the slave's position.
        let master = [r(0.0, 2.0, 0.0, 1.0), r(0.1, 2.0, 0.0, 1.0)];
        let moving = prediction_error(&[r(0.5, 2.0, 0.5, 0.8)], &master, 0.0, 2.0);
        assert_eq!(moving.points[0].k_m, None);
        assert!(moving.points[0].e_pred_n.is_nan());
        assert!(moving.rmse_n.is_nan());
        assert_eq!((moving.matched, moving.unmatched), (0, 1));
        let still = prediction_error(&[r(0.5, 2.0, 0.0, 0.8)], &master, 0.0, 2.0);
        assert_eq!(still.points[0].k_m, Some(1));
        assert!((still.points[0].e_pred_n - 0.2).abs() < 1e-15);
    }

    #[test]
    fn candidates_are_strictly_earlier_and_within_the_window() {
        let master = [
            r(0.0, 0.0, 1.0, 0.0),
            r(0.5, 2.0, 1.0, 5.0),
            r(3.0, 0.0, 1.0, 0.0),
            r(3.5, 2.0, 1.0, 7.0),
        ];
        // At t = 3.5: row 3 is not strictly earlier; pair (2,3) unusable; pair (1,2) brackets but
        // row 1 (t = 0.5) is before 3.5 − 2.0 = 1.5: no match.
        let p = prediction_error(&[r(3.5, 1.9, 1.0, 0.0)], &master, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, None);
        // At t = 3.6 the pair (2,3) qualifies; row 3 is closer.
        let p = prediction_error(&[r(3.6, 1.9, 1.0, 0.0)], &master, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, Some(3));
        // A window edge exactly at t_s − 2.0 is included (≥), and just past it is not.
        let edge = [r(0.5, 0.0, 1.0, 0.0), r(1.0, 2.0, 1.0, 4.0)];
        let p = prediction_error(&[r(2.5, 1.0, 1.0, 0.0)], &edge, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, Some(1), "t_m = 0.5 ≥ 2.5 − 2.0; tie → j");
        let p = prediction_error(&[r(2.6, 1.0, 1.0, 0.0)], &edge, 0.0, 2.0);
        assert_eq!(p.points[0].k_m, None, "t_m = 0.5 < 2.6 − 2.0");
    }

    #[test]
    fn from_s_restricts_the_evaluated_samples() {
        let master = [r(0.0, 0.0, 1.0, 0.0), r(0.1, 2.0, 1.0, 2.0)];
        let slave = [r(0.5, 1.0, 1.0, 1.0), r(1.0, 1.0, 1.0, 0.0)];
        let p = prediction_error(&slave, &master, 0.7, 2.0);
        assert_eq!(p.points.len(), 1);
        assert_eq!(p.points[0].time_s, 1.0);
    }

    #[test]
    fn a_re_indexed_offset_is_no_crossing() {
        // The stylus moves inward at 1 mm/s; at 1 s the offset is re-indexed by 2 mm, so the
        // tissue-frame record jumps back from 1.0 to -1.0 mm, then moves on.
        let rows: Vec<(Record, f64)> = (0..3000)
            .map(|i| {
                let t = i as f64 * 0.001;
                (r(t, t, 1.0, t), if t >= 1.0 { 2.0 } else { 0.0 })
            })
            .collect();
        let frame = TissueFrame::new(rows.iter().copied());
        assert_eq!(frame.breaks, vec![1000]);
        assert_eq!(frame.records[1500].x_mm, 1.5 - 2.0);
        // At 2.5 s, a slave at 0.2 mm moving inward whose own crossing (at 2.2 s) is refused
        // (its velocity sign differs there): only the jump pair still brackets 0.2 mm.
        let mut m = frame.clone();
        m.records[2200].xdot_mm_s = 0.0;
        m.records[2201].xdot_mm_s = 0.0;
        m.records[2199].xdot_mm_s = 0.0;
        let s = [r(2.5, 0.2, 1.0, 0.0)];
        let with = m.prediction_error(&s, 0.0, 2.0);
        assert_eq!(with.matched, 0, "{:?}", with.points);
        let without = prediction_error(&s, &m.records, 0.0, 2.0);
        assert_eq!(
            without.points[0].k_m,
            Some(999),
            "the jump pair, matched without the break"
        );
        // Nor does it fall back to the crossing before the re-index (0.2 mm at 0.2 s, inside
        // a 2.9-s look-back), which skipping the jump pair alone would pick.
        let s = [r(2.5, 0.2001, 1.0, 0.0)];
        assert_eq!(m.prediction_error(&s, 0.0, 2.9).points[0].k_m, None);
        // An unbroken crossing is found as in the reference.
        let s = [r(2.5, 1.4, 1.0, 0.0)];
        assert_eq!(
            frame.prediction_error(&s, 0.0, 2.0).points[0].k_m,
            prediction_error(&s, &frame.records, 0.0, 2.0).points[0].k_m
        );
    }

    #[test]
    fn delay_aware_scoring_shifts_by_d_and_looks_back_past_the_round_trip() {
        assert_eq!(Scoring::delay_aware(0.0), Scoring::REFERENCE);
        assert_eq!(Scoring::delay_aware(f64::NAN), Scoring::REFERENCE);
        assert_eq!(Scoring::delay_aware(-1.0), Scoring::REFERENCE);
        // 300 ms: shifted, but 2 × 0.3 + 0.5 = 1.1 s < 2 s keeps the reference look-back.
        let s = Scoring::delay_aware(0.3);
        assert_eq!((s.shift_s, s.lookback_s), (0.3, 2.0));
        assert_eq!(s.slave_window((10.0, 20.0)), (10.3, 20.3));
        // 2 s: L = 4.5 s.
        let s = Scoring::delay_aware(2.0);
        assert_eq!((s.shift_s, s.lookback_s), (2.0, 4.5));
        // A slave that follows the master 2 s late (plus 0.3 s of servo lag) is matched only
        // with the longer look-back.
        let master: Vec<Record> = (0..20_000)
            .map(|i| {
                let t = i as f64 * 0.001;
                let w = 2.0 * std::f64::consts::PI * 0.2;
                r(t, 3.0 * (w * t).sin(), 3.0 * w * (w * t).cos(), 1.0)
            })
            .collect();
        let slave: Vec<Record> = (0..4000)
            .map(|i| {
                let t = i as f64 * 0.005;
                let w = 2.0 * std::f64::consts::PI * 0.2;
                let tm = t - 2.3;
                r(t, 3.0 * (w * tm).sin(), 3.0 * w * (w * tm).cos(), 1.0)
            })
            .collect();
        let (from, to) = Scoring::delay_aware(2.0).slave_window((5.0, 15.0));
        let scored: Vec<Record> = slave
            .iter()
            .filter(|s| s.time_s >= from && s.time_s <= to)
            .copied()
            .collect();
        let reference = prediction_error(&scored, &master, from, DEFAULT_WINDOW_S);
        let aware = prediction_error(&scored, &master, from, 4.5);
        assert_eq!(reference.matched, 0, "the crossing is 2.3 s back");
        // All but the sampled turning points, where the slave may lie past the master's samples.
        assert!(
            aware.unmatched <= 2 && aware.matched > 1990,
            "{} {}",
            aware.matched,
            aware.unmatched
        );
    }

    #[test]
    fn agrees_with_the_brute_force_formulation() {
        // Deterministic pseudo-random records (a small LCG keeps the test self-contained).
        let mut seed = 12345u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let master: Vec<Record> = (0..3000)
            .map(|i| {
                let t = i as f64 * 0.001;
                let x = 3.0 * (7.0 * t).sin() + 0.01 * (next() - 0.5);
                let xd = (21.0 * (7.0 * t).cos() * 4.0).round() / 4.0; // zeros happen
                r(t, x, xd, x * 0.3)
            })
            .collect();
        let slave: Vec<Record> = (0..600)
            .map(|i| {
                let t = i as f64 * 0.005;
                let x = 3.0 * (7.0 * (t - 0.1)).sin();
                r(t, x, (next() - 0.5).signum() * (i % 3) as f64, x * 0.31)
            })
            .collect();
        let fast = prediction_error(&slave, &master, 0.0, 2.0);
        let slow = brute(&slave, &master, 2.0);
        let got: Vec<_> = fast.points.iter().map(|p| p.k_m).collect();
        assert_eq!(got, slow);
        assert!(
            fast.matched > 300,
            "the fixture should mostly match: {}",
            fast.matched
        );
    }
}

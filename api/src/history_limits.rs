//! What `/api/history` may cost: a window of at most `[http] history_max_s`, a request rate per
//! client ([`ClientRate`]: `history_burst` at once, then `history_per_client_per_s`; beyond,
//! `429` with `Retry-After`, held back until then, up to 1 s, [`crate::error::HoldBack`]),
//! and one answer serialised at a time, in slices with a yield between them (the rest wait their turn),
//! so that a flood of 1.5 MB answers costs the server one thread's time at most — and that
//! thread runs at a lower priority than the loops ([`crate::serve_in_thread`]).

use crate::error::ApiError;
use crate::history::{History, CAPACITY, PERIOD_S, SPAN_S};
use crate::rate::ClientRate;
use crate::status::Role;
use std::collections::VecDeque;
use std::net::IpAddr;
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

/// Default requests per second per client, after the burst.
pub const PER_CLIENT_PER_S: f64 = 1.0;
/// Default burst per client.
pub const BURST: u32 = 5;

/// The limits and their state.
#[derive(Debug)]
pub struct HistoryLimits {
    max_s: f64,
    per_s: f64,
    rate: ClientRate,
    json: HistoryJson,
}

impl Default for HistoryLimits {
    fn default() -> Self {
        HistoryLimits::new(SPAN_S, PER_CLIENT_PER_S, BURST)
    }
}

impl HistoryLimits {
    /// Windows of at most `max_s` seconds; `burst` requests at once per client, then
    /// `per_s` a second.
    pub fn new(max_s: f64, per_s: f64, burst: u32) -> Self {
        HistoryLimits {
            max_s,
            per_s,
            rate: ClientRate::new(per_s, burst),
            json: HistoryJson::default(),
        }
    }

    /// The longest window a request may ask, s.
    pub fn max_s(&self) -> f64 {
        self.max_s
    }

    /// Takes one request of `client`: `Ok`, or the `429` saying when to ask again.
    pub fn admit(&self, client: IpAddr) -> Result<(), ApiError> {
        self.rate
            .take(client, Instant::now())
            .map_err(|wait| ApiError::TooManyRequests {
                message: format!(
                    "/api/history: more than {} requests a second from {client} ([http] \
                     history_per_client_per_s): retry in {:.1} s",
                    self.per_s,
                    wait.as_secs_f64()
                ),
                retry_after: wait,
            })
    }

    /// The JSON answer of `role`'s last `seconds` of `history` (see [`HistoryJson`]).
    pub fn answer(&self, role: Role, history: &History, seconds: f64) -> Vec<u8> {
        self.json.answer(role, history, seconds)
    }
}

/// The history's samples as JSON, each serialised once: on every answer the samples the
/// loop added since the previous one are serialised and kept (as many as the history holds),
/// and the answer is the kept bytes of its window, joined — byte for byte what serde gives
/// for a [`crate::status::HistoryResponse`].
#[derive(Debug, Default)]
pub struct HistoryJson {
    /// `(t_s, the sample's JSON)`, oldest first.
    kept: Mutex<VecDeque<(f64, Box<[u8]>)>>,
}

impl HistoryJson {
    fn lock(&self) -> MutexGuard<'_, VecDeque<(f64, Box<[u8]>)>> {
        // Only whole entries are ever pushed or popped.
        self.kept.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// `{"role":…,"period_s":0.01,"samples":[…]}` of the last `seconds` (by sample time, up to
    /// the newest), as [`History::last_seconds`] chooses them.
    pub fn answer(&self, role: Role, history: &History, seconds: f64) -> Vec<u8> {
        let mut kept = self.lock();
        let newest_kept = kept.back().map_or(f64::NEG_INFINITY, |(t, _)| *t);
        for s in history.since(newest_kept, CAPACITY) {
            let json = serde_json::to_vec(&s).unwrap_or_default();
            kept.push_back((s.t_s, json.into_boxed_slice()));
        }
        while kept.len() > CAPACITY {
            kept.pop_front();
        }
        let mut out = Vec::new();
        out.extend_from_slice(b"{\"role\":");
        out.extend_from_slice(&serde_json::to_vec(&role).unwrap_or_default());
        out.extend_from_slice(b",\"period_s\":");
        out.extend_from_slice(&serde_json::to_vec(&PERIOD_S).unwrap_or_default());
        out.extend_from_slice(b",\"samples\":[");
        if let Some(&(newest, _)) = kept.back() {
            // As History::last_seconds: half a period of slack.
            let from = newest - seconds + PERIOD_S / 2.0;
            let start = kept.partition_point(|(t, _)| *t < from);
            let window = kept.range(start..);
            out.reserve(window.clone().map(|(_, j)| j.len() + 1).sum());
            for (k, (_, json)) in window.enumerate() {
                if k > 0 {
                    out.push(b',');
                }
                out.extend_from_slice(json);
            }
        }
        out.extend_from_slice(b"]}");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::{HistoryResponse, Sample};
    use teleop_wire::Mode;

    fn sample(i: usize) -> Sample {
        Sample {
            x_s_mm: Some(i as f64 * 0.5),
            ..Sample::empty(i as f64 * PERIOD_S, Mode::Kv)
        }
    }

    #[test]
    fn the_kept_json_answers_as_serde_would_as_the_history_grows() {
        let history = History::new();
        let json = HistoryJson::default();
        let mut next = 0;
        // Empty, a few, then past the capacity (the oldest kept bytes go too).
        for add in [0, 3, 1_000, 7_000, 1] {
            let mut pending: Vec<Sample> = (next..next + add).map(sample).collect();
            next += add;
            assert!(history.try_append(&mut pending));
            for seconds in [1.0, 10.0, 60.0] {
                let want = HistoryResponse {
                    role: Role::Slave,
                    period_s: PERIOD_S,
                    samples: history.last_seconds(seconds),
                };
                let got = json.answer(Role::Slave, &history, seconds);
                assert_eq!(
                    String::from_utf8(got).unwrap(),
                    serde_json::to_string(&want).unwrap(),
                    "{next} samples, {seconds} s"
                );
            }
        }
        assert!(json.lock().len() <= CAPACITY);
    }
}

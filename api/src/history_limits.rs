//! What `/api/history` may cost: a window of at most `[http] history_max_s`, a request rate per
//! client ([`ClientRate`]: `history_burst` at once, then `history_per_client_per_s`; beyond,
//! `429` with `Retry-After`, held back until then, up to 1 s, [`crate::error::HoldBack`]),
//! and one answer serialised at a time, in slices with a yield between them (the rest wait their turn),
//! so that a flood of 1.5 MB answers costs the server one thread's time at most — and that
//! thread runs at a lower priority than the loops ([`crate::serve_in_thread`]).

use crate::error::ApiError;
use crate::history::SPAN_S;
use crate::rate::ClientRate;
use crate::status::{HistoryResponse, Sample};
use std::net::IpAddr;
use std::time::Instant;
use tokio::sync::{Semaphore, SemaphorePermit};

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
    serialise: Semaphore,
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
            serialise: Semaphore::new(1),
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

    /// Waits for the turn to build and serialise an answer; the turn ends with the permit.
    pub async fn turn(&self) -> SemaphorePermit<'_> {
        self.serialise
            .acquire()
            .await
            .expect("the semaphore is never closed")
    }
}

/// Samples serialised between two yields to the server's other tasks (~60 KB of JSON).
pub const SAMPLES_PER_SLICE: usize = 250;

/// `answer` as JSON — the bytes `serde_json::to_vec(answer)` gives — serialised
/// [`SAMPLES_PER_SLICE`] samples at a time, yielding in between, so that on the server's one
/// thread a command waits for one slice, not for a whole 1.5 MB answer.
pub async fn to_json_in_slices(answer: &HistoryResponse) -> Result<Vec<u8>, serde_json::Error> {
    let mut out = Vec::with_capacity(64 + answer.samples.len() * 256);
    out.extend_from_slice(b"{\"role\":");
    serde_json::to_writer(&mut out, &answer.role)?;
    out.extend_from_slice(b",\"period_s\":");
    serde_json::to_writer(&mut out, &answer.period_s)?;
    out.extend_from_slice(b",\"samples\":[");
    for (k, slice) in answer.samples.chunks(SAMPLES_PER_SLICE).enumerate() {
        if k > 0 {
            tokio::task::yield_now().await;
        }
        for (i, sample) in slice.iter().enumerate() {
            if k > 0 || i > 0 {
                out.push(b',');
            }
            serde_json::to_writer::<_, Sample>(&mut out, sample)?;
        }
    }
    out.extend_from_slice(b"]}");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::Role;
    use teleop_wire::Mode;

    #[test]
    fn the_sliced_json_is_serdes_json() {
        for n in [
            0,
            1,
            SAMPLES_PER_SLICE,
            SAMPLES_PER_SLICE + 1,
            3 * SAMPLES_PER_SLICE + 7,
        ] {
            let answer = HistoryResponse {
                role: Role::Slave,
                period_s: 0.01,
                samples: (0..n)
                    .map(|i| Sample {
                        x_s_mm: Some(i as f64 * 0.5),
                        ..Sample::empty(i as f64 * 0.01, Mode::Kv)
                    })
                    .collect(),
            };
            let rt = tokio::runtime::Builder::new_current_thread()
                .build()
                .unwrap();
            let sliced = rt.block_on(to_json_in_slices(&answer)).unwrap();
            assert_eq!(sliced, serde_json::to_vec(&answer).unwrap(), "{n} samples");
        }
    }
}

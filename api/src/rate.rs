//! A request rate per client: a token bucket per client IP address (`burst` requests at once,
//! refilled at `per_s`), for the endpoints whose answers cost the most (`/api/history`).
//! Clients behind one address share its bucket. The table is bounded: when it is full, the
//! buckets that have refilled (their clients idle) are forgotten, and failing that the one
//! touched longest ago.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Clients remembered at most.
pub const MAX_CLIENTS: usize = 1_024;

#[derive(Debug, Clone, Copy)]
struct Bucket {
    tokens: f64,
    at: Instant,
}

/// The buckets.
#[derive(Debug)]
pub struct ClientRate {
    per_s: f64,
    burst: f64,
    buckets: Mutex<HashMap<IpAddr, Bucket>>,
}

impl ClientRate {
    /// `burst` requests at once per client, refilled at `per_s` a second.
    pub fn new(per_s: f64, burst: u32) -> Self {
        ClientRate {
            per_s,
            burst: f64::from(burst.max(1)),
            buckets: Mutex::new(HashMap::new()),
        }
    }

    /// Takes one request for `client` at `now`: `Ok`, or `Err` with the wait until one
    /// would be taken.
    pub fn take(&self, client: IpAddr, now: Instant) -> Result<(), Duration> {
        let mut buckets = self.buckets.lock().unwrap_or_else(|p| p.into_inner());
        if buckets.len() >= MAX_CLIENTS && !buckets.contains_key(&client) {
            let (per_s, burst) = (self.per_s, self.burst);
            buckets.retain(|_, b| refill(b, now, per_s, burst) < burst);
            if buckets.len() >= MAX_CLIENTS {
                if let Some(oldest) = buckets.iter().min_by_key(|(_, b)| b.at).map(|(k, _)| *k) {
                    buckets.remove(&oldest);
                }
            }
        }
        let b = buckets.entry(client).or_insert(Bucket {
            tokens: self.burst,
            at: now,
        });
        let tokens = refill(b, now, self.per_s, self.burst);
        b.at = now;
        if tokens >= 1.0 {
            b.tokens = tokens - 1.0;
            Ok(())
        } else {
            b.tokens = tokens;
            Err(Duration::from_secs_f64((1.0 - tokens) / self.per_s))
        }
    }
}

/// The bucket's tokens at `now` (not stored).
fn refill(b: &Bucket, now: Instant, per_s: f64, burst: f64) -> f64 {
    let dt = now.saturating_duration_since(b.at).as_secs_f64();
    (b.tokens + dt * per_s).min(burst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_client_gets_its_burst_then_the_rate_and_others_are_untouched() {
        let r = ClientRate::new(2.0, 3);
        let t0 = Instant::now();
        let a: IpAddr = "127.0.0.1".parse().unwrap();
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        for _ in 0..3 {
            assert!(r.take(a, t0).is_ok());
        }
        let wait = r.take(a, t0).unwrap_err();
        assert!((wait.as_secs_f64() - 0.5).abs() < 1e-9, "{wait:?}");
        assert!(r.take(b, t0).is_ok(), "another client has its own bucket");
        assert!(r.take(a, t0 + Duration::from_millis(499)).is_err());
        // 0.6 s at 2 per second: one more (1.2 tokens), not two.
        assert!(r.take(a, t0 + Duration::from_millis(600)).is_ok());
        assert!(r.take(a, t0 + Duration::from_millis(600)).is_err());
        // After a long pause, the burst again (not more).
        let later = t0 + Duration::from_secs(60);
        for _ in 0..3 {
            assert!(r.take(a, later).is_ok());
        }
        assert!(r.take(a, later).is_err());
    }

    #[test]
    fn the_table_stays_bounded() {
        let r = ClientRate::new(1.0, 1);
        let t0 = Instant::now();
        for i in 0..(MAX_CLIENTS as u32 + 500) {
            let ip = IpAddr::from(std::net::Ipv4Addr::from(0x0a00_0000 + i));
            let _ = r.take(ip, t0 + Duration::from_micros(u64::from(i)));
        }
        assert!(r.buckets.lock().unwrap().len() <= MAX_CLIENTS);
    }
}

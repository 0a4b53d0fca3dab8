//! When the slave sends a parameter update upstream: every sample, or by a perceptual
//! deadband with a maximum interval.

use crate::config::Uplink;
use teleop_control::model::Params;

/// Decides whether the newest parameters are worth a datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Publisher {
    policy: Uplink,
    last_sent: Option<(u64, Params, f64, bool)>,
}

impl Publisher {
    /// A publisher with the given policy.
    pub fn new(policy: Uplink) -> Self {
        Publisher {
            policy,
            last_sent: None,
        }
    }

    /// True when an update with `params`, `surface_mm` and `valid` should be sent at `now_us`;
    /// records it as sent when so.
    pub fn should_send(
        &mut self,
        now_us: u64,
        params: &Params,
        surface_mm: f64,
        valid: bool,
    ) -> bool {
        let send = match (self.policy, &self.last_sent) {
            (Uplink::Every, _) | (_, None) => true,
            (
                Uplink::Deadband {
                    relative,
                    max_interval_ms,
                },
                Some((t, p, s, v)),
            ) => {
                let rel = |a: f64, b: f64| {
                    if a == b {
                        0.0
                    } else {
                        (a - b).abs() / b.abs().max(1e-12)
                    }
                };
                let changed = rel(params.k, p.k) > relative
                    || (params.b - p.b).abs() > relative * p.b.abs().max(1e-6)
                    || (params.n.is_finite() && rel(params.n, p.n) > relative)
                    // The surface moves the whole rendered profile: 0.05 mm at 5 % of 1 mm.
                    || (surface_mm - s).abs() > relative
                    || valid != *v;
                changed || (now_us.saturating_sub(*t) as f64) >= max_interval_ms * 1000.0
            }
        };
        if send {
            self.last_sent = Some((now_us, *params, surface_mm, valid));
        }
        send
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadband_sends_on_change_or_timeout_only() {
        let mut p = Publisher::new(Uplink::Deadband {
            relative: 0.05,
            max_interval_ms: 100.0,
        });
        let a = Params::hc(0.1, 1e-4, 1.5);
        assert!(p.should_send(0, &a, 0.0, true), "the first is always sent");
        assert!(
            !p.should_send(5_000, &Params::hc(0.104, 1e-4, 1.5), 0.0, true),
            "4 % < 5 %"
        );
        assert!(
            p.should_send(10_000, &Params::hc(0.106, 1e-4, 1.5), 0.0, true),
            "6 % > 5 %"
        );
        assert!(!p.should_send(50_000, &Params::hc(0.106, 1e-4, 1.5), 0.0, true));
        assert!(
            p.should_send(110_000, &Params::hc(0.106, 1e-4, 1.5), 0.0, true),
            "max interval"
        );
        assert!(
            p.should_send(111_000, &Params::hc(0.106, 1e-4, 1.5), 0.0, false),
            "validity flips"
        );
        assert!(
            p.should_send(112_000, &Params::hc(0.106, 1e-4, 1.5), 0.2, false),
            "surface moves"
        );
        let mut every = Publisher::new(Uplink::Every);
        assert!(every.should_send(0, &a, 0.0, true) && every.should_send(1, &a, 0.0, true));
    }
}

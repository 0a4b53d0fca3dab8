//! The impairment a running relay applies, changeable from any thread (the HTTP API, a
//! test) without holding up the relay's own threads.
//!
//! A change is validated, stored in a slot under its own lock (never the model's), and
//! published by bumping the direction's version number. Each receiver thread keeps a
//! [`Follower`] that compares that version with the one it applied — one atomic load per
//! packet — and only when they differ takes the slot's lock and hands the new config to its
//! direction of the model, for the first packet that *arrived* (kernel timestamp) at or after
//! the change. Packets already held keep the release times they were given (a rate change
//! re-serialises those still waiting for the link: `Netem::set_config`). The timer
//! thread never looks at the config: a release time is fixed when a packet is scheduled.
//!
//! Lock order: a receiver holds the model's lock and then takes the slot's; a writer takes
//! only the slot's. So a writer never waits for the model, and the model's lock is never
//! held by anyone but the relay's threads.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use teleop_deadline::Clock;
use teleop_netem::{ConfigError, LinkConfig, Netem, PathConfig, Payload};

use crate::direction::Direction;

/// The config of both directions as last set, with a version per direction.
#[derive(Debug)]
pub(crate) struct LiveConfig {
    /// Per direction (down, up): the number of changes so far. Written (Release) with the
    /// slot locked, after the slot was updated; read (Acquire) without the lock.
    versions: [AtomicU64; 2],
    slot: Mutex<Slot>,
}

#[derive(Debug)]
struct Slot {
    path: PathConfig,
    /// When each direction's config was last changed, µs on the relay clock.
    since_us: [u64; 2],
    /// Each direction's version, as in [`LiveConfig::versions`].
    version: [u64; 2],
}

impl LiveConfig {
    /// Start with `path` (assumed valid: the model was built from it), version 0.
    pub(crate) fn new(path: PathConfig) -> Self {
        Self {
            versions: [AtomicU64::new(0), AtomicU64::new(0)],
            slot: Mutex::new(Slot {
                path,
                since_us: [0, 0],
                version: [0, 0],
            }),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The config of both directions as last set (the one new arrivals get).
    pub(crate) fn get(&self) -> PathConfig {
        self.lock().path.clone()
    }

    /// How many times each direction's config has changed since the start: (down, up).
    pub(crate) fn changes(&self) -> (u64, u64) {
        let version = |d: Direction| self.versions[d.index()].load(Ordering::Relaxed);
        (version(Direction::Down), version(Direction::Up))
    }

    /// Read-modify-write: `change` gets the config in force and returns the new one, which
    /// is validated (both directions before either changes) and published at `clock`'s now.
    /// A direction whose config comes back equal keeps its version (nothing to re-apply).
    /// Concurrent updates are serialised, so none is lost. On error nothing changes.
    pub(crate) fn update<E: From<ConfigError>>(
        &self,
        clock: &Clock,
        change: impl FnOnce(&PathConfig) -> Result<PathConfig, E>,
    ) -> Result<PathConfig, E> {
        let mut slot = self.lock();
        let new = change(&slot.path)?;
        new.down.validate()?;
        new.up.validate()?;
        let now_us = clock.now_us();
        for direction in [Direction::Down, Direction::Up] {
            let i = direction.index();
            let (old, link) = match direction {
                Direction::Down => (&mut slot.path.down, &new.down),
                Direction::Up => (&mut slot.path.up, &new.up),
            };
            if old == link {
                continue;
            }
            *old = link.clone();
            slot.since_us[i] = now_us;
            slot.version[i] += 1;
            self.versions[i].store(slot.version[i], Ordering::Release);
        }
        Ok(new)
    }
}

/// A receiver's view of one direction's [`LiveConfig`]: which version its model runs.
#[derive(Debug)]
pub(crate) struct Follower {
    direction: Direction,
    applied: u64,
}

impl Follower {
    /// Following `direction`, whose model was built from version 0.
    pub(crate) fn new(direction: Direction) -> Self {
        Self {
            direction,
            applied: 0,
        }
    }

    /// Before handing the model a packet that arrived at `arrival_us`: if the config changed
    /// at or before that arrival, give the model the new config (from the change's time on).
    /// Costs one atomic load when nothing changed.
    #[inline]
    pub(crate) fn sync<T: Payload>(
        &mut self,
        live: &LiveConfig,
        arrival_us: u64,
        link: &mut Netem<T>,
    ) {
        let i = self.direction.index();
        if live.versions[i].load(Ordering::Acquire) == self.applied {
            return;
        }
        let slot = live.lock();
        if arrival_us < slot.since_us[i] {
            // The packet was in the socket buffer before the change: the old config.
            return;
        }
        let config: &LinkConfig = match self.direction {
            Direction::Down => &slot.path.down,
            Direction::Up => &slot.path.up,
        };
        if let Err(err) = link.set_config(slot.since_us[i], config.clone()) {
            // Cannot happen: `update` validated it. Keep the old config and say so once.
            tracing::error!(%err, "netem: a live config change was refused by the model");
        }
        self.applied = slot.version[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delay(ms: f64) -> LinkConfig {
        LinkConfig::with_delay_ms(ms)
    }

    #[test]
    fn only_changed_directions_get_a_new_version() {
        let live = LiveConfig::new(PathConfig::default());
        let clock = Clock::start();
        let set = |path: PathConfig| live.update::<ConfigError>(&clock, |_| Ok(path.clone()));
        set(PathConfig {
            down: delay(10.0),
            up: LinkConfig::default(),
        })
        .unwrap();
        assert_eq!(live.changes(), (1, 0));
        // The same again: nothing to re-apply.
        set(live.get()).unwrap();
        assert_eq!(live.changes(), (1, 0));
        set(PathConfig::symmetric(delay(20.0))).unwrap();
        assert_eq!(live.changes(), (2, 1));
        assert_eq!(live.get(), PathConfig::symmetric(delay(20.0)));
    }

    #[test]
    fn an_invalid_change_changes_nothing() {
        let live = LiveConfig::new(PathConfig::default());
        let clock = Clock::start();
        let err = live
            .update::<ConfigError>(&clock, |old| {
                Ok(PathConfig {
                    down: delay(5.0),
                    up: LinkConfig {
                        duplicate_probability: 2.0,
                        ..old.up.clone()
                    },
                })
            })
            .unwrap_err();
        assert_eq!(err.field(), "duplicate_probability");
        assert_eq!(live.get(), PathConfig::default());
        assert_eq!(live.changes(), (0, 0));
    }

    #[test]
    fn follower_applies_a_change_from_the_first_packet_that_arrived_after_it() {
        let live = LiveConfig::new(PathConfig::default());
        let clock = Clock::start();
        let mut link: Netem<Vec<u8>> = Netem::new(LinkConfig::default(), 1).unwrap();
        let mut follower = Follower::new(Direction::Down);

        std::thread::sleep(std::time::Duration::from_millis(2));
        live.update::<ConfigError>(&clock, |old| {
            Ok(PathConfig {
                down: delay(30.0),
                ..old.clone()
            })
        })
        .unwrap();
        let since = live.lock().since_us[0];
        assert!(since > 0);

        // Arrived before the change (still in the socket buffer): old config.
        follower.sync(&live, since - 1, &mut link);
        assert_eq!(link.config().delay_ms, 0.0);
        link.handle_packet(since - 1, vec![1]);
        assert_eq!(link.poll_timeout(), Some(since - 1));

        // Arrived at or after it: the new one, in force since the change.
        follower.sync(&live, since, &mut link);
        assert_eq!(link.config().delay_ms, 30.0);
        assert_eq!(link.config_since(), since);
        link.handle_packet(since + 5, vec![2]);
        assert_eq!(link.poll_transmit(since - 1), Some(vec![1]));
        assert_eq!(link.poll_timeout(), Some(since + 5 + 30_000));

        // The up direction's follower has nothing to do.
        let mut up_link: Netem<Vec<u8>> = Netem::new(LinkConfig::default(), 2).unwrap();
        Follower::new(Direction::Up).sync(&live, since + 10, &mut up_link);
        assert_eq!(up_link.config(), &LinkConfig::default());
    }
}

//! An input message of the node, and why one was rejected.

use crate::msgs::{AppliedForce, Attachment, Clock, GripperState, StringMsg, TFMessage};

/// An input message.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Force(AppliedForce),
    Gripper(GripperState),
    /// `/tf`.
    Tf(TFMessage),
    /// `/tf_static`.
    TfStatic(TFMessage),
    /// The robot's URDF (`/robot_description` or `robot.urdf_file`).
    RobotDescription(StringMsg),
    /// The stack's ROS time now (`/clock` under `use_sim_time`, the wall clock under
    /// `clock: wall`): anchors simulation time to it.
    Clock(Clock),
    /// `~/attach` and `~/detach` (the attachment's name; "" = all).
    Attach(Attachment),
    Detach(StringMsg),
}

impl Input {
    /// The input's source as `/diagnostics` counts it.
    pub fn source(&self) -> &'static str {
        match self {
            Input::Force(_) => "applied_force",
            Input::Gripper(_) => "gripper",
            Input::Tf(_) => "tf",
            Input::TfStatic(_) => "tf_static",
            Input::RobotDescription(_) => "robot_description",
            Input::Clock(_) => "clock",
            Input::Attach(_) => "attach",
            Input::Detach(_) => "detach",
        }
    }
}

/// Why an input was rejected: the offending field and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct InputError {
    pub field: String,
    pub reason: String,
}

pub(crate) fn reject<T>(field: impl Into<String>, reason: impl Into<String>) -> Result<T, InputError> {
    Err(InputError {
        field: field.into(),
        reason: reason.into(),
    })
}

/// Counts the samples a subscriber never saw, from each publisher's sequence numbers: a
/// publisher numbers its samples 1, 2, 3, …, so a jump from 7 to 10 means that 8 and 9 were
/// lost on the way (a reader queue that overflowed, a best-effort network loss). Samples sent
/// before the first one seen from a publisher are not counted. At most [`Self::MAX_PUBLISHERS`]
/// publishers are followed; beyond that the one heard from longest ago is forgotten.
#[derive(Debug, Clone)]
pub struct SequenceGaps<K> {
    /// Per publisher: the last sequence number seen, and when (in samples observed).
    last: std::collections::BTreeMap<K, (i64, u64)>,
    observed: u64,
}

impl<K: Ord> Default for SequenceGaps<K> {
    fn default() -> Self {
        SequenceGaps {
            last: Default::default(),
            observed: 0,
        }
    }
}

impl<K: Ord + Clone> SequenceGaps<K> {
    pub const MAX_PUBLISHERS: usize = 1024;

    /// Notes sample `seq` of `publisher` and returns how many of its samples were skipped
    /// since the last one seen. A number at or below the last one (a repeat) skips none.
    pub fn observe(&mut self, publisher: K, seq: i64) -> u64 {
        self.observed += 1;
        if let Some((last, when)) = self.last.get_mut(&publisher) {
            let skipped = seq.saturating_sub(*last).saturating_sub(1).max(0) as u64;
            *last = (*last).max(seq);
            *when = self.observed;
            return skipped;
        }
        if self.last.len() >= Self::MAX_PUBLISHERS {
            let oldest = self
                .last
                .iter()
                .min_by_key(|(_, (_, when))| *when)
                .map(|(k, _)| k.clone());
            if let Some(oldest) = oldest {
                self.last.remove(&oldest);
            }
        }
        self.last.insert(publisher, (seq, self.observed));
        0
    }
}

/// A token bucket: admits on average `rate` messages per second, in bursts of at most
/// `rate × BURST` (at least one).
#[derive(Debug, Clone)]
pub struct RateLimit {
    rate: f64,
    tokens: f64,
    last: Option<std::time::Instant>,
}

impl RateLimit {
    /// Seconds' worth of messages a burst may hold.
    pub const BURST: f64 = 0.1;

    /// `rate` [1/s], > 0.
    pub fn new(rate: f64) -> Self {
        RateLimit {
            rate,
            tokens: Self::capacity(rate),
            last: None,
        }
    }

    fn capacity(rate: f64) -> f64 {
        (rate * Self::BURST).max(1.0)
    }

    /// Changes the rate, keeping the tokens saved (up to the new burst).
    pub fn set_rate(&mut self, rate: f64) {
        self.rate = rate;
        self.tokens = self.tokens.min(Self::capacity(rate));
    }

    /// Whether one more message may pass at `now`.
    pub fn admit(&mut self, now: std::time::Instant) -> bool {
        if let Some(last) = self.last {
            let dt = now.saturating_duration_since(last).as_secs_f64();
            self.tokens = (self.tokens + dt * self.rate).min(Self::capacity(self.rate));
        }
        self.last = Some(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn gaps_count_what_was_skipped_per_publisher() {
        let mut g = SequenceGaps::default();
        assert_eq!(g.observe('a', 5), 0, "before the first seen: not counted");
        assert_eq!(g.observe('a', 6), 0);
        assert_eq!(g.observe('b', 1), 0);
        assert_eq!(g.observe('a', 10), 3);
        assert_eq!(g.observe('a', 10), 0, "a repeat");
        assert_eq!(g.observe('a', 8), 0, "an old one");
        assert_eq!(g.observe('b', 3), 1);
        assert_eq!(g.observe('b', i64::MAX), (i64::MAX - 4) as u64);
    }

    #[test]
    fn a_full_table_forgets_the_publisher_heard_from_longest_ago() {
        let mut g = SequenceGaps::default();
        let n = SequenceGaps::<usize>::MAX_PUBLISHERS;
        for p in 0..n {
            g.observe(p, 1);
        }
        // Publisher 0 speaks again: it is now the latest heard from, 1 the oldest.
        assert_eq!(g.observe(0, 2), 0);
        g.observe(n, 1); // a new one: 1 is forgotten
        assert_eq!(g.observe(0, 4), 1, "0 is still followed");
        assert_eq!(g.observe(1, 5), 0, "1 starts over: its gap is not counted");
    }

    #[test]
    fn the_rate_limit_admits_rate_times_time_plus_one_burst() {
        let t0 = Instant::now();
        let mut r = RateLimit::new(1000.0);
        // 20,000 messages evenly over one second: 1000 (rate × 1 s) + 100 (the burst) pass,
        // give or take the one in flight.
        let admitted = (0..20_000)
            .filter(|i| r.admit(t0 + Duration::from_micros(50 * i)))
            .count();
        assert!((1099..=1101).contains(&admitted), "{admitted}");
        // A burst at one instant: the bucket's capacity.
        let mut r = RateLimit::new(1000.0);
        assert_eq!((0..500).filter(|_| r.admit(t0)).count(), 100);
        // Below one message per burst, one message still passes.
        let mut r = RateLimit::new(1.0);
        assert!(r.admit(t0) && !r.admit(t0 + Duration::from_millis(500)));
        assert!(r.admit(t0 + Duration::from_millis(1001)));
    }
}

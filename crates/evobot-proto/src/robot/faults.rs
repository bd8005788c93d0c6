//! Fault injection on a virtual robot's uplink: the radio link of a real
//! swarm flips bits, drops, repeats, delays and cuts packets (thesis A.2.2 on
//! keeping exchanged data intact). Applied to whole encoded frames, so every
//! fault is one counted event and the server's counters can be checked
//! against the injector's.

use std::time::Duration;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Rates of each fault, per frame, each in [0, 1]. At most one fault hits a
/// frame; they are tried in the order of the fields.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultRates {
    /// Flip 1 to `max_flipped_bits` random bits inside the frame.
    pub corrupt: f64,
    /// Drop the frame.
    pub drop: f64,
    /// Send the frame twice.
    pub duplicate: f64,
    /// Hold the frame back by `delay` (later frames overtake it).
    pub delay: f64,
    /// Send only a random non-empty proper prefix of the frame.
    pub truncate: f64,
    /// Bits flipped at most by one corruption (at least 1).
    pub max_flipped_bits: u32,
    /// How long a delayed frame is held.
    pub delay_by: Duration,
}

impl FaultRates {
    /// No faults.
    pub fn none() -> Self {
        Self {
            max_flipped_bits: 1,
            delay_by: Duration::from_millis(200),
            ..Self::default()
        }
    }

    /// Check every rate is a probability and the rates sum to at most 1.
    ///
    /// ```
    /// use evobot_proto::robot::FaultRates;
    /// assert!(FaultRates { corrupt: 0.01, drop: 0.01, ..FaultRates::none() }.check().is_ok());
    /// assert!(FaultRates { drop: f64::NAN, ..FaultRates::none() }.check().is_err());
    /// ```
    pub fn check(&self) -> Result<(), FaultError> {
        let rates = [
            ("corrupt", self.corrupt),
            ("drop", self.drop),
            ("duplicate", self.duplicate),
            ("delay", self.delay),
            ("truncate", self.truncate),
        ];
        for (name, r) in rates {
            if !(0.0..=1.0).contains(&r) {
                return Err(FaultError::Rate { name, value: r });
            }
        }
        let sum: f64 = rates.iter().map(|(_, r)| r).sum();
        if sum > 1.0 + 1e-12 {
            return Err(FaultError::Sum(sum));
        }
        if self.corrupt > 0.0 && self.max_flipped_bits == 0 {
            return Err(FaultError::Bits);
        }
        Ok(())
    }
}

/// Bad fault settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// A rate outside [0, 1] or NaN.
    #[error("fault rate {name} = {value} is not a probability")]
    Rate {
        /// Which rate.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The rates sum to more than 1.
    #[error("fault rates sum to {0} > 1")]
    Sum(f64),
    /// Corruption asked for with zero bits to flip.
    #[error("max_flipped_bits must be at least 1 when corrupt > 0")]
    Bits,
}

/// What the injector did, for checking the server's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultCounts {
    /// Frames offered.
    pub frames: u64,
    /// Frames corrupted.
    pub corrupted: u64,
    /// Frames dropped.
    pub dropped: u64,
    /// Frames sent twice.
    pub duplicated: u64,
    /// Frames held back.
    pub delayed: u64,
    /// Frames cut short.
    pub truncated: u64,
    /// Broken frames (corrupted, dropped, truncated) after the last frame
    /// that went through intact: a receiver counting sequence gaps cannot
    /// see these until a later frame arrives.
    pub trailing_broken: u64,
    /// Broken frames before the first intact one: a receiver starts
    /// counting at the first frame it sees, so it cannot see these either.
    pub leading_broken: u64,
}

impl FaultCounts {
    /// Frames that did not arrive intact.
    pub fn broken(&self) -> u64 {
        self.corrupted + self.dropped + self.truncated
    }

    /// Add another robot's counts.
    pub fn merge(&mut self, o: &FaultCounts) {
        self.frames += o.frames;
        self.corrupted += o.corrupted;
        self.dropped += o.dropped;
        self.duplicated += o.duplicated;
        self.delayed += o.delayed;
        self.truncated += o.truncated;
        self.trailing_broken += o.trailing_broken;
        self.leading_broken += o.leading_broken;
    }
}

/// Applies [`FaultRates`] to frames, from its own seeded stream.
#[derive(Debug, Clone)]
pub struct FaultInjector {
    rates: FaultRates,
    rng: ChaCha8Rng,
    counts: FaultCounts,
    intact_seen: bool,
}

impl FaultInjector {
    /// An injector with checked `rates`, drawing from `rng`.
    pub fn new(rates: FaultRates, rng: ChaCha8Rng) -> Result<Self, FaultError> {
        rates.check()?;
        Ok(Self {
            rates,
            rng,
            counts: FaultCounts::default(),
            intact_seen: false,
        })
    }

    /// What was done so far.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }

    /// Pass one `frame` through the faulty link at `now`: the copies to
    /// send, each with the time to send it.
    ///
    /// ```
    /// use std::time::Duration;
    /// use rand::SeedableRng;
    /// use evobot_proto::robot::{FaultInjector, FaultRates};
    /// let rates = FaultRates { drop: 1.0, ..FaultRates::none() };
    /// let mut f = FaultInjector::new(rates, rand_chacha::ChaCha8Rng::seed_from_u64(1)).unwrap();
    /// assert!(f.apply(b"frame".to_vec(), Duration::ZERO).is_empty());
    /// assert_eq!(f.counts().dropped, 1);
    /// ```
    pub fn apply(&mut self, frame: Vec<u8>, now: Duration) -> Vec<(Duration, Vec<u8>)> {
        let before = self.counts.broken();
        let out = self.fault(frame, now);
        if self.counts.broken() > before {
            self.counts.trailing_broken += 1;
            if !self.intact_seen {
                self.counts.leading_broken += 1;
            }
        } else {
            self.counts.trailing_broken = 0;
            self.intact_seen = true;
        }
        out
    }

    fn fault(&mut self, mut frame: Vec<u8>, now: Duration) -> Vec<(Duration, Vec<u8>)> {
        self.counts.frames += 1;
        if frame.is_empty() {
            return vec![(now, frame)];
        }
        let r = &self.rates;
        let u: f64 = self.rng.random();
        let mut edge = r.corrupt;
        if u < edge {
            self.counts.corrupted += 1;
            let bits = frame.len() * 8;
            let n = self.rng.random_range(1..=r.max_flipped_bits.max(1)) as usize;
            // Distinct bits: flipping one twice would undo the corruption.
            let mut flipped: Vec<usize> = Vec::with_capacity(n);
            while flipped.len() < n.min(bits) {
                let b = self.rng.random_range(0..bits);
                if !flipped.contains(&b) {
                    flipped.push(b);
                    frame[b / 8] ^= 1 << (b % 8);
                }
            }
            return vec![(now, frame)];
        }
        edge += r.drop;
        if u < edge {
            self.counts.dropped += 1;
            return Vec::new();
        }
        edge += r.duplicate;
        if u < edge {
            self.counts.duplicated += 1;
            return vec![(now, frame.clone()), (now, frame)];
        }
        edge += r.delay;
        if u < edge {
            self.counts.delayed += 1;
            return vec![(now + r.delay_by, frame)];
        }
        edge += r.truncate;
        if u < edge && frame.len() > 1 {
            self.counts.truncated += 1;
            let keep = self.rng.random_range(1..frame.len());
            frame.truncate(keep);
            return vec![(now, frame)];
        }
        vec![(now, frame)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rates_are_met_within_binomial_tolerance_and_counted() {
        let rates = FaultRates {
            corrupt: 0.1,
            drop: 0.1,
            duplicate: 0.1,
            delay: 0.1,
            truncate: 0.1,
            max_flipped_bits: 3,
            delay_by: Duration::from_millis(50),
        };
        let mut f = FaultInjector::new(rates, ChaCha8Rng::seed_from_u64(7)).unwrap();
        let n = 20_000u64;
        let frame: Vec<u8> = (0..40).collect();
        let mut sent = 0u64;
        for _ in 0..n {
            let out = f.apply(frame.clone(), Duration::ZERO);
            for (at, bytes) in &out {
                if *at > Duration::ZERO {
                    assert_eq!(*at, Duration::from_millis(50));
                }
                assert!(!bytes.is_empty() && bytes.len() <= frame.len());
            }
            sent += out.len() as u64;
        }
        let c = f.counts();
        assert_eq!(c.frames, n);
        // Each count is Binomial(n, 0.1): sd = sqrt(n * 0.09) = 42; allow 5 sd.
        for k in [c.corrupted, c.dropped, c.duplicated, c.delayed, c.truncated] {
            assert!((k as f64 - 2000.0).abs() < 5.0 * 42.5, "{c:?}");
        }
        assert_eq!(sent, n - c.dropped + c.duplicated);
    }

    #[test]
    fn corruption_always_changes_the_frame() {
        let rates = FaultRates {
            corrupt: 1.0,
            max_flipped_bits: 16,
            ..FaultRates::none()
        };
        let mut f = FaultInjector::new(rates, ChaCha8Rng::seed_from_u64(3)).unwrap();
        for len in [1usize, 2, 5, 64] {
            let frame = vec![0xA5u8; len];
            for _ in 0..200 {
                let out = f.apply(frame.clone(), Duration::ZERO);
                assert_eq!(out.len(), 1);
                assert_ne!(out[0].1, frame);
            }
        }
    }

    #[test]
    fn bad_rates_are_typed_errors() {
        let rng = ChaCha8Rng::seed_from_u64(0);
        let bad = [
            FaultRates {
                corrupt: -0.1,
                ..FaultRates::none()
            },
            FaultRates {
                drop: 1.5,
                ..FaultRates::none()
            },
            FaultRates {
                drop: 0.6,
                corrupt: 0.6,
                ..FaultRates::none()
            },
            FaultRates {
                corrupt: 0.1,
                max_flipped_bits: 0,
                ..FaultRates::none()
            },
        ];
        for r in bad {
            assert!(FaultInjector::new(r, rng.clone()).is_err(), "{r:?}");
        }
    }
}

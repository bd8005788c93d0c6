//! Small worlds for examples, tests and benchmarks.
//!
//! The thesis's own worlds live in `evobot-sim`; these exist so that every
//! `rl-core` item has a runnable example and a test with a known answer.

use crate::env::{Environment, EpisodeStatus, Events, Step, check_action};
use crate::error::{Result, RlError};
use rand::{Rng, RngExt};

/// A deterministic corridor of `len` cells, `0..len`, with two actions.
///
/// Moving past either end is blocked and reported as [`Events::BUMP`]. The
/// corridor never terminates by itself: wrap it in a
/// [`TimeLimit`](crate::time_limit::TimeLimit) or stop at a task's goal.
/// `reset` starts at a uniformly random cell unless a fixed start is set.
///
/// ```
/// use rl_core::env::{Environment, Events};
/// use rl_core::seed::Seed;
/// use rl_core::toy::Corridor;
///
/// let mut env = Corridor::new(3)?.with_start(1);
/// let mut rng = Seed::root(0).rng();
/// assert_eq!(env.reset(&mut rng), 1);
/// assert_eq!(env.step(Corridor::RIGHT, &mut rng)?.state, 2);
/// let blocked = env.step(Corridor::RIGHT, &mut rng)?; // the end wall
/// assert_eq!((blocked.state, blocked.events), (2, Events::BUMP));
/// assert!(env.step(2, &mut rng).is_err()); // only actions 0 and 1
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Corridor {
    len: usize,
    pos: usize,
    start: Option<usize>,
}

impl Corridor {
    /// Move one cell towards 0.
    pub const LEFT: usize = 0;
    /// Move one cell towards `len - 1`.
    pub const RIGHT: usize = 1;

    /// A corridor of `len >= 2` cells.
    pub fn new(len: usize) -> Result<Self> {
        if len < 2 {
            return Err(crate::error::ParamError::OutOfRange {
                name: "corridor length",
                range: "[2, inf)",
                value: len as f64,
            }
            .into());
        }
        Ok(Corridor {
            len,
            pos: 0,
            start: None,
        })
    }

    /// Always start at `cell` (taken modulo the length).
    pub fn with_start(mut self, cell: usize) -> Self {
        self.start = Some(cell % self.len);
        self
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always `false`: a corridor has at least two cells.
    pub fn is_empty(&self) -> bool {
        false
    }
}

impl Environment for Corridor {
    type State = usize;

    fn num_actions(&self) -> usize {
        2
    }

    fn state(&self) -> &usize {
        &self.pos
    }

    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> usize {
        self.pos = match self.start {
            Some(s) => s,
            None => rng.random_range(0..self.len),
        };
        self.pos
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, _rng: &mut R) -> Result<Step<usize>> {
        check_action(action, 2)?;
        let (next, blocked) = match action {
            Corridor::LEFT if self.pos == 0 => (0, true),
            Corridor::LEFT => (self.pos - 1, false),
            _ if self.pos + 1 == self.len => (self.pos, true),
            _ => (self.pos + 1, false),
        };
        self.pos = next;
        Ok(Step {
            state: next,
            events: if blocked { Events::BUMP } else { Events::NONE },
            status: EpisodeStatus::Running,
        })
    }
}

/// A corridor whose last cell is an absorbing terminal state, with a slip:
/// with probability `slip` the agent moves the other way. Used to test
/// stochastic dynamics and environment-level termination.
///
/// ```
/// use rl_core::env::{Environment, EpisodeStatus};
/// use rl_core::params::Probability;
/// use rl_core::seed::Seed;
/// use rl_core::toy::SlipperyCorridor;
///
/// let mut env = SlipperyCorridor::new(4, Probability::new(0.2)?)?;
/// let mut rng = Seed::root(0).rng();
/// env.reset(&mut rng);
/// // Moving right (slipping left now and then) ends in the last cell.
/// while env.step(1, &mut rng)?.status != EpisodeStatus::Terminated {}
/// assert_eq!(*env.state(), 3);
/// assert!(env.step(1, &mut rng).is_err()); // ended: reset first
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct SlipperyCorridor {
    inner: Corridor,
    slip: f64,
    done: bool,
}

impl SlipperyCorridor {
    /// A corridor of `len` cells whose moves slip with probability `slip`.
    pub fn new(len: usize, slip: crate::params::Probability) -> Result<Self> {
        Ok(SlipperyCorridor {
            inner: Corridor::new(len)?,
            slip: slip.get(),
            done: false,
        })
    }
}

impl Environment for SlipperyCorridor {
    type State = usize;

    fn num_actions(&self) -> usize {
        2
    }

    fn state(&self) -> &usize {
        self.inner.state()
    }

    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> usize {
        self.done = false;
        // Never start in the terminal cell.
        self.inner.pos = rng.random_range(0..self.inner.len - 1);
        self.inner.pos
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, rng: &mut R) -> Result<Step<usize>> {
        check_action(action, 2)?;
        if self.done {
            return Err(RlError::EpisodeOver);
        }
        let slipped = rng.random_bool(self.slip);
        let mut step = self
            .inner
            .step(if slipped { 1 - action } else { action }, rng)?;
        if step.state + 1 == self.inner.len {
            step.status = EpisodeStatus::Terminated;
            self.done = true;
        }
        Ok(step)
    }
}

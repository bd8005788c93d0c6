//! Mountain cars: the ch. 4 variant (thesis section 4.4.2, Fig. 4.6) and
//! the classic task exactly as Gymnasium's `MountainCar-v0` steps it.
//!
//! Both cars share the state [`CarState`] (position and velocity along x),
//! the actions (0 = push towards -x, 1 = no push, 2 = push towards +x,
//! Gymnasium's numbering; the thesis lists the same three actions in the
//! order +x, -x, none) and the goal task [`CarGoal`] (a box of positions
//! and velocities). Rewards belong to tasks, as everywhere in this project.
//!
//! # The classic car ([`MountainCar`])
//!
//! Gymnasium's `MountainCarEnv.step`, operation for operation in `f64`:
//!
//! ```text
//! v <- clip(v + ((a - 1) * 0.001 + cos(3 x) * (-0.0025)), -0.07, 0.07)
//! x <- clip(x + v, -1.2, 0.6)
//! if x == -1.2 and v < 0: v <- 0
//! terminated <- x >= 0.5 and v >= 0
//! ```
//!
//! Gymnasium keeps `(x, v)` as `float64` and returns the observation cast to
//! `float32`; [`MountainCar::observation`] does the same cast. Reset draws
//! `x` uniformly from `[-0.6, -0.4)` with `v = 0`; `MountainCar-v0` adds a
//! 200-step time limit ([`MountainCar::v0`] wraps the car in
//! [`TimeLimit`]). The reward is -1 on every step ([`MountainCar::task`]).
//! The test `tests/mountain_car.rs` replays episodes recorded from Gymnasium
//! 1.4.0 (`fixtures/record_gymnasium.py`) and compares every state and
//! observation bit for bit.
//!
//! # The ch. 4 variant ([`MountainCarVariant`])
//!
//! The thesis gives the profile `y = exp(-0.5 x) sin(4 x)`, the three
//! actions, the rewards (+100 at the task's point, -1 otherwise), the
//! discretisation (120 positions x 100 velocities) and two facts: T is
//! higher than B and the average slope leading to T is steeper. It gives no
//! ranges, start states, physics constants or positions of B and T
//! (DESIGN.md open point 6). Our choices, all fields of
//! [`MountainCarVariantParams`]:
//!
//! - **Where B and T sit.** The profile's stationary points are where
//!   `tan(4x) = 8`, i.e. `x = (atan(8) + k pi) / 4`. We take three
//!   consecutive ones: the summit **T** at `x_T = atan(8)/4 = 0.36161`
//!   (height 0.8282), the trough at `x_0 = (atan(8) + pi)/4 = 1.14701`
//!   (height -0.5592) and the summit **B** at
//!   `x_B = (atan(8) + 2 pi)/4 = 1.93241` (height 0.3776). T lies to the
//!   left of the trough and B to the right; T is 1.387 above the trough and
//!   B 0.937, over the same horizontal distance pi/4, so T is higher and its
//!   average slope steeper (1.77 against 1.19), as the thesis says. Because
//!   the amplitude decays as `exp(-0.5 x)`, in any summit-trough-summit
//!   triple the left summit is the higher one and its side the steeper, so T
//!   must be the left summit; of the possible triples we take the first one
//!   at positive x.
//! - **Range.** Positions `[x_T, x_B]`: the world ends at the two summits.
//!   A step that would pass a summit stops the car on it with its velocity
//!   zeroed (Gymnasium's rule at its left edge, applied at both edges). The
//!   slope is zero there, so the car can rest on a summit, push back down,
//!   or hold its place by pushing outwards, and no state is a trap; beyond a
//!   summit the profile falls again and a car there could never return
//!   against gravity. Velocities `[-0.07, 0.07]`, Gymnasium's bound.
//! - **Goals.** "Visiting point B" is `x >= x_B`, "visiting point T" is
//!   `x <= x_T` ([`MountainCarVariant::point_b_task`],
//!   [`MountainCarVariant::point_t_task`]): reached exactly when the car
//!   gets onto the summit. The world never ends an episode itself; the
//!   thesis ends a behaviour episode at the primary goal B, which the
//!   experiment decides with the task's `is_goal`.
//! - **Physics.** `v <- clip(v + force (a - 1) - gravity y'(x), -0.07, 0.07)`,
//!   `x <- x + v` then the summit rule, with
//!   `y'(x) = exp(-0.5 x) (4 cos 4x - 0.5 sin 4x)` the slope of the
//!   profile. Gymnasium's car has height `sin(3x)` and gravity term
//!   `0.0025 cos(3x) = (0.0025 / 3) d/dx sin(3x)`; so we keep its force
//!   0.001 and take `gravity = 0.0025 / 3`, which is Gymnasium's physics on
//!   the new profile (our step reduces to Gymnasium's for `y = sin(3x)`).
//!   The car is under-powered: the steepest slopes are 1.88 on B's side
//!   and -2.79 on T's, so gravity (up to 0.00157 and 0.00232 per step)
//!   beats the force 0.001, and pushing one way from the trough never
//!   reaches either summit; pushing in the direction of motion reaches a
//!   summit in about 75-90 steps.
//! - **Start.** Position uniform in `[x_0 - 0.1, x_0 + 0.1)` around the
//!   trough, velocity 0 (Gymnasium's start is a 0.2-wide interval near its
//!   trough, velocity 0).
//! - **Discretisation.** The dynamics are continuous (snapping the state to
//!   the grid would freeze the car: a velocity below half a position cell,
//!   0.0065, would never move it); the agent sees the state through
//!   [`CarGrid`]: 120 equal position bins over `[x_T, x_B]` times 100 equal
//!   velocity bins over `[-0.07, 0.07]`, one active feature per cell
//!   (tabular, 12 000 states).

use rand::{Rng, RngExt};
use rl_core::env::{Environment, EpisodeStatus, Events, Step, Transition, check_action};
use rl_core::features::{ActiveFeatures, BinSpec, FeatureMap};
use rl_core::task::{GoalRewards, Task};
use rl_core::time_limit::TimeLimit;
use rl_core::{ParamError, Result, RlError};
use serde::{Deserialize, Serialize};

/// Push towards -x.
pub const PUSH_LEFT: usize = 0;
/// No push.
pub const NO_PUSH: usize = 1;
/// Push towards +x.
pub const PUSH_RIGHT: usize = 2;
/// Number of actions.
pub const ACTIONS: usize = 3;

/// The state of a car: position and velocity along x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CarState {
    /// Position.
    pub position: f64,
    /// Velocity, position units per step.
    pub velocity: f64,
}

impl CarState {
    /// The state at `position` moving at `velocity`.
    pub const fn new(position: f64, velocity: f64) -> Self {
        CarState { position, velocity }
    }

    /// `[position, velocity]`, e.g. for [`rl_core::features::OneHotBins`].
    pub fn to_array(self) -> [f64; 2] {
        [self.position, self.velocity]
    }

    fn check_finite(self) -> Result<Self> {
        for v in [self.position, self.velocity] {
            if !v.is_finite() {
                return Err(RlError::NonFinite {
                    what: "car state",
                    value: v,
                });
            }
        }
        Ok(self)
    }
}

/// A goal over car states: a closed box of positions and velocities,
/// scored with [`GoalRewards`] (cars never bump, so `bump` only matters if
/// a wrapper adds bump events).
///
/// ```
/// use evobot_sim::mountain_car::{CarGoal, CarState, VARIANT_REWARDS};
/// use rl_core::task::Task;
///
/// let goal = CarGoal::at_least(0.5, VARIANT_REWARDS).with_min_velocity(0.0);
/// assert!(goal.is_goal(&CarState::new(0.55, 0.01)));
/// assert!(!goal.is_goal(&CarState::new(0.55, -0.01)));
/// assert!(!goal.is_goal(&CarState::new(0.45, 0.01)));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CarGoal {
    /// Smallest goal position.
    pub min_position: f64,
    /// Largest goal position.
    pub max_position: f64,
    /// Smallest goal velocity.
    pub min_velocity: f64,
    /// Largest goal velocity.
    pub max_velocity: f64,
    /// The reward structure.
    pub rewards: GoalRewards,
}

impl CarGoal {
    /// Goal: `position >= threshold`, any velocity.
    pub fn at_least(threshold: f64, rewards: GoalRewards) -> Self {
        CarGoal {
            min_position: threshold,
            max_position: f64::INFINITY,
            min_velocity: f64::NEG_INFINITY,
            max_velocity: f64::INFINITY,
            rewards,
        }
    }

    /// Goal: `position <= threshold`, any velocity.
    pub fn at_most(threshold: f64, rewards: GoalRewards) -> Self {
        CarGoal {
            min_position: f64::NEG_INFINITY,
            max_position: threshold,
            ..CarGoal::at_least(f64::NEG_INFINITY, rewards)
        }
    }

    /// Also require `velocity >= v`.
    pub fn with_min_velocity(mut self, v: f64) -> Self {
        self.min_velocity = v;
        self
    }

    /// Whether `s` lies in the goal box.
    #[inline]
    pub fn contains(&self, s: &CarState) -> bool {
        s.position >= self.min_position
            && s.position <= self.max_position
            && s.velocity >= self.min_velocity
            && s.velocity <= self.max_velocity
    }
}

impl Task<CarState> for CarGoal {
    fn reward(&self, t: &Transition<'_, CarState>) -> f64 {
        self.rewards.score(self.contains(t.next_state), t.events)
    }

    fn is_goal(&self, state: &CarState) -> bool {
        self.contains(state)
    }
}

/// The thesis's mountain car rewards: +100 at the task's point, -1
/// otherwise (no bumps).
pub const VARIANT_REWARDS: GoalRewards = GoalRewards {
    goal: 100.0,
    bump: -1.0,
    step: -1.0,
};

/// Gymnasium's `MountainCar-v0` reward: -1 on every step, the goal step
/// included.
pub const GYM_REWARDS: GoalRewards = GoalRewards {
    goal: -1.0,
    bump: -1.0,
    step: -1.0,
};

/// The classic mountain car, stepped exactly as Gymnasium's
/// `MountainCarEnv` (see the [module docs](self)); terminates at the goal.
///
/// ```
/// use evobot_sim::mountain_car::{CarState, MountainCar, PUSH_RIGHT};
/// use rl_core::prelude::*;
///
/// let mut car = MountainCar::v0()?; // with the 200-step limit
/// let mut rng = Seed::root(0).rng();
/// let s = car.reset(&mut rng);
/// assert!((-0.6..-0.4).contains(&s.position) && s.velocity == 0.0);
/// let step = car.step(PUSH_RIGHT, &mut rng)?;
/// assert_eq!(step.status, EpisodeStatus::Running);
///
/// // Replaying from an exact state:
/// let mut car = MountainCar::new().with_start(CarState::new(0.49, 0.02))?;
/// car.reset(&mut rng);
/// assert_eq!(car.step(PUSH_RIGHT, &mut rng)?.status, EpisodeStatus::Terminated);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct MountainCar {
    state: CarState,
    fixed_start: Option<CarState>,
    done: bool,
}

impl Default for MountainCar {
    fn default() -> Self {
        Self::new()
    }
}

impl MountainCar {
    /// Smallest position.
    pub const MIN_POSITION: f64 = -1.2;
    /// Largest position.
    pub const MAX_POSITION: f64 = 0.6;
    /// Largest speed.
    pub const MAX_SPEED: f64 = 0.07;
    /// Goal position.
    pub const GOAL_POSITION: f64 = 0.5;
    /// Goal velocity (`MountainCar-v0` uses 0).
    pub const GOAL_VELOCITY: f64 = 0.0;
    /// Engine force per step.
    pub const FORCE: f64 = 0.001;
    /// Gravity coefficient (of `cos(3x)`).
    pub const GRAVITY: f64 = 0.0025;
    /// `MountainCar-v0`'s time limit.
    pub const MAX_EPISODE_STEPS: usize = 200;

    /// A car that must be [reset](Environment::reset) before it is stepped.
    pub fn new() -> Self {
        MountainCar {
            state: CarState::new(-0.5, 0.0),
            fixed_start: None,
            done: true,
        }
    }

    /// `MountainCar-v0`: the car with a 200-step [`TimeLimit`].
    pub fn v0() -> Result<TimeLimit<MountainCar>> {
        TimeLimit::new(Self::new(), Self::MAX_EPISODE_STEPS)
    }

    /// Every reset starts exactly at `start` (finite) instead of a random
    /// state: how a recorded Gymnasium episode is replayed.
    pub fn with_start(mut self, start: CarState) -> Result<Self> {
        self.fixed_start = Some(start.check_finite()?);
        Ok(self)
    }

    /// Sets the state exactly (any finite values, as Gymnasium allows) and
    /// starts a new episode from it.
    pub fn set_state(&mut self, state: CarState) -> Result<()> {
        self.state = state.check_finite()?;
        self.done = false;
        Ok(())
    }

    /// The observation Gymnasium returns: the state cast to `f32`.
    pub fn observation(&self) -> [f32; 2] {
        [self.state.position as f32, self.state.velocity as f32]
    }

    /// The goal: `position >= 0.5` and `velocity >= 0`.
    pub fn is_goal(s: &CarState) -> bool {
        s.position >= Self::GOAL_POSITION && s.velocity >= Self::GOAL_VELOCITY
    }

    /// Gymnasium's task: the goal box, reward -1 on every step.
    pub fn task() -> CarGoal {
        CarGoal::at_least(Self::GOAL_POSITION, GYM_REWARDS).with_min_velocity(Self::GOAL_VELOCITY)
    }

    /// One step of Gymnasium's arithmetic, without checks.
    pub fn dynamics(s: CarState, action: usize) -> CarState {
        let (mut position, mut velocity) = (s.position, s.velocity);
        // `velocity += (action - 1) * force + cos(3 * position) * (-gravity)`
        velocity += (action as f64 - 1.0) * Self::FORCE + (3.0 * position).cos() * (-Self::GRAVITY);
        velocity = velocity.clamp(-Self::MAX_SPEED, Self::MAX_SPEED);
        position += velocity;
        position = position.clamp(Self::MIN_POSITION, Self::MAX_POSITION);
        if position == Self::MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        CarState { position, velocity }
    }
}

impl Environment for MountainCar {
    type State = CarState;

    fn num_actions(&self) -> usize {
        ACTIONS
    }

    fn state(&self) -> &CarState {
        &self.state
    }

    /// Position uniform in `[-0.6, -0.4)`, velocity 0 (or the fixed start).
    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> CarState {
        self.state = match self.fixed_start {
            Some(s) => s,
            None => CarState::new(rng.random_range(-0.6..-0.4), 0.0),
        };
        self.done = false;
        self.state
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, _rng: &mut R) -> Result<Step<CarState>> {
        check_action(action, ACTIONS)?;
        if self.done {
            return Err(RlError::EpisodeOver);
        }
        self.state = Self::dynamics(self.state, action);
        let status = if Self::is_goal(&self.state) {
            self.done = true;
            EpisodeStatus::Terminated
        } else {
            EpisodeStatus::Running
        };
        Ok(Step {
            state: self.state,
            events: Events::NONE,
            status,
        })
    }
}

/// The profile of the ch. 4 variant: `y = exp(-0.5 x) sin(4 x)`.
///
/// ```
/// use evobot_sim::mountain_car::height;
/// assert_eq!(height(0.0), 0.0);
/// ```
#[inline]
pub fn height(x: f64) -> f64 {
    (-0.5 * x).exp() * (4.0 * x).sin()
}

/// The slope of the profile: `dy/dx = exp(-0.5 x) (4 cos 4x - 0.5 sin 4x)`.
///
/// ```
/// use evobot_sim::mountain_car::{height, slope};
/// let (x, h) = (0.8, 1e-6);
/// let numeric = (height(x + h) - height(x - h)) / (2.0 * h);
/// assert!((slope(x) - numeric).abs() < 1e-8);
/// ```
#[inline]
pub fn slope(x: f64) -> f64 {
    (-0.5 * x).exp() * (4.0 * (4.0 * x).cos() - 0.5 * (4.0 * x).sin())
}

/// Every constant of the ch. 4 variant (see the [module docs](self) for the
/// reasons behind [`MountainCarVariantParams::thesis`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MountainCarVariantParams {
    /// Smallest position: the summit T, `atan(8)/4`.
    pub min_position: f64,
    /// Largest position: the summit B, `(atan(8) + 2 pi)/4`.
    pub max_position: f64,
    /// Speed bound: velocities lie in `[-max_speed, max_speed]` (0.07).
    pub max_speed: f64,
    /// Engine force per step (0.001).
    pub force: f64,
    /// Coefficient of the slope in the gravity term (0.0025 / 3).
    pub gravity: f64,
    /// Starts: position uniform in `[start_low, start_high)`.
    pub start_low: f64,
    /// See `start_low`.
    pub start_high: f64,
    /// "Visiting point B": `position >= point_b`.
    pub point_b: f64,
    /// "Visiting point T": `position <= point_t`.
    pub point_t: f64,
    /// Position bins of the discretised state (120).
    pub position_bins: usize,
    /// Velocity bins of the discretised state (100).
    pub velocity_bins: usize,
}

impl MountainCarVariantParams {
    /// Our constants for the thesis's variant.
    ///
    /// ```
    /// use evobot_sim::mountain_car::{height, MountainCarVariantParams};
    /// let p = MountainCarVariantParams::thesis();
    /// assert!(height(p.point_t) > height(p.point_b)); // T is higher than B
    /// assert_eq!((p.position_bins, p.velocity_bins), (120, 100));
    /// ```
    pub fn thesis() -> Self {
        let a = 8f64.atan();
        let pi = std::f64::consts::PI;
        let x_t = a / 4.0;
        let trough = (a + pi) / 4.0;
        let x_b = (a + 2.0 * pi) / 4.0;
        MountainCarVariantParams {
            min_position: x_t,
            max_position: x_b,
            max_speed: 0.07,
            force: 0.001,
            gravity: 0.0025 / 3.0,
            start_low: trough - 0.1,
            start_high: trough + 0.1,
            point_b: x_b,
            point_t: x_t,
            position_bins: 120,
            velocity_bins: 100,
        }
    }

    /// The trough between T and B: `(atan(8) + pi)/4`.
    pub fn trough() -> f64 {
        (8f64.atan() + std::f64::consts::PI) / 4.0
    }

    /// Checks that every value is finite, the ranges are ordered and
    /// non-empty, the start interval lies inside the position range, the
    /// speeds and forces are positive (gravity non-negative) and the bin
    /// counts are at least 1.
    pub fn validate(&self) -> Result<()> {
        let p = self;
        for (name, v) in [
            ("min_position", p.min_position),
            ("max_position", p.max_position),
            ("max_speed", p.max_speed),
            ("force", p.force),
            ("gravity", p.gravity),
            ("start_low", p.start_low),
            ("start_high", p.start_high),
            ("point_b", p.point_b),
            ("point_t", p.point_t),
        ] {
            if !v.is_finite() {
                return Err(ParamError::NotFinite { name, value: v }.into());
            }
        }
        let out = |name, range, value| Err(ParamError::OutOfRange { name, range, value }.into());
        if p.max_position <= p.min_position {
            return out("max_position", "(min_position, inf)", p.max_position);
        }
        if p.max_speed <= 0.0 {
            return out("max_speed", "(0, inf)", p.max_speed);
        }
        if p.force <= 0.0 {
            return out("force", "(0, inf)", p.force);
        }
        if p.gravity < 0.0 {
            return out("gravity", "[0, inf)", p.gravity);
        }
        if !(p.min_position <= p.start_low && p.start_low < p.start_high) {
            return out("start_low", "[min_position, start_high)", p.start_low);
        }
        if p.start_high > p.max_position {
            return out("start_high", "(start_low, max_position]", p.start_high);
        }
        rl_core::params::nonzero("position_bins", p.position_bins)?;
        rl_core::params::nonzero("velocity_bins", p.velocity_bins)?;
        Ok(())
    }
}

/// The ch. 4 mountain car variant as an [`Environment`]; it never ends an
/// episode by itself.
///
/// ```
/// use evobot_sim::mountain_car::{MountainCarVariant, PUSH_LEFT, PUSH_RIGHT};
/// use rl_core::prelude::*;
///
/// let mut car = MountainCarVariant::thesis();
/// let mut rng = Seed::root(0).rng();
/// let b = car.point_b_task();
/// let mut s = car.reset(&mut rng);
/// // Pumping energy (push in the direction of motion) gets out of the trough.
/// let mut steps = 0;
/// while !b.is_goal(&s) && !car.point_t_task().is_goal(&s) {
///     s = car.step(if s.velocity >= 0.0 { PUSH_RIGHT } else { PUSH_LEFT }, &mut rng)?.state;
///     steps += 1;
/// }
/// assert!(steps < 200);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct MountainCarVariant {
    params: MountainCarVariantParams,
    state: CarState,
    fixed_start: Option<CarState>,
}

impl MountainCarVariant {
    /// The variant with [`MountainCarVariantParams::thesis`].
    pub fn thesis() -> Self {
        Self::new(MountainCarVariantParams::thesis()).expect("the thesis parameters are valid")
    }

    /// A variant with `params` (checked by
    /// [`MountainCarVariantParams::validate`]).
    pub fn new(params: MountainCarVariantParams) -> Result<Self> {
        params.validate()?;
        Ok(MountainCarVariant {
            state: CarState::new(0.5 * (params.start_low + params.start_high), 0.0),
            params,
            fixed_start: None,
        })
    }

    /// The constants.
    pub fn params(&self) -> &MountainCarVariantParams {
        &self.params
    }

    /// Every reset starts exactly at `start` (which [`Self::set_state`]
    /// must accept).
    pub fn with_start(mut self, start: CarState) -> Result<Self> {
        self.set_state(start)?;
        self.fixed_start = Some(start);
        Ok(self)
    }

    /// Sets the state exactly; the position must lie in the range and the
    /// velocity within the speed bound.
    pub fn set_state(&mut self, s: CarState) -> Result<()> {
        let p = &self.params;
        s.check_finite()?;
        if !(p.min_position..=p.max_position).contains(&s.position) {
            return Err(ParamError::OutOfRange {
                name: "position",
                range: "[min_position, max_position]",
                value: s.position,
            }
            .into());
        }
        if s.velocity.abs() > p.max_speed {
            return Err(ParamError::OutOfRange {
                name: "velocity",
                range: "[-max_speed, max_speed]",
                value: s.velocity,
            }
            .into());
        }
        self.state = s;
        Ok(())
    }

    /// "Visiting point B" (the primary task): `position >= point_b`, +100 /
    /// -1.
    pub fn point_b_task(&self) -> CarGoal {
        CarGoal::at_least(self.params.point_b, VARIANT_REWARDS)
    }

    /// "Visiting point T" (the secondary task): `position <= point_t`, +100
    /// / -1.
    pub fn point_t_task(&self) -> CarGoal {
        CarGoal::at_most(self.params.point_t, VARIANT_REWARDS)
    }

    /// The tabular features over the discretised state.
    pub fn features(&self) -> CarGrid {
        CarGrid::for_variant(&self.params).expect("validated parameters make valid bins")
    }

    /// One step of the dynamics, without checks.
    pub fn dynamics(&self, s: CarState, action: usize) -> CarState {
        let p = &self.params;
        let push = (action as f64 - 1.0) * p.force;
        let mut velocity =
            (s.velocity + push - p.gravity * slope(s.position)).clamp(-p.max_speed, p.max_speed);
        let mut position = s.position + velocity;
        if position <= p.min_position {
            position = p.min_position;
            velocity = velocity.max(0.0);
        } else if position >= p.max_position {
            position = p.max_position;
            velocity = velocity.min(0.0);
        }
        CarState { position, velocity }
    }
}

impl Environment for MountainCarVariant {
    type State = CarState;

    fn num_actions(&self) -> usize {
        ACTIONS
    }

    fn state(&self) -> &CarState {
        &self.state
    }

    /// Position uniform in `[start_low, start_high)`, velocity 0 (or the
    /// fixed start).
    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> CarState {
        self.state = match self.fixed_start {
            Some(s) => s,
            None => CarState::new(
                rng.random_range(self.params.start_low..self.params.start_high),
                0.0,
            ),
        };
        self.state
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, _rng: &mut R) -> Result<Step<CarState>> {
        check_action(action, ACTIONS)?;
        self.state = self.dynamics(self.state, action);
        Ok(Step {
            state: self.state,
            events: Events::NONE,
            status: EpisodeStatus::Running,
        })
    }
}

/// Tabular features over a grid of position x velocity bins: the one
/// active feature of a state is `position_bin * velocity_bins +
/// velocity_bin`. Values outside the ranges fall in the end bins.
///
/// ```
/// use evobot_sim::mountain_car::{CarState, MountainCarVariant};
/// use rl_core::features::FeatureMap;
///
/// let car = MountainCarVariant::thesis();
/// let grid = car.features();
/// assert_eq!(grid.dim(), 12_000);
/// let p = car.params();
/// assert_eq!(grid.cell(&CarState::new(p.min_position, -0.07))?, (0, 0));
/// assert_eq!(grid.cell(&CarState::new(p.max_position, 0.07))?, (119, 99));
/// assert_eq!(grid.features(&CarState::new(p.max_position, 0.07))?.indices(), &[11_999]);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CarGrid {
    position: BinSpec,
    velocity: BinSpec,
}

impl CarGrid {
    /// A grid of `position` x `velocity` bins.
    pub fn new(position: BinSpec, velocity: BinSpec) -> Self {
        CarGrid { position, velocity }
    }

    /// The variant's 120 x 100 grid over its position and velocity ranges.
    pub fn for_variant(p: &MountainCarVariantParams) -> Result<Self> {
        Ok(CarGrid {
            position: BinSpec::new(p.min_position, p.max_position, p.position_bins)?,
            velocity: BinSpec::new(-p.max_speed, p.max_speed, p.velocity_bins)?,
        })
    }

    /// The `(position bin, velocity bin)` of `s`.
    pub fn cell(&self, s: &CarState) -> Result<(usize, usize)> {
        Ok((
            self.position.bin(s.position)?,
            self.velocity.bin(s.velocity)?,
        ))
    }
}

impl FeatureMap<CarState> for CarGrid {
    fn dim(&self) -> usize {
        self.position.bins() * self.velocity.bins()
    }

    fn write(&self, s: &CarState, out: &mut ActiveFeatures) -> Result<()> {
        out.expect_dim(FeatureMap::<CarState>::dim(self))?;
        let (i, j) = self.cell(s)?;
        out.clear();
        out.push(i * self.velocity.bins() + j)
    }
}

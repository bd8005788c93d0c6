//! The ch. 4 navigation world (thesis section 4.4.1, Fig. 4.3).
//!
//! A grid world in the manner of Sutton's puddle world: the agent knows its
//! cell exactly, has nine actions (the eight compass moves of one cell and
//! hold) and feels a bump when a move is blocked. Two locations matter: the
//! primary goal **B** and the secondary goal **T**, which lies far from B and
//! is walled in on all sides but one, so that a behaviour greedy for B
//! rarely visits it (the thesis measures the fraction of behaviour steps
//! that reach T's goal, rho = 0.0065).
//!
//! The world only holds the dynamics. Rewards belong to tasks: [`CellGoal`]
//! gives +100 on entering its goal cell, -100 for a bump and -10 otherwise
//! ([`GoalRewards::NAVIGATION`]). The world never ends an episode by itself;
//! the thesis ends a behaviour episode when the primary task's goal is
//! reached, which the experiment decides with `primary_task().is_goal(..)`
//! (a goal is terminal *for its task*, see [`rl_core::task`]).
//!
//! # Choices where the thesis is silent
//!
//! - **Size and layout.** The thesis gives neither; [`NavLayout::thesis`] is
//!   our 20 x 20 grid (the ch. 3 world is 30 x 30 units with 1.6-unit moves,
//!   about 19 moves across, so 20 cells across keeps the same scale of
//!   trajectories). Coordinates: `x` is the column (0 at the left), `y` the
//!   row (0 at the bottom); the text form prints the top row (`y = 19`)
//!   first. B is at (16, 4), in the lower right, behind a vertical bar
//!   (x = 13, y = 0..=7) that reaches the bottom edge, and below a
//!   horizontal bar (y = 10, x = 4..=15): as in the puddle world, from much
//!   of the grid the agent must first move away from B to get around the
//!   bars. T is at (2, 16), in the upper left, about 14 cells from B. T's
//!   eight neighbours are obstacles except the one to its north, (2, 17):
//!   the pocket opens towards the top wall, away from B, so T can only be
//!   entered by a move south from (2, 17) (intended, or a slip of a move
//!   from (2, 17)). A behaviour greedy for B moves down and right, away from
//!   the opening.
//! - **Actions.** `0..8` are the compass moves counter-clockwise from east
//!   (E, NE, N, NW, W, SW, S, SE), as in the ch. 3 world, and
//!   [`NavGrid::HOLD`] = 8.
//! - **The 20 % deviation.** With probability 0.8 ([`NavParams::slip`] =
//!   0.2) the intended displacement `(dx, dy)` happens. Otherwise the
//!   realised displacement is drawn uniformly from the moves `(dx', dy')`
//!   that are *not* the intended one, differ from it by at most 1 in x and in
//!   y, and stay within the thesis's maximum speed of 1 cell per step
//!   (`|dx'|, |dy'| <= 1`). That is 5 alternatives for a move along an axis,
//!   3 for a diagonal move and all 8 moves for hold. So "the x- and
//!   y-coordinates deviate from their intended values by 1 unit": one or
//!   both coordinates are off by exactly one, and the intended move happens
//!   exactly 80 % of the time.
//! - **Blocking.** A realised move whose destination is outside the grid or
//!   an obstacle leaves the agent where it is and carries
//!   [`Events::BUMP`]. Only the destination is tested: a diagonal move
//!   between two obstacles that touch at a corner is allowed (no layout
//!   cell of [`NavLayout::thesis`] depends on this). Hold never bumps
//!   unless it slips into a wall.
//! - **Goals.** Each goal is one cell. The goal cells are free cells: the
//!   agent can stand on them, and holding there keeps scoring +100 in the
//!   thesis's evaluation (eq. 3.6), which does not stop at the goal.
//! - **Starts.** [`Environment::reset`] draws a start uniformly from the free
//!   cells that are neither B nor T (the thesis's random non-goal starts).
//! - **Features.** Tabular: one feature per cell, index `y * width + x`
//!   ([`NavFeatures`]); obstacle cells have indices but are never visited.

use rand::{Rng, RngExt};
use rl_core::env::{Environment, EpisodeStatus, Events, Step, Transition, check_action};
use rl_core::features::{ActiveFeatures, FeatureMap};
use rl_core::params::Probability;
use rl_core::task::{GoalRewards, Task};
use rl_core::{Result, RlError};
use serde::{Deserialize, Serialize};

/// A cell of the grid: `x` is the column (0 at the left), `y` the row (0 at
/// the bottom).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    /// Column.
    pub x: usize,
    /// Row, counted from the bottom.
    pub y: usize,
}

impl Cell {
    /// The cell at column `x`, row `y`.
    pub const fn new(x: usize, y: usize) -> Self {
        Cell { x, y }
    }
}

/// A layout that could not be built or a cell that cannot be occupied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// The text has no rows or the rows are empty.
    #[error("the layout is empty")]
    Empty,
    /// A row of the text has a different length from the first.
    #[error("row {row} has {len} cells, expected {expected}")]
    Ragged {
        /// Row of the text (0 = top).
        row: usize,
        /// Its length.
        len: usize,
        /// The length of the first row.
        expected: usize,
    },
    /// A character other than `.`, `#`, `B` or `T`.
    #[error("unknown character {ch:?} at ({x}, {y})")]
    UnknownChar {
        /// The character.
        ch: char,
        /// Its column.
        x: usize,
        /// Its row, counted from the bottom.
        y: usize,
    },
    /// A goal (`B` or `T`) is missing or appears more than once.
    #[error("goal {goal:?} must appear exactly once, found {count}")]
    Goal {
        /// `'B'` or `'T'`.
        goal: char,
        /// How many times it appears.
        count: usize,
    },
    /// The cell is outside the grid or an obstacle.
    #[error("cell ({x}, {y}) is outside the grid or an obstacle")]
    Blocked {
        /// Column.
        x: usize,
        /// Row.
        y: usize,
    },
    /// Every free cell is a goal: there is nowhere to start.
    #[error("no free non-goal cell to start from")]
    NoStart,
}

/// Where things are: the grid, its obstacles and the two goals, as data.
///
/// The text form has one line per row, the top row first, with `.` for a
/// free cell, `#` for an obstacle, `B` for the primary goal and `T` for the
/// secondary goal. [`NavLayout::render`] writes the same form back.
///
/// ```
/// use evobot_sim::nav_grid::{Cell, NavLayout};
///
/// let layout = NavLayout::parse("..T\n.#.\nB..")?;
/// assert_eq!((layout.width(), layout.height()), (3, 3));
/// assert_eq!(layout.primary(), Cell::new(0, 0));
/// assert_eq!(layout.secondary(), Cell::new(2, 2));
/// assert!(layout.is_obstacle(Cell::new(1, 1)));
/// assert_eq!(layout.render(), "..T\n.#.\nB..\n");
/// # Ok::<(), evobot_sim::nav_grid::LayoutError>(())
/// ```
///
/// Serde writes a layout as its text form and checks it on reading, so a
/// deserialised layout is always valid.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct NavLayout {
    width: usize,
    height: usize,
    /// Row-major from the bottom row: `obstacles[y * width + x]`.
    obstacles: Vec<bool>,
    primary: Cell,
    secondary: Cell,
}

impl TryFrom<String> for NavLayout {
    type Error = LayoutError;

    fn try_from(text: String) -> Result<Self, LayoutError> {
        NavLayout::parse(&text)
    }
}

impl From<NavLayout> for String {
    fn from(layout: NavLayout) -> String {
        layout.render()
    }
}

/// The text of [`NavLayout::thesis`].
pub const THESIS_LAYOUT: &str = "\
....................
....................
.#.#................
.#T#................
.###................
....................
....................
....................
....................
....############....
....................
....................
.............#......
.............#......
.............#......
.............#..B...
.............#......
.............#......
.............#......
.............#......
";

impl NavLayout {
    /// Our layout of Fig. 4.3 (the thesis gives none): 20 x 20 cells, B at
    /// (16, 4) behind a vertical bar, T at (2, 16) in a pocket open only to
    /// the north. See the [module docs](self) for the reasons.
    ///
    /// ```
    /// use evobot_sim::nav_grid::{Cell, NavLayout};
    /// let layout = NavLayout::thesis();
    /// assert_eq!((layout.width(), layout.height()), (20, 20));
    /// assert_eq!(layout.primary(), Cell::new(16, 4));
    /// assert_eq!(layout.secondary(), Cell::new(2, 16));
    /// ```
    pub fn thesis() -> Self {
        Self::parse(THESIS_LAYOUT).expect("the thesis layout parses")
    }

    /// Parses the text form (see [`NavLayout`]). Trailing blank lines and
    /// whitespace at line ends are ignored.
    pub fn parse(text: &str) -> Result<Self, LayoutError> {
        let mut rows: Vec<&str> = text.lines().map(str::trim_end).collect();
        while rows.last().is_some_and(|r| r.is_empty()) {
            rows.pop();
        }
        let height = rows.len();
        let width = rows.first().map_or(0, |r| r.chars().count());
        if height == 0 || width == 0 {
            return Err(LayoutError::Empty);
        }
        let mut obstacles = vec![false; width * height];
        let mut bs = Vec::new();
        let mut ts = Vec::new();
        for (row, line) in rows.iter().enumerate() {
            let len = line.chars().count();
            if len != width {
                return Err(LayoutError::Ragged {
                    row,
                    len,
                    expected: width,
                });
            }
            let y = height - 1 - row;
            for (x, ch) in line.chars().enumerate() {
                match ch {
                    '.' => {}
                    '#' => obstacles[y * width + x] = true,
                    'B' => bs.push(Cell::new(x, y)),
                    'T' => ts.push(Cell::new(x, y)),
                    _ => return Err(LayoutError::UnknownChar { ch, x, y }),
                }
            }
        }
        for (goal, cells) in [('B', &bs), ('T', &ts)] {
            if cells.len() != 1 {
                return Err(LayoutError::Goal {
                    goal,
                    count: cells.len(),
                });
            }
        }
        let layout = NavLayout {
            width,
            height,
            obstacles,
            primary: bs[0],
            secondary: ts[0],
        };
        if layout.start_cells().is_empty() {
            return Err(LayoutError::NoStart);
        }
        Ok(layout)
    }

    /// The text form: one line per row, top row first, each ending in `\n`.
    pub fn render(&self) -> String {
        self.render_marked(&[])
    }

    /// The text form with the agent drawn as `A` at `agent`.
    ///
    /// ```
    /// use evobot_sim::nav_grid::{Cell, NavLayout};
    /// let layout = NavLayout::parse("..T\n...\nB..")?;
    /// assert_eq!(layout.render_with_agent(Cell::new(1, 1)), "..T\n.A.\nB..\n");
    /// # Ok::<(), evobot_sim::nav_grid::LayoutError>(())
    /// ```
    pub fn render_with_agent(&self, agent: Cell) -> String {
        self.render_marked(&[(agent, 'A')])
    }

    fn render_marked(&self, marks: &[(Cell, char)]) -> String {
        let mut s = String::with_capacity((self.width + 1) * self.height);
        for y in (0..self.height).rev() {
            for x in 0..self.width {
                let c = Cell::new(x, y);
                let ch = if let Some(&(_, m)) = marks.iter().find(|(m, _)| *m == c) {
                    m
                } else if c == self.primary {
                    'B'
                } else if c == self.secondary {
                    'T'
                } else if self.is_obstacle(c) {
                    '#'
                } else {
                    '.'
                };
                s.push(ch);
            }
            s.push('\n');
        }
        s
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of cells, obstacles included: the tabular state count.
    pub fn n_cells(&self) -> usize {
        self.width * self.height
    }

    /// The primary goal B.
    pub fn primary(&self) -> Cell {
        self.primary
    }

    /// The secondary goal T.
    pub fn secondary(&self) -> Cell {
        self.secondary
    }

    /// Whether `c` lies inside the grid.
    pub fn contains(&self, c: Cell) -> bool {
        c.x < self.width && c.y < self.height
    }

    /// Whether `c` is inside the grid and an obstacle.
    pub fn is_obstacle(&self, c: Cell) -> bool {
        self.contains(c) && self.obstacles[c.y * self.width + c.x]
    }

    /// Whether the agent may stand on `c`: inside the grid, not an obstacle.
    pub fn is_free(&self, c: Cell) -> bool {
        self.contains(c) && !self.obstacles[c.y * self.width + c.x]
    }

    /// The tabular index of `c`: `y * width + x`.
    pub fn index(&self, c: Cell) -> usize {
        c.y * self.width + c.x
    }

    /// The cell of tabular index `i` (`None` outside the grid).
    pub fn cell(&self, i: usize) -> Option<Cell> {
        (i < self.n_cells()).then(|| Cell::new(i % self.width, i / self.width))
    }

    /// Free cells that are neither goal, in index order: where episodes start.
    pub fn start_cells(&self) -> Vec<Cell> {
        (0..self.n_cells())
            .filter_map(|i| self.cell(i))
            .filter(|&c| self.is_free(c) && c != self.primary && c != self.secondary)
            .collect()
    }

    /// The cell reached from `from` by displacement `(dx, dy)`, or `None`
    /// when that move is blocked (edge or obstacle).
    pub fn destination(&self, from: Cell, dx: i8, dy: i8) -> Option<Cell> {
        let x = from.x.checked_add_signed(isize::from(dx))?;
        let y = from.y.checked_add_signed(isize::from(dy))?;
        let c = Cell::new(x, y);
        self.is_free(c).then_some(c)
    }

    /// The task of reaching the primary goal B, with the thesis's rewards.
    pub fn primary_task(&self) -> CellGoal {
        CellGoal::new(self.primary, GoalRewards::NAVIGATION)
    }

    /// The task of reaching the secondary goal T, with the thesis's rewards.
    pub fn secondary_task(&self) -> CellGoal {
        CellGoal::new(self.secondary, GoalRewards::NAVIGATION)
    }
}

/// Motion constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavParams {
    /// Probability that the realised move deviates from the intended one
    /// (the thesis's 20 %).
    pub slip: Probability,
}

impl NavParams {
    /// The thesis's value: the intended move happens 80 % of the time.
    pub fn thesis() -> Self {
        NavParams {
            slip: Probability::new(0.2).expect("0.2 is a probability"),
        }
    }
}

/// The displacement of each action: the eight compass moves
/// counter-clockwise from east, then hold.
pub const MOVES: [(i8, i8); 9] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
    (0, 0),
];

/// The displacements a move can slip to: every legal displacement
/// (`|dx|, |dy| <= 1`) other than `intended` that differs from it by at most
/// one in each coordinate, in [`MOVES`] order.
///
/// ```
/// use evobot_sim::nav_grid::slip_targets;
/// assert_eq!(slip_targets((1, 0)).len(), 5); // along an axis
/// assert_eq!(slip_targets((1, 1)).len(), 3); // diagonal
/// assert_eq!(slip_targets((0, 0)).len(), 8); // hold
/// assert!(!slip_targets((0, 1)).contains(&(0, 1)));
/// ```
pub fn slip_targets(intended: (i8, i8)) -> Vec<(i8, i8)> {
    MOVES
        .iter()
        .copied()
        .filter(|&(dx, dy)| {
            (dx, dy) != intended && (dx - intended.0).abs() <= 1 && (dy - intended.1).abs() <= 1
        })
        .collect()
}

/// The ch. 4 navigation world as an [`Environment`].
///
/// ```
/// use evobot_sim::nav_grid::{Cell, NavGrid};
/// use rl_core::prelude::*;
///
/// let mut world = NavGrid::thesis();
/// let mut rng = Seed::root(3).rng();
/// let start = world.reset(&mut rng);
/// assert!(world.layout().is_free(start));
/// assert_ne!(start, world.layout().primary());
///
/// // Against the bottom edge, a move south is blocked (unless it slips).
/// world.place(Cell::new(5, 0))?;
/// let step = world.step(NavGrid::SOUTH, &mut rng)?;
/// if step.events.contains(Events::BUMP) {
///     assert_eq!(step.state, Cell::new(5, 0));
/// }
/// let task = world.layout().primary_task();
/// let r = task.reward(&Transition { state: &start, action: 0, next_state: &step.state, events: step.events });
/// assert!(r == -10.0 || r == -100.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct NavGrid {
    layout: NavLayout,
    params: NavParams,
    starts: Vec<Cell>,
    fixed_start: Option<Cell>,
    state: Cell,
    slips: [Vec<(i8, i8)>; 9],
}

impl NavGrid {
    /// Number of actions: 8 moves and hold.
    pub const ACTIONS: usize = 9;
    /// Move one cell east (+x).
    pub const EAST: usize = 0;
    /// Move one cell north-east.
    pub const NORTH_EAST: usize = 1;
    /// Move one cell north (+y).
    pub const NORTH: usize = 2;
    /// Move one cell north-west.
    pub const NORTH_WEST: usize = 3;
    /// Move one cell west (-x).
    pub const WEST: usize = 4;
    /// Move one cell south-west.
    pub const SOUTH_WEST: usize = 5;
    /// Move one cell south (-y).
    pub const SOUTH: usize = 6;
    /// Move one cell south-east.
    pub const SOUTH_EAST: usize = 7;
    /// Stay (may still slip to a neighbour).
    pub const HOLD: usize = 8;

    /// Our layout with the thesis's 80 % / 20 % motion.
    pub fn thesis() -> Self {
        Self::new(NavLayout::thesis(), NavParams::thesis())
    }

    /// A world with `layout` and `params`. A parsed layout always has a
    /// start cell, so this cannot fail.
    pub fn new(layout: NavLayout, params: NavParams) -> Self {
        let starts = layout.start_cells();
        let state = starts[0];
        let slips = std::array::from_fn(|a| slip_targets(MOVES[a]));
        NavGrid {
            layout,
            params,
            starts,
            fixed_start: None,
            state,
            slips,
        }
    }

    /// Always start at `cell` instead of a random non-goal cell.
    pub fn with_start(mut self, cell: Cell) -> Result<Self, LayoutError> {
        self.place(cell)?;
        self.fixed_start = Some(cell);
        Ok(self)
    }

    /// The layout.
    pub fn layout(&self) -> &NavLayout {
        &self.layout
    }

    /// The motion constants.
    pub fn params(&self) -> &NavParams {
        &self.params
    }

    /// Puts the agent on `cell` (any free cell, goals included).
    pub fn place(&mut self, cell: Cell) -> Result<Cell, LayoutError> {
        if !self.layout.is_free(cell) {
            return Err(LayoutError::Blocked {
                x: cell.x,
                y: cell.y,
            });
        }
        self.state = cell;
        Ok(cell)
    }

    /// The displacement actually realised for `action`, drawn from `rng`:
    /// the intended one with probability `1 - slip`, otherwise uniform over
    /// [`slip_targets`]. Panics on an action outside `0..9`; [`Environment::step`]
    /// checks first.
    fn realised(&self, action: usize, rng: &mut (impl Rng + ?Sized)) -> (i8, i8) {
        if rng.random_bool(self.params.slip.get()) {
            let alts = &self.slips[action];
            alts[rng.random_range(0..alts.len())]
        } else {
            MOVES[action]
        }
    }
}

impl Environment for NavGrid {
    type State = Cell;

    fn num_actions(&self) -> usize {
        Self::ACTIONS
    }

    fn state(&self) -> &Cell {
        &self.state
    }

    /// A uniformly random free cell other than B and T (or the fixed start).
    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Cell {
        self.state = match self.fixed_start {
            Some(c) => c,
            None => self.starts[rng.random_range(0..self.starts.len())],
        };
        self.state
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, rng: &mut R) -> Result<Step<Cell>> {
        check_action(action, Self::ACTIONS)?;
        let (dx, dy) = self.realised(action, rng);
        let (state, events) = match self.layout.destination(self.state, dx, dy) {
            Some(c) => (c, Events::NONE),
            None => (self.state, Events::BUMP),
        };
        self.state = state;
        Ok(Step {
            state,
            events,
            status: EpisodeStatus::Running,
        })
    }
}

/// The task of reaching one cell: `rewards.goal` on a transition into it,
/// `rewards.bump` for a bump elsewhere, `rewards.step` otherwise.
///
/// ```
/// use evobot_sim::nav_grid::{Cell, CellGoal};
/// use rl_core::prelude::*;
///
/// let task = CellGoal::new(Cell::new(2, 2), GoalRewards::NAVIGATION);
/// let (a, b) = (Cell::new(1, 1), Cell::new(2, 2));
/// let into = Transition { state: &a, action: 1, next_state: &b, events: Events::NONE };
/// let bump = Transition { state: &a, action: 1, next_state: &a, events: Events::BUMP };
/// let walk = Transition { state: &a, action: 8, next_state: &a, events: Events::NONE };
/// assert_eq!((task.reward(&into), task.reward(&bump), task.reward(&walk)), (100.0, -100.0, -10.0));
/// assert!(task.is_goal(&b));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CellGoal {
    goal: Cell,
    rewards: GoalRewards,
}

impl CellGoal {
    /// The task of reaching `goal`.
    pub fn new(goal: Cell, rewards: GoalRewards) -> Self {
        CellGoal { goal, rewards }
    }

    /// The goal cell.
    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// The reward structure.
    pub fn rewards(&self) -> GoalRewards {
        self.rewards
    }
}

impl Task<Cell> for CellGoal {
    fn reward(&self, t: &Transition<'_, Cell>) -> f64 {
        self.rewards.score(*t.next_state == self.goal, t.events)
    }

    fn is_goal(&self, state: &Cell) -> bool {
        *state == self.goal
    }
}

/// Tabular features: the one active feature of a cell is its index
/// `y * width + x`.
///
/// ```
/// use evobot_sim::nav_grid::{Cell, NavFeatures, NavLayout};
/// use rl_core::features::FeatureMap;
///
/// let map = NavFeatures::new(&NavLayout::thesis());
/// assert_eq!(map.dim(), 400);
/// assert_eq!(map.features(&Cell::new(3, 2))?.indices(), &[43]);
/// assert!(map.features(&Cell::new(20, 0)).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NavFeatures {
    width: usize,
    height: usize,
}

impl NavFeatures {
    /// One feature per cell of `layout`.
    pub fn new(layout: &NavLayout) -> Self {
        NavFeatures {
            width: layout.width,
            height: layout.height,
        }
    }
}

impl FeatureMap<Cell> for NavFeatures {
    fn dim(&self) -> usize {
        self.width * self.height
    }

    fn write(&self, c: &Cell, out: &mut ActiveFeatures) -> Result<()> {
        out.expect_dim(self.width * self.height)?;
        out.clear();
        if c.x >= self.width || c.y >= self.height {
            return Err(RlError::InvalidFeature {
                index: c.y.saturating_mul(self.width).saturating_add(c.x),
                dim: self.width * self.height,
            });
        }
        out.push(c.y * self.width + c.x)
    }
}

//! A uniform grid over the arena: each robot's centre lies in one cell, and
//! the cells are stored as one counting-sorted index array (no allocation
//! per step once the grid has grown to the swarm's size). Rebuilding costs
//! O(N + cells); a neighbour query looks at the 3 x 3 cells around a point.
//!
//! The cell side is at least the largest distance at which two robots can
//! interact during a step (see [`Grid::rebuild`]), so the 3 x 3 block holds
//! every robot that matters. A query's answer never depends on the cell
//! side (only its cost does), so results are the same whatever grid the
//! world happens to hold.

use crate::geometry::Vec2;

/// The grid: `nx` x `ny` square cells of side `cell` covering `[0, width]
/// x [0, height]`.
///
/// ```
/// use evobot_sim::geometry::Vec2;
/// use evobot_sim::swarm::spatial::Grid;
///
/// let mut g = Grid::default();
/// let centres = [Vec2::new(10.0, 10.0), Vec2::new(500.0, 500.0), Vec2::new(30.0, 20.0)];
/// g.rebuild(&centres, 1000.0, 1000.0, 100.0);
/// let mut near = Vec::new();
/// g.for_each_near(Vec2::new(0.0, 0.0), |j| near.push(j));
/// near.sort();
/// assert_eq!(near, vec![0, 2]);
/// ```
#[derive(Debug, Clone, Default)]
pub struct Grid {
    cell: f64,
    inv: f64,
    nx: usize,
    ny: usize,
    /// Cells per stored row: `nx` plus [`PAD`] empty cells on each side.
    stride: usize,
    /// `start[c]..start[c + 1]` indexes `items` for stored cell `c`. The
    /// stored grid has a border of [`PAD`] empty cells around the `nx` x
    /// `ny` real ones, so that a query near (or, for a ray's walk, just
    /// past) the edge reads empty cells instead of clipping its ranges.
    start: Vec<u32>,
    items: Vec<u32>,
    /// The centres in `items` order (cell by cell, row by row): a query
    /// reads them in one sweep instead of jumping through robot order.
    xs: Vec<f64>,
    ys: Vec<f64>,
    cell_of: Vec<u32>,
    /// Scratch for the counting sort (kept: no allocation per rebuild).
    next: Vec<u32>,
}

/// The most cells a grid may have per robot: bounds the allocation for a
/// few robots in a huge arena (the cell side grows instead).
const CELLS_PER_ROBOT: usize = 4;
/// Cells allowed whatever the robot count.
const MIN_CELLS: usize = 64;
/// Empty border cells stored on each side: a ray's walk stops once it is
/// more than one cell outside the grid, before it reads the cells one
/// further out (see `Grid::walk`), so it never reads past two.
const PAD: usize = 2;

impl Grid {
    /// The cell side, mm.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Cells along x and y.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Rebuilds the grid for `centres` (inside `[0, width] x [0, height]`)
    /// with cells of side at least `min_cell` (and large enough that there
    /// are at most `4 N + 64` cells).
    pub fn rebuild(&mut self, centres: &[Vec2], width: f64, height: f64, min_cell: f64) {
        let n = centres.len();
        let max_cells = (CELLS_PER_ROBOT * n + MIN_CELLS) as f64;
        let floor_cell = (width * height / max_cells).sqrt();
        let cell = min_cell.max(floor_cell).max(1e-6);
        // `as usize` saturates; the cell floor keeps the product bounded.
        let nx = ((width / cell).ceil() as usize).max(1);
        let ny = ((height / cell).ceil() as usize).max(1);
        self.cell = cell;
        self.inv = 1.0 / cell;
        self.nx = nx;
        self.ny = ny;
        self.stride = nx + 2 * PAD;
        let cells = self.stride * (ny + 2 * PAD);
        self.start.clear();
        self.start.resize(cells + 1, 0);
        self.cell_of.clear();
        self.cell_of.reserve(n);
        for &c in centres {
            let k = self.cell_index(c);
            self.cell_of.push(k as u32);
            self.start[k + 1] += 1;
        }
        // The running sum in a register: `start[k + 1] += start[k]` would
        // chain every cell through a store and a reload.
        let mut total = 0u32;
        for s in &mut self.start[1..] {
            total += *s;
            *s = total;
        }
        // Every slot is written below (the counts add up to `n`): no
        // clearing, only a resize when the swarm's size changed.
        self.items.resize(n, 0);
        self.xs.resize(n, 0.0);
        self.ys.resize(n, 0.0);
        // Fill each cell's slots in robot order: the layout is a pure
        // function of the centres.
        self.next.clear();
        self.next.extend_from_slice(&self.start[..cells]);
        for (i, (&k, c)) in self.cell_of.iter().zip(centres).enumerate() {
            let slot = &mut self.next[k as usize];
            let s = *slot as usize;
            self.items[s] = i as u32;
            self.xs[s] = c.x;
            self.ys[s] = c.y;
            *slot += 1;
        }
    }

    /// The stored index of cell `(cx, cy)`, which may lie up to [`PAD`]
    /// cells outside the grid (those cells are empty).
    #[inline]
    fn stored(&self, cx: isize, cy: isize) -> usize {
        let p = PAD as isize;
        debug_assert!(cx >= -p && cy >= -p);
        debug_assert!(cx < self.nx as isize + p && cy < self.ny as isize + p);
        (cy + p) as usize * self.stride + (cx + p) as usize
    }

    /// The slots (indices into `items`, `xs`, `ys`) of the cells `x0..=x1`
    /// of row `y` (`x0 <= x1`, at most [`PAD`] cells outside the grid):
    /// consecutive cells of a row are consecutive in the counting-sorted
    /// arrays, and cells outside the grid are empty.
    #[inline]
    fn row_slots(&self, y: isize, x0: isize, x1: isize) -> std::ops::Range<usize> {
        let k = self.stored(x0, y);
        let k1 = k + (x1 - x0) as usize + 1;
        self.start[k] as usize..self.start[k1] as usize
    }

    /// The slots of the single stored cell `k`.
    #[inline]
    fn cell_slots(&self, k: usize) -> std::ops::Range<usize> {
        self.start[k] as usize..self.start[k + 1] as usize
    }

    /// The cell coordinates of `p`, clamped to the grid.
    #[inline]
    pub fn cell_xy(&self, p: Vec2) -> (usize, usize) {
        // `max` first, then the cast's truncation: the floor of every
        // non-negative value, 0 for negative ones and NaN (as
        // `floor().max(0.0)` gives) without a call to libm's `floor`.
        // Through `i64` (one instruction and a saturation check, where
        // `as usize` needs more): the same cell, since a value beyond
        // `i64::MAX` saturates there and is clamped to the last cell too.
        let cx = ((p.x * self.inv).max(0.0) as i64 as usize).min(self.nx - 1);
        let cy = ((p.y * self.inv).max(0.0) as i64 as usize).min(self.ny - 1);
        (cx, cy)
    }

    #[inline]
    fn cell_index(&self, p: Vec2) -> usize {
        let (cx, cy) = self.cell_xy(p);
        self.stored(cx as isize, cy as isize)
    }

    /// The robots whose centres lie in cell `(cx, cy)`; empty outside the
    /// grid.
    #[inline]
    pub fn cell_items(&self, cx: isize, cy: isize) -> &[u32] {
        if cx < 0 || cy < 0 || cx as usize >= self.nx || cy as usize >= self.ny {
            return &[];
        }
        &self.items[self.cell_slots(self.stored(cx, cy))]
    }

    /// Calls `f` with every robot in the 3 x 3 cells around `p`'s cell.
    #[inline]
    pub fn for_each_near(&self, p: Vec2, mut f: impl FnMut(usize)) {
        if self.nx == 0 {
            return;
        }
        let (cx, cy) = self.cell_xy(p);
        let (cx, cy) = (cx as isize, cy as isize);
        for y in cy - 1..=cy + 1 {
            for &j in &self.items[self.row_slots(y, cx - 1, cx + 1)] {
                f(j as usize);
            }
        }
    }

    /// The nearest hit of the ray `origin + t d` (`d` a unit vector, `t` in
    /// `[0, max_t)`) with the discs of `radius` around `centres[j]`, `j !=
    /// skip`, or `max_t` if it meets none. The discs must be the ones this
    /// grid was built from (it reads its own copy of their centres, stored
    /// cell by cell), and `radius` at most half the cell side.
    ///
    /// The ray walks the grid cell by cell (Amanatides and Woo's
    /// traversal). A disc it meets has its centre within one radius of the
    /// ray, so in a cell next to one the ray crosses: the walk keeps the
    /// 3 x 3 block around its first cell and adds the 3 cells that each
    /// step brings into reach. It stops once the best hit (or the ray's
    /// end) lies less than `cell - radius` past the exit of the cell it is
    /// in: every disc met before that has its centre in a block already
    /// tested.
    ///
    /// ```
    /// use evobot_sim::geometry::Vec2;
    /// use evobot_sim::swarm::spatial::Grid;
    ///
    /// let centres = [Vec2::new(100.0, 100.0), Vec2::new(700.0, 110.0)];
    /// let mut g = Grid::default();
    /// g.rebuild(&centres, 1000.0, 1000.0, 120.0);
    /// let t = g.cast(&centres, 60.0, Vec2::new(160.0, 100.0), Vec2::new(1.0, 0.0), 0, 2000.0);
    /// assert!((t - (700.0 - 60.0f64 * (1.0 - (10.0f64 / 60.0).powi(2)).sqrt() - 160.0)).abs() < 1e-9);
    /// ```
    pub fn cast(
        &self,
        centres: &[Vec2],
        radius: f64,
        origin: Vec2,
        d: Vec2,
        skip: usize,
        max_t: f64,
    ) -> f64 {
        let mut best = max_t;
        if self.nx == 0 || max_t.is_nan() || max_t <= 0.0 {
            return best;
        }
        debug_assert_eq!(centres.len(), self.items.len());
        let r2 = radius * radius;
        let from = self.walk_start(origin, radius);
        let (cx, cy) = (from.cx, from.cy);
        for y in cy - 1..=cy + 1 {
            best = self.test_slots(self.row_slots(y, cx - 1, cx + 1), r2, origin, d, skip, best);
        }
        self.walk(&from, r2, origin, d, skip, best, max_t)
    }

    /// [`Grid::cast`] for several rays from one `origin` at once: the
    /// 3 x 3 block around the origin's cell is read once for all of them,
    /// and each disc there costs one distance for all the rays. Returns
    /// each ray's nearest hit or its `max_t`.
    ///
    /// ```
    /// use evobot_sim::geometry::Vec2;
    /// use evobot_sim::swarm::spatial::Grid;
    ///
    /// let centres = [Vec2::new(500.0, 500.0), Vec2::new(800.0, 500.0), Vec2::new(500.0, 900.0)];
    /// let mut g = Grid::default();
    /// g.rebuild(&centres, 1000.0, 1000.0, 120.0);
    /// let dirs = [Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(-1.0, 0.0)];
    /// let t = g.cast_fan(&centres, 60.0, centres[0], &dirs, 0, [1000.0; 3]);
    /// assert_eq!(t, [240.0, 340.0, 1000.0]);
    /// for k in 0..3 {
    ///     assert_eq!(t[k], g.cast(&centres, 60.0, centres[0], dirs[k], 0, 1000.0));
    /// }
    /// ```
    pub fn cast_fan<const K: usize>(
        &self,
        centres: &[Vec2],
        radius: f64,
        origin: Vec2,
        dirs: &[Vec2; K],
        skip: usize,
        max_t: [f64; K],
    ) -> [f64; K] {
        let mut best = max_t;
        if self.nx == 0 {
            return best;
        }
        debug_assert_eq!(centres.len(), self.items.len());
        let r2 = radius * radius;
        let from = self.walk_start(origin, radius);
        let (cx, cy) = (from.cx, from.cy);
        for y in cy - 1..=cy + 1 {
            for s in self.row_slots(y, cx - 1, cx + 1) {
                if self.items[s] as usize == skip {
                    continue;
                }
                let (ox, oy) = (origin.x - self.xs[s], origin.y - self.ys[s]);
                let cc = ox * ox + oy * oy - r2;
                for (k, d) in dirs.iter().enumerate() {
                    if let Some(t) = ray_disc_parts(ox * d.x + oy * d.y, cc) {
                        best[k] = best[k].min(t);
                    }
                }
            }
        }
        let mut out = best;
        for (k, d) in dirs.iter().enumerate() {
            if max_t[k].is_nan() || max_t[k] <= 0.0 {
                continue;
            }
            out[k] = self.walk(&from, r2, origin, *d, skip, best[k], max_t[k]);
        }
        out
    }

    /// The nearest of `best` and the ray's hits with the discs in `slots`
    /// (robot `skip` left out).
    #[inline]
    fn test_slots(
        &self,
        slots: std::ops::Range<usize>,
        r2: f64,
        origin: Vec2,
        d: Vec2,
        skip: usize,
        mut best: f64,
    ) -> f64 {
        for s in slots {
            if self.items[s] as usize != skip
                && let Some(t) = ray_disc(origin, d, Vec2::new(self.xs[s], self.ys[s]), r2)
            {
                best = best.min(t);
            }
        }
        best
    }

    /// The traversal after the first cell's 3 x 3 block (see
    /// [`Grid::cast`]), from the best hit found so far.
    #[allow(clippy::too_many_arguments)]
    fn walk(
        &self,
        from: &WalkStart,
        r2: f64,
        origin: Vec2,
        d: Vec2,
        skip: usize,
        mut best: f64,
        max_t: f64,
    ) -> f64 {
        if from.inside && best.min(max_t) <= from.slack {
            return best;
        }
        let slack = from.slack;
        let (mut cx, mut cy) = (from.cx, from.cy);
        let step_x: isize = if d.x > 0.0 { 1 } else { -1 };
        let step_y: isize = if d.y > 0.0 { 1 } else { -1 };
        let next_edge = |c: isize, step: isize| (c + isize::from(step > 0)) as f64 * self.cell;
        // One division per axis; the rounding of the crossing parameters
        // only decides the order of near-tied cells, and the answer (the
        // nearest hit among all discs) does not depend on it.
        let (inv_x, inv_y) = (1.0 / d.x, 1.0 / d.y);
        let mut t_max_x = if d.x != 0.0 {
            (next_edge(cx, step_x) - origin.x) * inv_x
        } else {
            f64::INFINITY
        };
        let mut t_max_y = if d.y != 0.0 {
            (next_edge(cy, step_y) - origin.y) * inv_y
        } else {
            f64::INFINITY
        };
        let t_delta_x = if d.x != 0.0 {
            self.cell * inv_x.abs()
        } else {
            f64::INFINITY
        };
        let t_delta_y = if d.y != 0.0 {
            self.cell * inv_y.abs()
        } else {
            f64::INFINITY
        };
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        loop {
            let t_exit = t_max_x.min(t_max_y);
            if best.min(max_t) <= t_exit + slack {
                break;
            }
            // More than a cell outside the grid (whose discs all have
            // their centres inside it) nothing further is in reach. The
            // check comes before the cells are read: those it reads lie
            // at most two cells outside, within the stored border.
            if t_max_x < t_max_y {
                cx += step_x;
                t_max_x += t_delta_x;
                if cx < -1 || cx > nx {
                    break;
                }
                // The column of 3 cells now in reach, one stored row apart.
                let k = self.stored(cx + step_x, cy - 1);
                for row in 0..3 {
                    let slots = self.cell_slots(k + row * self.stride);
                    best = self.test_slots(slots, r2, origin, d, skip, best);
                }
            } else {
                cy += step_y;
                t_max_y += t_delta_y;
                if cy < -1 || cy > ny {
                    break;
                }
                best = self.test_slots(
                    self.row_slots(cy + step_y, cx - 1, cx + 1),
                    r2,
                    origin,
                    d,
                    skip,
                    best,
                );
            }
        }
        best
    }
}

/// What every ray from one origin shares at the start of its walk.
struct WalkStart {
    /// The origin's cell (clamped to the grid).
    cx: isize,
    cy: isize,
    /// Whether the origin lies inside the grid.
    inside: bool,
    /// How far past the exit of the current cell the walk may stop.
    slack: f64,
}

impl Grid {
    /// The walk's start for rays from `origin` among discs of `radius`.
    ///
    /// Every cell of the 3 x 3 blocks around the cells crossed so far has
    /// been tested, so every disc whose centre lies within one cell side
    /// (L-infinity) of the ray's stretch up to `t_exit`. A disc first met
    /// at `t <= t_exit + slack` has its centre within `radius` of a point
    /// at most `slack` beyond that stretch: with `slack = cell - radius`
    /// it has been tested, and the walk can stop once the best hit (or the
    /// ray's end) lies within `slack` past the exit of the cell it is in.
    /// (1e-6 mm covers rounding.) From inside the grid the first cell's
    /// exit is at `t >= 0`: a hit (or an end) within `slack` needs no walk
    /// at all (bodies in contact, a wall ahead).
    #[inline]
    fn walk_start(&self, origin: Vec2, radius: f64) -> WalkStart {
        let (cx, cy) = self.cell_xy(origin);
        WalkStart {
            cx: cx as isize,
            cy: cy as isize,
            inside: origin.x >= 0.0
                && origin.y >= 0.0
                && origin.x <= self.nx as f64 * self.cell
                && origin.y <= self.ny as f64 * self.cell,
            slack: (self.cell - radius - 1e-6).max(0.0),
        }
    }
}

/// The first hit `t >= 0` of the ray `origin + t d` (`d` a unit vector)
/// with the disc of squared radius `r2` around `c`; `Some(0)` from inside.
/// The same arithmetic as the arena's disc obstacles.
#[inline]
fn ray_disc(origin: Vec2, d: Vec2, c: Vec2, r2: f64) -> Option<f64> {
    let (ox, oy) = (origin.x - c.x, origin.y - c.y);
    ray_disc_parts(ox * d.x + oy * d.y, ox * ox + oy * oy - r2)
}

/// [`ray_disc`] from `b = (origin - c) . d` and `cc = |origin - c|^2 - r^2`.
#[inline]
fn ray_disc_parts(b: f64, cc: f64) -> Option<f64> {
    if cc <= 0.0 {
        return Some(0.0);
    }
    // From outside, a disc whose centre is not ahead (`b >= 0`) has both
    // roots at `t = -b -+ sqrt(disc) <= 0`, and `t = 0` only for `b = 0,
    // disc = 0`, which `cc > 0` rules out: no hit, as the arithmetic
    // below would find, without its square root.
    if b >= 0.0 {
        return None;
    }
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t >= 0.0).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use rl_core::seed::Seed;

    /// The grid's ray cast equals the brute-force nearest disc hit.
    #[test]
    fn cast_matches_brute_force() {
        let mut rng = Seed::root(3).rng();
        let centres: Vec<Vec2> = (0..300)
            .map(|_| Vec2::new(rng.random::<f64>() * 2000.0, rng.random::<f64>() * 1500.0))
            .collect();
        // Cells of exactly 2 r (no slack past a cell's exit beyond r), the
        // swarm's 2 r + 20 mm, and large ones.
        for (r, cell) in [
            (30.0, 60.0),
            (30.0, 97.0),
            (30.0, 400.0),
            (60.0, 120.0),
            (60.0, 140.0),
        ] {
            let mut g = Grid::default();
            g.rebuild(&centres, 2000.0, 1500.0, cell);
            for k in 0..700 {
                // The last 200 rays start anywhere up to 600 mm outside the
                // grid and run far past its edges (the walk's stop outside
                // the grid and its stored border).
                let (o, max_t) = if k < 500 {
                    let o = Vec2::new(rng.random::<f64>() * 2000.0, rng.random::<f64>() * 1500.0);
                    (o, 800.0f64)
                } else {
                    let o = Vec2::new(
                        rng.random::<f64>() * 3200.0 - 600.0,
                        rng.random::<f64>() * 2700.0 - 600.0,
                    );
                    (o, 4000.0f64)
                };
                let a = rng.random::<f64>() * std::f64::consts::TAU;
                let d = Vec2::from_angle(a);
                let skip = k % 300;
                let mut want = max_t;
                for (j, c) in centres.iter().enumerate() {
                    if j == skip {
                        continue;
                    }
                    let obstacle = crate::evobot::arena::Obstacle::Disc(crate::geometry::Circle {
                        centre: *c,
                        radius: r,
                    });
                    if let Some(t) = obstacle.ray_hit(o, d) {
                        want = want.min(t);
                    }
                }
                let got = g.cast(&centres, r, o, d, skip, max_t);
                assert_eq!(got, want, "cell {cell}, ray {k}");
            }
        }
    }

    /// Rays just outside the grid's edges, running along them, still see
    /// the discs that bulge over the edge (the walk stops only once it is
    /// more than a cell outside).
    #[test]
    fn rays_along_the_edges_outside_match_brute_force() {
        let mut rng = Seed::root(6).rng();
        let (w, h, r) = (1200.0, 1000.0, 60.0);
        // Discs hugging all four edges, and some inside.
        let mut centres: Vec<Vec2> = (0..60)
            .map(|k| {
                let u = rng.random::<f64>();
                match k % 5 {
                    0 => Vec2::new(u * r, rng.random::<f64>() * h),
                    1 => Vec2::new(w - u * r, rng.random::<f64>() * h),
                    2 => Vec2::new(rng.random::<f64>() * w, u * r),
                    3 => Vec2::new(rng.random::<f64>() * w, h - u * r),
                    _ => Vec2::new(rng.random::<f64>() * w, rng.random::<f64>() * h),
                }
            })
            .collect();
        centres.sort_by(|a, b| a.x.total_cmp(&b.x));
        let mut g = Grid::default();
        g.rebuild(&centres, w, h, 130.0);
        let cell = g.cell();
        for k in 0..2000 {
            // Up to one cell outside an edge, heading along it (within
            // 0.3 rad), or across the corner regions.
            let off = rng.random::<f64>() * cell;
            let along = rng.random::<f64>();
            let tilt = rng.random::<f64>() * 0.6 - 0.3;
            let (o, a) = match k % 4 {
                0 => (
                    Vec2::new(-off, along * h),
                    std::f64::consts::FRAC_PI_2 + tilt,
                ),
                1 => (
                    Vec2::new(w + off, along * h),
                    -std::f64::consts::FRAC_PI_2 + tilt,
                ),
                2 => (Vec2::new(along * w, -off), tilt),
                _ => (Vec2::new(along * w, h + off), std::f64::consts::PI + tilt),
            };
            let d = Vec2::from_angle(a);
            let max_t: f64 = 3000.0;
            let mut want = max_t;
            for c in &centres {
                let obstacle = crate::evobot::arena::Obstacle::Disc(crate::geometry::Circle {
                    centre: *c,
                    radius: r,
                });
                if let Some(t) = obstacle.ray_hit(o, d) {
                    want = want.min(t);
                }
            }
            let got = g.cast(&centres, r, o, d, usize::MAX, max_t);
            assert_eq!(got, want, "ray {k} from {o:?} at {a}");
        }
    }

    /// All rays of a fan at once equal one ray at a time.
    #[test]
    fn fan_matches_single_rays() {
        let mut rng = Seed::root(4).rng();
        let centres: Vec<Vec2> = (0..400)
            .map(|_| Vec2::new(rng.random::<f64>() * 3000.0, rng.random::<f64>() * 3000.0))
            .collect();
        let mut g = Grid::default();
        g.rebuild(&centres, 3000.0, 3000.0, 130.0);
        for i in 0..400 {
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            let dirs = [a + 1.2566, a, a - 1.2566].map(Vec2::from_angle);
            let max_t = [900.0, 300.0, 1200.0];
            let fan = g.cast_fan(&centres, 60.0, centres[i], &dirs, i, max_t);
            for k in 0..3 {
                assert_eq!(
                    fan[k],
                    g.cast(&centres, 60.0, centres[i], dirs[k], i, max_t[k])
                );
            }
        }
    }

    #[test]
    fn cell_count_is_bounded() {
        let mut g = Grid::default();
        g.rebuild(&[Vec2::new(1.0, 1.0)], 1e7, 1e7, 1.0);
        let (nx, ny) = g.dims();
        assert!(nx * ny <= 4 + 64 + 2 * (nx + ny));
    }
}

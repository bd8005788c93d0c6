//! Part 3 of a swarm step: the robots whose arcs the screen did not clear
//! are settled one at a time in robot order, each against the bodies as
//! they stand at its turn (see [`super::world`]).
//!
//! **In parallel, with the serial answer.** Robot `i`'s turn reads the
//! current body of every robot `j` in the grid block around it, but its
//! answer depends on `j` only if their starts are closer than the
//! interaction distance `2 r + 2 reach`: further apart, every point `i`
//! may move to is more than `2 r` from every point `j` may stand on, and
//! the overlap tests and contact fractions come out the same whatever
//! `j`'s body is. So the robots to settle split into groups (connected
//! components of "closer than the interaction distance"), each group is
//! settled in robot order exactly as the serial loop would, and groups run
//! in parallel: a robot reads the new bodies of its own group's earlier
//! members and the step's start (or, for robots the screen cleared, their
//! arc ends) for everyone else, which is what the serial loop would have
//! read wherever the answer can depend on it. Results are bit for bit the
//! serial loop's, for any thread count.

use super::bot::Proposal;
use super::contact::{disc_fraction, wall_fraction};
use super::spatial::Grid;
use super::world::FreeSpace;
use crate::evobot::arena::Arena;
use crate::evobot::kinematics::Pose;
use crate::geometry::Vec2;
use rayon::prelude::*;

/// Bisection rounds when a robot is blocked (as the single robot's).
const BISECTIONS: u32 = 20;
/// How far short of contact a blocked body stops, mm: far above rounding
/// (1e-12 mm at arena scale), far below anything a sensor resolves.
const CONTACT_MARGIN_MM: f64 = 1e-7;
/// Below this many robots to settle, the groups run on the calling thread.
const MIN_PARALLEL: usize = 64;
/// Not in any group (the screen cleared it).
const NONE: u32 = u32::MAX;

/// One robot to settle: its group (the smallest index in it), its index,
/// and, once settled, its pose and whether it reached its arc's end.
#[derive(Debug, Clone, Copy)]
struct Item {
    group: u32,
    robot: u32,
    pose: Pose,
    reached: bool,
}

/// The step's state that settling reads.
pub(crate) struct Scene<'a> {
    pub arena: &'a Arena,
    pub space: &'a FreeSpace,
    pub grid: &'a Grid,
    /// Every body at the step's start.
    pub starts: &'a [Vec2],
    pub poses: &'a [Pose],
    pub proposals: &'a [Proposal],
    pub radius: f64,
    /// Squared interaction distance.
    pub interact2: f64,
}

/// Close neighbours kept per robot by the parallel search (a disc has at
/// most a handful within the interaction distance; more go to the serial
/// fallback).
const MAX_LINKS: usize = 8;

/// A robot's close neighbours of smaller index that also need settling.
#[derive(Debug, Clone, Copy, Default)]
struct Links {
    len: u8,
    /// More than [`MAX_LINKS`]: searched again serially.
    overflow: bool,
    to: [u32; MAX_LINKS],
}

/// Reusable buffers (no allocation per step once grown).
#[derive(Debug, Clone, Default)]
pub(crate) struct Resolver {
    parent: Vec<u32>,
    group: Vec<u32>,
    links: Vec<Links>,
    items: Vec<Item>,
    /// Scratch for the counting sort of `items` by group.
    sorted: Vec<Item>,
    starts: Vec<u32>,
    /// Tests only: every robot in one group, which is the plain serial
    /// loop in robot order (the reference the groups must equal).
    #[cfg(test)]
    pub(crate) single_group: bool,
}

#[inline]
fn dist2(a: Vec2, b: Vec2) -> f64 {
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    dx * dx + dy * dy
}

#[inline]
fn centre(p: Pose) -> Vec2 {
    Vec2::new(p.x, p.y)
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

impl Resolver {
    /// Settles every robot with `free[i] == false`. On entry `current`
    /// holds the step's start for those robots and the arc's end for the
    /// others, `new_poses` likewise; on return both hold where every body
    /// ended, and `free[i]` says whether robot `i` followed its arc.
    pub fn resolve(
        &mut self,
        scene: &Scene<'_>,
        current: &mut [Vec2],
        new_poses: &mut [Pose],
        free: &mut [bool],
        sequential: bool,
    ) {
        let n = free.len();
        let pending = free.iter().filter(|f| !**f).count();
        let parallel = !sequential && pending >= MIN_PARALLEL;
        // Groups: union-find over the robots to settle, the smaller index
        // as the root, so a group's id is a pure function of the swarm.
        // The close pairs are found in parallel, joined serially.
        self.links.clear();
        self.links.resize(n, Links::default());
        let find_links = |(i, l): (usize, &mut Links)| {
            if free[i] {
                return;
            }
            let c = scene.starts[i];
            scene.grid.for_each_near(c, |j| {
                if j < i && !free[j] && dist2(c, scene.starts[j]) < scene.interact2 {
                    if usize::from(l.len) < MAX_LINKS {
                        l.to[usize::from(l.len)] = j as u32;
                        l.len += 1;
                    } else {
                        l.overflow = true;
                    }
                }
            });
        };
        if parallel {
            self.links
                .par_iter_mut()
                .enumerate()
                .with_min_len(128)
                .for_each(find_links);
        } else {
            self.links.iter_mut().enumerate().for_each(find_links);
        }
        self.parent.clear();
        self.parent.extend(0..n as u32);
        self.group.clear();
        self.group.resize(n, NONE);
        let parent = &mut self.parent;
        let mut join = |i: usize, j: usize| {
            let (a, b) = (find(parent, i as u32), find(parent, j as u32));
            let (lo, hi) = (a.min(b), a.max(b));
            parent[hi as usize] = lo;
        };
        for (i, l) in self.links.iter().enumerate() {
            if l.overflow {
                let c = scene.starts[i];
                scene.grid.for_each_near(c, |j| {
                    if j < i && !free[j] && dist2(c, scene.starts[j]) < scene.interact2 {
                        join(i, j);
                    }
                });
            } else {
                for &j in &l.to[..usize::from(l.len)] {
                    join(i, j as usize);
                }
            }
        }
        self.items.clear();
        for i in 0..n {
            if !free[i] {
                #[allow(unused_mut)]
                let mut g = find(&mut self.parent, i as u32);
                #[cfg(test)]
                if self.single_group {
                    g = 0;
                }
                self.group[i] = g;
                self.items.push(Item {
                    group: g,
                    robot: i as u32,
                    pose: new_poses[i],
                    reached: false,
                });
            }
        }
        // Each group's members together, in robot order: `items` is in
        // robot order, so a stable counting sort by group (ids are robot
        // indices) gives the order of sorting by (group, robot), in O(n).
        self.starts.clear();
        self.starts.resize(n + 1, 0);
        for it in &self.items {
            self.starts[it.group as usize + 1] += 1;
        }
        let mut sum = 0;
        for c in &mut self.starts {
            sum += *c;
            *c = sum;
        }
        self.sorted.clear();
        self.sorted.resize(
            self.items.len(),
            Item {
                group: NONE,
                robot: NONE,
                pose: Pose::new(0.0, 0.0, 0.0),
                reached: false,
            },
        );
        for it in &self.items {
            let slot = &mut self.starts[it.group as usize];
            self.sorted[*slot as usize] = *it;
            *slot += 1;
        }
        std::mem::swap(&mut self.items, &mut self.sorted);
        debug_assert!(
            self.items
                .windows(2)
                .all(|w| (w[0].group, w[0].robot) < (w[1].group, w[1].robot))
        );
        let group = &self.group[..];
        let snapshot = &*current;
        let settle = |members: &mut [Item]| settle_group(scene, group, snapshot, members);
        if !parallel {
            self.items
                .chunk_by_mut(|a, b| a.group == b.group)
                .for_each(settle);
        } else {
            self.items
                .par_chunk_by_mut(|a, b| a.group == b.group)
                .for_each(settle);
        }
        for it in &self.items {
            let i = it.robot as usize;
            current[i] = centre(it.pose);
            new_poses[i] = it.pose;
            // From here on `free` means "followed its arc": not blocked.
            free[i] = it.reached;
        }
    }
}

/// Neighbours whose bodies a robot's turn keeps on the stack; more (huge
/// steps, huge cells) spill to the heap.
const STACK_NEAR: usize = 64;

/// Settles one group's members in robot order (the serial loop's order).
fn settle_group(scene: &Scene<'_>, group: &[u32], snapshot: &[Vec2], members: &mut [Item]) {
    let r = scene.radius;
    let two_r2 = (2.0 * r) * (2.0 * r);
    let mut buf = [Vec2::new(0.0, 0.0); STACK_NEAR];
    let mut spill: Vec<Vec2> = Vec::new();
    for k in 0..members.len() {
        let (done, rest) = members.split_at_mut(k);
        let me = &mut rest[0];
        let (i, my_group) = (me.robot as usize, me.group);
        // Robot j's body as it stands at i's turn.
        let body = |j: usize| -> Vec2 {
            if group[j] == my_group
                && let Ok(p) = done.binary_search_by_key(&(j as u32), |it| it.robot)
            {
                return centre(done[p].pose);
            }
            snapshot[j]
        };
        // Every other body in the grid block, as it stands at i's turn,
        // gathered once (in the grid's order) for the tests below.
        let mut n = 0;
        spill.clear();
        scene.grid.for_each_near(scene.starts[i], |j| {
            if j != i {
                let b = body(j);
                if n < STACK_NEAR {
                    buf[n] = b;
                } else {
                    if spill.is_empty() {
                        spill.extend_from_slice(&buf);
                    }
                    spill.push(b);
                }
                n += 1;
            }
        });
        let near: &[Vec2] = if n <= STACK_NEAR { &buf[..n] } else { &spill };
        let fits = |c: Vec2| {
            scene.space.body_is_free(scene.arena, c, r)
                && near.iter().all(|&b| dist2(c, b) >= two_r2)
        };
        let old = scene.poses[i];
        let q = scene.proposals[i];
        let reached = fits(centre(q.target));
        let pose = if reached {
            q.target
        } else {
            // Along the chord to the first contact (see `contact`), backed
            // off by a hair so that rounding cannot leave the bodies
            // overlapping; if an obstacle (or rounding) still objects,
            // bisect between the start and that point.
            let a = centre(old);
            let u = Vec2::new(q.target.x - old.x, q.target.y - old.y);
            let mut f = wall_fraction(a, u, r, scene.arena.width(), scene.arena.height());
            for &b in near {
                f = f.min(disc_fraction(a, u, b, 2.0 * r));
            }
            let len = (u.x * u.x + u.y * u.y).sqrt();
            let mut f = (f * (1.0 - 1e-9) - CONTACT_MARGIN_MM / len.max(1e-300)).max(0.0);
            if f > 0.0 && !fits(a.along(u, f)) {
                let (mut lo, mut hi) = (0.0, f);
                for _ in 0..BISECTIONS {
                    let mid = 0.5 * (lo + hi);
                    if fits(a.along(u, mid)) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                f = lo;
            }
            let m = if f > 0.0 { a.along(u, f) } else { a };
            Pose::new(m.x, m.y, q.target.theta)
        };
        me.pose = pose;
        me.reached = reached;
    }
}

//! The Euclidean training run ([`Som::train_threads`]) with the nodes
//! split between threads, each owning one contiguous run of nodes (its
//! weights, norms, errors and the caches of module `euclidean`) for the
//! whole run.
//!
//! A step of Algorithm 6 on a fixed map is, per node, independent work
//! (move the node, score it for the next input) except for one global
//! decision: the winner. So each thread keeps its part's scores, and once
//! per step the threads post their part's best `(node, score)` on a
//! [`Board`] and read everyone's: the winner is the best of the posts in
//! node order, strict `>` from the first part on, which is
//! [`TieBreak::First`](crate::TieBreak::First)'s winner over the whole map
//! (the first node of the largest score). Every thread then computes its
//! own nodes' step sizes with the same expressions as the serial step
//! ([`MapGeometry`]), the winner's owner adds its error, and each thread
//! moves and scores its nodes with the serial step's code
//! ([`NodeCaches::step`]). Nothing is summed across threads, so the weights,
//! norms and errors are those of the serial run bit for bit, for any
//! thread count.
//!
//! Inputs: under [`Plan::Random`] every thread draws the input indices from
//! its own clone of the caller's generator, in the serial run's order (on
//! a map that does not grow and breaks ties to the first node, the input
//! draws are the only draws), and the calling thread's generator is the
//! caller's own, so it ends where the serial run leaves it.
//!
//! Waiting: a post is three atomics in one of two slots per part (by the
//! step's parity: a part cannot post step `s + 2` before every other part
//! has posted `s + 1`, which each does only after reading step `s`). A
//! reader spins briefly, then yields; it gives up with
//! [`SomError::Thread`] at once if the poster's thread has ended without
//! posting (a panic, or an error), and after [`STALL`] of waiting without
//! a post. The stall clock counts the gaps between the reader's own
//! checks, each capped at [`PAUSE`], so a process stopped and resumed
//! (SIGSTOP, a suspended laptop) does not count the pause as a stall. A
//! thread that never returns at all (a bug) is not freed by this: the
//! run still waits for it when it joins the threads.

use crate::error::{Result, SomError};
use crate::euclidean::{InputRanges, NodeCaches};
use crate::som::{MapGeometry, MapParts, NeighbourTable, Plan, Som, TrainReport, dist_sq, dot};
use rand::RngExt;
use rl_core::seed::RlRng;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How long a thread waits for another's post before giving up. A post
/// normally follows within one pass over a part of the map (microseconds
/// to milliseconds); this bounds the wait if a thread stalls.
pub(crate) const STALL: Duration = Duration::from_secs(60);

/// The longest gap between two checks of a waiting reader that counts
/// towards [`STALL`]: a longer gap means the process was not running.
const PAUSE: Duration = Duration::from_millis(100);

/// The most threads a split run starts (more are not used: the result is
/// the same for any count).
pub(crate) const MAX_THREADS: usize = 64;

/// Spins before a waiting thread starts yielding its core.
const SPINS: u32 = 2000;

/// One part's post for one step parity.
#[derive(Default)]
struct Slot {
    /// `step + 1` once the post for `step` is complete (0: none yet).
    seq: AtomicU64,
    node: AtomicUsize,
    score: AtomicU64,
}

/// One part's two slots, on their own cache lines (no false sharing
/// between the parts' spinning readers and posting writers).
#[derive(Default)]
#[repr(align(128))]
struct Slots([Slot; 2]);

/// The posts of every part, and whether each part's thread still runs.
struct Board {
    slots: Vec<Slots>,
    alive: Vec<AtomicBool>,
    /// [`STALL`] (shorter in tests).
    stall: Duration,
}

/// Marks a part's thread as ended when dropped (also when it unwinds).
struct Alive<'a>(&'a AtomicBool);

impl Drop for Alive<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

impl Board {
    fn new(parts: usize) -> Self {
        Board {
            slots: (0..parts).map(|_| Default::default()).collect(),
            alive: (0..parts).map(|_| AtomicBool::new(true)).collect(),
            stall: STALL,
        }
    }

    fn post(&self, part: usize, step: usize, (node, score): (usize, f64)) {
        let slot = &self.slots[part].0[step % 2];
        slot.node.store(node, Ordering::Relaxed);
        slot.score.store(score.to_bits(), Ordering::Relaxed);
        // Release: the two stores above are visible to whoever sees seq.
        slot.seq.store(step as u64 + 1, Ordering::Release);
    }

    fn read(&self, part: usize, step: usize) -> Result<(usize, f64)> {
        let slot = &self.slots[part].0[step % 2];
        let want = step as u64 + 1;
        let take = || {
            (slot.seq.load(Ordering::Acquire) == want).then(|| {
                (
                    slot.node.load(Ordering::Relaxed),
                    f64::from_bits(slot.score.load(Ordering::Relaxed)),
                )
            })
        };
        let mut spins = 0u32;
        // Time waited (gaps capped at PAUSE) and the last check's time.
        let (mut waited, mut last) = (Duration::ZERO, None::<Instant>);
        loop {
            if let Some(post) = take() {
                return Ok(post);
            }
            if !self.alive[part].load(Ordering::Acquire) {
                // A post made before the thread ended is visible now.
                return take().ok_or_else(|| {
                    SomError::Thread(format!("part {part} ended before posting step {step}"))
                });
            }
            if spins < SPINS {
                spins += 1;
                std::hint::spin_loop();
            } else {
                let now = Instant::now();
                if let Some(then) = last {
                    waited += now.duration_since(then).min(PAUSE);
                }
                last = Some(now);
                if waited > self.stall {
                    return Err(SomError::Thread(format!(
                        "no post from part {part} for step {step} within {:?}",
                        self.stall
                    )));
                }
                std::thread::yield_now();
            }
        }
    }
}

/// What every part reads and nobody writes.
struct Shared<'a, I> {
    inputs: &'a [I],
    input_norms: &'a [f64],
    ranges: &'a InputRanges,
    /// Every node's position (the winner may be in any part).
    coords: &'a [crate::som::Coord],
    geometry: MapGeometry,
    dim: usize,
    iterations: usize,
    per_iteration: usize,
    plan: &'a Plan<'a>,
    board: &'a Board,
}

/// One thread's nodes: `first..first + len` of the map.
struct Part<'a> {
    index: usize,
    first: usize,
    weights: &'a mut [f64],
    norms: &'a mut [f64],
    errors: &'a mut [f64],
}

impl<I: AsRef<[f64]> + Sync> Shared<'_, I> {
    /// Runs every step of the run on `part`, drawing random inputs from
    /// `rng`.
    fn run(&self, part: Part<'_>, rng: &mut RlRng) -> Result<()> {
        let _alive = Alive(&self.board.alive[part.index]);
        let Part {
            index,
            first,
            weights,
            norms,
            errors,
        } = part;
        let (dim, len) = (self.dim, errors.len());
        let coords = &self.coords[first..first + len];
        let p = self.geometry.params();
        let m = self.inputs.len();
        let total = self.iterations * self.per_iteration;
        let draw = |k: usize, rng: &mut RlRng| match self.plan {
            Plan::Fixed(order) => order[k],
            Plan::Random => rng.random_range(0..m),
        };
        let mut caches = NodeCaches::default();
        let (mut scores, mut coefs) = (Vec::with_capacity(len), Vec::with_capacity(len));
        let mut table = NeighbourTable::default();
        let mut i = draw(0, rng);
        caches.score_all((weights, norms, dim), self.inputs[i].as_ref(), &mut scores);
        let parts = self.board.slots.len();
        for step in 0..total {
            let x = self.inputs[i].as_ref();
            let (j, best) = crate::som::first_best(&scores);
            let mine = (first + j, best);
            self.board.post(index, step, mine);
            let mut win = if index == 0 {
                mine
            } else {
                self.board.read(0, step)?
            };
            for q in 1..parts {
                let post = if q == index {
                    mine
                } else {
                    self.board.read(q, step)?
                };
                if post.1 > win.1 {
                    win = post;
                }
            }
            let win = win.0;
            if let Some(local) = win.checked_sub(first).filter(|&l| l < len) {
                // The exact squared distance, as the serial run adds.
                errors[local] += dist_sq(x, &weights[local * dim..(local + 1) * dim]);
            }
            let t = step / self.per_iteration;
            let sigma = p.sigma_decay.at(p.sigma0, t, self.iterations);
            let kappa = p.kappa_decay.at(p.kappa0, t, self.iterations);
            self.geometry.coefficients(
                coords,
                self.coords[win],
                sigma,
                kappa,
                &mut table,
                &mut coefs,
            );
            let next = (step + 1 < total).then(|| draw(step + 1, rng));
            caches.step(
                (weights, norms, dim),
                (x, self.ranges.get(i), self.input_norms[i]),
                &coefs,
                next.map(|k| self.inputs[k].as_ref()),
                &mut scores,
            );
            if let Some(k) = next {
                i = k;
            }
        }
        Ok(())
    }
}

impl Som {
    /// [`Som::train_threads`]'s split run (the caller has checked that
    /// the map splits and the inputs are valid).
    pub(crate) fn run_split<I: AsRef<[f64]> + Sync>(
        &mut self,
        inputs: &[I],
        plan: Plan<'_>,
        threads: usize,
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        let input_norms: Vec<f64> = inputs.iter().map(|x| dot(x.as_ref(), x.as_ref())).collect();
        let ranges = InputRanges::new(inputs);
        let (iterations, per_iteration) = self.schedule_of(&plan, inputs.len());
        let geometry = MapGeometry::of(self);
        let n = self.len();
        let parts = threads.min(n).min(MAX_THREADS);
        let board = Board::new(parts);
        self.errors_mut().iter_mut().for_each(|e| *e = 0.0);
        self.refresh_norms();
        let MapParts {
            dim,
            coords,
            mut weights,
            mut norms,
            mut errors,
        } = self.parts_mut();
        let shared = Shared {
            inputs,
            input_norms: &input_norms,
            ranges: &ranges,
            coords,
            geometry,
            dim,
            iterations,
            per_iteration,
            plan: &plan,
            board: &board,
        };
        // Contiguous parts of n / parts nodes, the first n % parts one
        // larger.
        let mut split = Vec::with_capacity(parts);
        let mut first = 0;
        for index in 0..parts {
            let len = n / parts + usize::from(index < n % parts);
            let (w, wr) = std::mem::take(&mut weights).split_at_mut(len * dim);
            let (nr, nrest) = std::mem::take(&mut norms).split_at_mut(len);
            let (e, er) = std::mem::take(&mut errors).split_at_mut(len);
            (weights, norms, errors) = (wr, nrest, er);
            split.push(Part {
                index,
                first,
                weights: w,
                norms: nr,
                errors: e,
            });
            first += len;
        }
        let mut split = split.into_iter();
        let Some(own) = split.next() else {
            return Err(SomError::TooFewNodes("a split run"));
        };
        let outcome = std::thread::scope(|scope| {
            let mut handles = Vec::with_capacity(parts - 1);
            for part in split {
                let index = part.index;
                let (shared, mut rng) = (&shared, rng.clone());
                let spawned = std::thread::Builder::new()
                    .name(format!("som-split-{index}"))
                    .spawn_scoped(scope, move || shared.run(part, &mut rng));
                match spawned {
                    Ok(h) => handles.push(h),
                    Err(e) => {
                        // The started threads wait for this part and the
                        // ones not started: mark them ended, so that the
                        // started ones stop at once.
                        board.alive[0].store(false, std::sync::atomic::Ordering::Release);
                        for alive in &board.alive[index..] {
                            alive.store(false, std::sync::atomic::Ordering::Release);
                        }
                        for h in handles {
                            let _ = h.join();
                        }
                        return Err(SomError::Thread(format!(
                            "could not start thread {index}: {e}"
                        )));
                    }
                }
            }
            let own_outcome = shared.run(own, rng);
            // Report a panic first (the other parts' errors follow from
            // it), then the first error in part order.
            let mut panicked = None;
            let mut outcome = own_outcome;
            for (k, h) in handles.into_iter().enumerate() {
                match h.join() {
                    Ok(joined) => outcome = outcome.and(joined),
                    Err(_) => {
                        panicked.get_or_insert(k + 1);
                    }
                }
            }
            match panicked {
                Some(part) => Err(SomError::Thread(format!(
                    "the thread of part {part} panicked"
                ))),
                None => outcome,
            }
        });
        self.refresh_norms();
        outcome?;
        Ok(TrainReport {
            iterations,
            steps: iterations * per_iteration,
            growth_events: 0,
            nodes_before: n,
            nodes_after: n,
            total_error: self.total_error(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_post_is_read_by_step_and_parity() {
        let b = Board::new(2);
        b.post(1, 0, (7, 0.5));
        b.post(1, 1, (3, -2.0));
        assert_eq!(b.read(1, 0).unwrap(), (7, 0.5));
        assert_eq!(b.read(1, 1).unwrap(), (3, -2.0));
        // Step 2 reuses step 0's slot.
        b.post(1, 2, (9, f64::NEG_INFINITY));
        assert_eq!(b.read(1, 2).unwrap(), (9, f64::NEG_INFINITY));
    }

    #[test]
    fn a_thread_that_ends_without_posting_stops_its_readers() {
        let b = Board::new(2);
        drop(Alive(&b.alive[1]));
        assert!(matches!(b.read(1, 0), Err(SomError::Thread(_))));
    }

    #[test]
    fn a_post_made_before_the_thread_ended_is_still_read() {
        let b = Board::new(2);
        b.post(1, 4, (2, 1.0));
        drop(Alive(&b.alive[1]));
        assert_eq!(b.read(1, 4).unwrap(), (2, 1.0));
        assert!(b.read(1, 5).is_err());
    }

    /// A post that never comes, from a thread that still runs, ends the
    /// wait after the stall time.
    #[test]
    fn a_missing_post_times_out() {
        let mut b = Board::new(2);
        b.stall = Duration::from_millis(40);
        let start = Instant::now();
        let e = b.read(1, 0).unwrap_err();
        assert!(e.to_string().contains("within"), "{e}");
        assert!(start.elapsed() >= Duration::from_millis(40));
    }

    /// A reader waiting on another thread's post gets it (the waiting
    /// path: spinning, then yielding).
    #[test]
    fn a_reader_waits_for_a_late_post() {
        let b = Board::new(2);
        std::thread::scope(|s| {
            s.spawn(|| {
                let _alive = Alive(&b.alive[1]);
                std::thread::sleep(Duration::from_millis(30));
                b.post(1, 0, (5, 2.5));
            });
            assert_eq!(b.read(1, 0).unwrap(), (5, 2.5));
        });
    }
}

//! The colour-parallel solve: the sweeps of [`crate::solver`] on several threads, bit for bit
//! the same whatever the thread count (docs/simulator.md, "Parallel solve").
//!
//! The rows are in colour order ([`crate::solver`]): every colour class but the overflow
//! colour is a matching of the contact graph, so its updates touch disjoint grains, and
//! neither the order of a class's rows nor any division of a class among threads changes an
//! impulse or a velocity of the sequential sweep. A [`Plan`] cuts each sweep into *phases*: a
//! colour of at least [`MIN_SPLIT_ROWS`] rows is a parallel phase, cut into chunks of
//! [`CHUNK_ROWS`] rows; runs of smaller colours (and the overflow colour) are serial phases,
//! swept in order by one thread. The threads meet at a barrier after every phase.
//!
//! Locality: the engine numbers the solver's bodies in the cell list's spatial order and orders
//! each class by its rows' first body ([`order_by_key`]); a chunk goes to the thread that owns
//! its first body, thread t owning the band of bodies t·N/T..(t+1)·N/T. A thread's rows thus
//! mostly touch its own band and stay in its cache; only rows across the bands' borders share.
//!
//! Only the residual's two sums see the division. They are summed per chunk (per serial phase)
//! in row order and the partial sums added in plan order, by every thread, so the residual,
//! hence every stopping and ω decision ([`Controller`]), is a function of the plan alone, and
//! the plan a function of the state alone: the thread count changes no bit. Below
//! [`PARALLEL_MIN_ROWS`] the engine keeps the sequential solve, so every smaller system keeps
//! the bits it had before this module existed.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use crate::solver::{self, Body, Controller, OVERFLOW_COLOUR, Row};

/// Rows (contacts in the system) from which the engine solves with a [`Plan`]; smaller systems
/// keep the sequential sweep (`grainflow bench parallel` measures where sharing pays).
pub const PARALLEL_MIN_ROWS: usize = 4096;
/// Rows of a colour class from which it is shared among threads (a parallel phase).
pub const MIN_SPLIT_ROWS: usize = CHUNK_ROWS;
/// Rows per partial sum of the residual in a parallel phase, the unit of its division.
pub const CHUNK_ROWS: usize = 64;

/// Solver threads of worlds made from now on in this process (1 unless set): a setting of the
/// machine, not of the scene, since it changes no result.
static THREADS: AtomicUsize = AtomicUsize::new(1);

/// Sets the solver threads of worlds made from now on (at least 1).
pub fn set_threads(threads: usize) {
    THREADS.store(threads.max(1), Ordering::Relaxed);
}

/// The solver threads new worlds take ([`set_threads`]).
pub fn threads() -> usize {
    THREADS.load(Ordering::Relaxed)
}

/// The solver threads of one world besides the stepping thread: a pool of exactly `threads − 1`
/// threads that only this world uses (its threads meet at barriers, so they must all run at
/// once; a pool shared by two worlds stepping at the same time could deadlock), made at the
/// first parallel solve and kept, so that the threads stay on their cores between steps. The
/// stepping thread sweeps the first share itself, so its caches keep the rows it built. A
/// clone of a world starts without one.
#[derive(Default)]
pub struct Pool(Option<rayon::ThreadPool>);

impl Pool {
    /// The pool of `threads` threads (made, or remade for another count, here); `None` if the
    /// system refuses the threads (the solve then runs on the stepping thread alone, to the
    /// same bits).
    fn pool(&mut self, threads: usize) -> Option<&rayon::ThreadPool> {
        if self.0.as_ref().map(rayon::ThreadPool::current_num_threads) != Some(threads) {
            self.0 = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|k| format!("grainflow-solver-{k}"))
                .build()
                .ok();
        }
        self.0.as_ref()
    }
}

impl Clone for Pool {
    fn clone(&self) -> Pool {
        Pool(None)
    }
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let threads = self.0.as_ref().map(rayon::ThreadPool::current_num_threads);
        f.debug_tuple("Pool").field(&threads).finish()
    }
}

/// Rows `start..end` of a sweep, shared among the threads or swept by the first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Phase {
    start: usize,
    end: usize,
    parallel: bool,
    /// Index of its first partial sum.
    first_partial: usize,
}

impl Phase {
    fn partials(&self) -> usize {
        if self.parallel {
            (self.end - self.start).div_ceil(CHUNK_ROWS)
        } else {
            1
        }
    }
}

/// The phases of a sweep, from the colour classes.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    phases: Vec<Phase>,
    partials: usize,
}

impl Plan {
    /// The plan of rows whose colour c is `starts[c]..starts[c + 1]` (as
    /// [`crate::solver::Colouring`] fills them).
    pub(crate) fn build(&mut self, starts: &[u32]) {
        self.phases.clear();
        self.partials = 0;
        let mut serial: Option<(usize, usize)> = None;
        for c in 0..starts.len().saturating_sub(1) {
            let (a, b) = (starts[c] as usize, starts[c + 1] as usize);
            if a == b {
                continue;
            }
            if b - a >= MIN_SPLIT_ROWS && c != OVERFLOW_COLOUR {
                if let Some((s, e)) = serial.take() {
                    self.push(s, e, false);
                }
                self.push(a, b, true);
            } else {
                serial = Some(serial.map_or((a, b), |(s, _)| (s, b)));
            }
        }
        if let Some((s, e)) = serial {
            self.push(s, e, false);
        }
    }

    fn push(&mut self, start: usize, end: usize, parallel: bool) {
        let p = Phase {
            start,
            end,
            parallel,
            first_partial: self.partials,
        };
        self.partials += p.partials();
        self.phases.push(p);
    }

    /// Rows the plan covers.
    fn rows(&self) -> usize {
        self.phases.last().map_or(0, |p| p.end)
    }

    /// Phases shared among threads, and all phases.
    pub fn phase_counts(&self) -> (usize, usize) {
        let parallel = self.phases.iter().filter(|p| p.parallel).count();
        (parallel, self.phases.len())
    }

    /// Two disjoint copies of the system this plan is for (`rows`, `bodies`), for benchmarks of
    /// the division without border traffic: each phase holds the first copy's rows, then
    /// read-only padding rows up to a whole chunk, then the second copy's rows on bodies
    /// `n..2n`. On two threads, the first thread owns the first copy and the second the
    /// second (each chunk goes to the owner of its first body), so the threads share no body:
    /// the same phases and barriers as the plan on its own system, without the rows across the
    /// threads' bands.
    pub fn twin(&self, rows: &[Row], bodies: &[Body]) -> (Plan, Vec<Row>, Vec<Body>) {
        let n = bodies.len() as u32;
        let pad = Row {
            i: 0,
            j: 0,
            ..Row::default()
        };
        let (mut plan, mut out) = (Plan::default(), Vec::with_capacity(2 * rows.len() + 64));
        for p in &self.phases {
            let start = out.len();
            let a = &rows[p.start..p.end];
            out.extend_from_slice(a);
            if p.parallel {
                let padded = a.len().div_ceil(CHUNK_ROWS) * CHUNK_ROWS;
                out.extend((a.len()..padded).map(|_| pad));
            }
            out.extend(a.iter().map(|r| Row {
                i: r.i + n,
                j: r.j + n,
                ..*r
            }));
            plan.push(start, out.len(), p.parallel);
        }
        let twins = bodies.iter().chain(bodies).copied().collect();
        (plan, out, twins)
    }

    /// Rows in parallel phases.
    pub fn parallel_rows(&self) -> usize {
        self.phases
            .iter()
            .filter(|p| p.parallel)
            .map(|p| p.end - p.start)
            .sum()
    }
}

/// A grain's velocity as the threads share it (bits of f64 in relaxed atomics: plain loads and
/// stores on the machine, ordered by the barrier between phases). 32 bytes, two to a cache
/// line: the bodies are in spatial order, so line-mates belong to one thread except at the
/// borders of the threads' bands.
#[derive(Debug)]
#[repr(align(32))]
struct SharedBody {
    vx: AtomicU64,
    vy: AtomicU64,
    inv_mass: f64,
}

/// [`solver::sweep`] over `rows` with shared velocities: the same operations in the same
/// order, so the same bits.
fn sweep_shared(rows: &mut [Row], bodies: &[SharedBody], omega: f64) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    let load = |a: &AtomicU64| f64::from_bits(a.load(Ordering::Relaxed));
    let store = |a: &AtomicU64, v: f64| a.store(v.to_bits(), Ordering::Relaxed);
    for r in rows.iter_mut() {
        let (bi, bj) = (&bodies[r.i as usize], &bodies[r.j as usize]);
        let (vix, viy, vjx, vjy) = (load(&bi.vx), load(&bi.vy), load(&bj.vx), load(&bj.vy));
        let u = (vjx - vix) * r.nx + (vjy - viy) * r.ny;
        let p_new = (r.p + omega * r.mu * (r.b - u)).max(0.0);
        let dp = p_new - r.p;
        if dp != 0.0 {
            let (ai, aj) = (dp * bi.inv_mass, dp * bj.inv_mass);
            store(&bi.vx, vix - ai * r.nx);
            store(&bi.vy, viy - ai * r.ny);
            store(&bj.vx, vjx + aj * r.nx);
            store(&bj.vy, vjy + aj * r.ny);
            r.p = p_new;
        }
        num += dp * dp * r.inv_mu;
        den += p_new * p_new * r.inv_mu;
    }
    (num, den)
}

/// A thread's rows of one phase.
struct Piece<'a> {
    phase: usize,
    /// Index of the partial sum of its first row.
    first_partial: usize,
    /// Whether its partial sums are per chunk (a parallel phase) or one (a serial phase).
    chunked: bool,
    rows: &'a mut [Row],
}

/// Sense-free spinning barrier (a generation counter): the phases are microseconds long, too
/// short to sleep between. It yields the core after a while, so that a thread descheduled by a
/// busy machine does not leave the others spinning for its time slice.
#[derive(Debug)]
struct Barrier {
    threads: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
}

impl Barrier {
    fn new(threads: usize) -> Barrier {
        Barrier {
            threads,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
        }
    }

    fn wait(&self) {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
            return;
        }
        let mut spins = 0u32;
        while self.generation.load(Ordering::Acquire) == generation {
            if spins < 1 << 14 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// Partial sums of the residual, two buffers (sweeps alternate, so that a thread still adding
/// up one sweep's sums never sees the next sweep's being written).
#[derive(Debug)]
struct Partials {
    sums: [Vec<[AtomicU64; 2]>; 2],
}

impl Partials {
    fn new(n: usize) -> Partials {
        let one = || {
            (0..n)
                .map(|_| [AtomicU64::new(0), AtomicU64::new(0)])
                .collect()
        };
        Partials {
            sums: [one(), one()],
        }
    }

    fn set(&self, buffer: usize, k: usize, (num, den): (f64, f64)) {
        let s = &self.sums[buffer][k];
        s[0].store(num.to_bits(), Ordering::Relaxed);
        s[1].store(den.to_bits(), Ordering::Relaxed);
    }

    /// The sweep's sums: the partial sums added in plan order.
    fn total(&self, buffer: usize) -> (f64, f64) {
        self.sums[buffer].iter().fold((0.0, 0.0), |(n, d), s| {
            (
                n + f64::from_bits(s[0].load(Ordering::Relaxed)),
                d + f64::from_bits(s[1].load(Ordering::Relaxed)),
            )
        })
    }
}

/// Sweeps a piece, recording its partial sums; the sequential sweep's arithmetic with `sweep`.
fn sweep_piece(
    piece: &mut Piece<'_>,
    mut sweep: impl FnMut(&mut [Row]) -> (f64, f64),
    mut record: impl FnMut(usize, (f64, f64)),
) {
    if piece.chunked {
        for (k, chunk) in piece.rows.chunks_mut(CHUNK_ROWS).enumerate() {
            record(piece.first_partial + k, sweep(chunk));
        }
    } else {
        record(piece.first_partial, sweep(piece.rows));
    }
}

/// Orders the rows of each colour class by `key` (then by contact), which must be a function
/// of the state: a class is a matching, so its order changes no impulse or velocity; with the
/// spatial rank of a grain as key, the threads' contiguous shares of a class become regions of
/// the box, which keeps most grains in the cache of one thread. `order` and `starts` as
/// [`crate::solver::Colouring`] fills them (each class in increasing contact index); `key(k)`
/// is the key of contact `k`, below `keys`. The overflow colour keeps its order.
///
/// In time linear in the rows and `keys`: one counting sort of all the classes' rows by key,
/// then each row back to its class in that order, so each class comes out by (key, contact),
/// the order of `sort_unstable_by_key(|&k| (key(k), k))` on each class (tested). That sort held
/// ≈ 4.7 % of a dense step's samples at N = 4000 (perf, ν = 0.8, e = 0).
pub(crate) fn order_by_key(
    order: &mut [u32],
    starts: &[u32],
    key: impl Fn(u32) -> u32,
    keys: usize,
    scratch: &mut OrderScratch,
) {
    // Colouring::build's 65 entries: classes 0..=62 sortable, 63 the overflow colour.
    if starts.len() <= OVERFLOW_COLOUR {
        return;
    }
    let sortable = starts[OVERFLOW_COLOUR] as usize;
    let OrderScratch {
        counts,
        by_key,
        class,
        sorted,
    } = scratch;
    counts.clear();
    counts.resize(keys + 1, 0);
    for &k in &order[..sortable] {
        counts[key(k) as usize + 1] += 1;
    }
    for q in 1..=keys {
        counts[q] += counts[q - 1];
    }
    // Positions in `order` by key, ascending within a key (stable).
    by_key.clear();
    by_key.resize(sortable, 0);
    for (pos, &k) in order[..sortable].iter().enumerate() {
        let at = &mut counts[key(k) as usize];
        by_key[*at as usize] = pos as u32;
        *at += 1;
    }
    // Each position's class, then every row back to its class in key order.
    class.clear();
    for (c, w) in starts[..=OVERFLOW_COLOUR].windows(2).enumerate() {
        class.extend(std::iter::repeat_n(c as u8, (w[1] - w[0]) as usize));
    }
    let mut next = [0u32; OVERFLOW_COLOUR];
    next.iter_mut().zip(starts).for_each(|(n, &s)| *n = s);
    sorted.clear();
    sorted.resize(sortable, 0);
    for &pos in by_key.iter() {
        let slot = &mut next[class[pos as usize] as usize];
        sorted[*slot as usize] = order[pos as usize];
        *slot += 1;
    }
    order[..sortable].copy_from_slice(sorted);
}

/// Scratch of [`order_by_key`], kept between steps.
#[derive(Clone, Debug, Default)]
pub(crate) struct OrderScratch {
    counts: Vec<u32>,
    by_key: Vec<u32>,
    class: Vec<u8>,
    sorted: Vec<u32>,
}

/// Solves `rows` (which `plan` was built for) on `threads` threads as `ctl` says and returns
/// the controller as the solve left it. The result does not depend on `threads`.
///
/// # Panics
/// If `plan` does not cover `rows` (a plan is built for its rows).
pub fn solve(
    plan: &Plan,
    rows: &mut [Row],
    bodies: &mut [Body],
    mut ctl: Controller,
    threads: usize,
    pool: &mut Pool,
) -> Controller {
    assert_eq!(plan.rows(), rows.len(), "the plan is built for these rows");
    if rows.is_empty() {
        return solver::run(rows, bodies, ctl);
    }
    let mut threads = threads.clamp(1, 64);
    // The calling thread sweeps the first piece itself: the pool holds the others.
    let pool = match threads {
        1 => None,
        _ => pool.pool(threads - 1),
    };
    if pool.is_none() {
        threads = 1;
    }
    let pieces = divide(plan, rows, bodies.len(), threads);
    let Some(pool) = pool else {
        // The same partial sums, without atomics or barriers.
        let mut sums = vec![(0.0, 0.0); plan.partials];
        let mut mine = pieces.into_iter().next().unwrap_or_default();
        while ctl.wants_sweep() {
            let omega = ctl.omega();
            for piece in &mut mine {
                sweep_piece(
                    piece,
                    |r| solver::sweep(r, bodies, omega),
                    |k, s| sums[k] = s,
                );
            }
            let total = sums.iter().fold((0.0, 0.0), |(n, d), s| (n + s.0, d + s.1));
            ctl.after_sweep(solver::quad_norm(total));
        }
        return ctl;
    };
    let shared: Vec<SharedBody> = bodies
        .iter()
        .map(|b| SharedBody {
            vx: AtomicU64::new(b.vx.to_bits()),
            vy: AtomicU64::new(b.vy.to_bits()),
            inv_mass: b.inv_mass,
        })
        .collect();
    let partials = Partials::new(plan.partials);
    let barrier = Barrier::new(threads);
    let phases = plan.phases.len();
    let worker = |mut mine: Vec<Piece<'_>>, mut ctl: Controller| -> Controller {
        let mut buffer = 0;
        while ctl.wants_sweep() {
            let omega = ctl.omega();
            let mut next = 0;
            for phase in 0..phases {
                while next < mine.len() && mine[next].phase == phase {
                    sweep_piece(
                        &mut mine[next],
                        |r| sweep_shared(r, &shared, omega),
                        |k, s| partials.set(buffer, k, s),
                    );
                    next += 1;
                }
                barrier.wait();
            }
            ctl.after_sweep(solver::quad_norm(partials.total(buffer)));
            buffer ^= 1;
        }
        ctl
    };
    // The calling thread sweeps the first pieces and each pool thread takes the pieces of one
    // other (the pool has exactly one thread per other piece list, and a job never yields to
    // rayon, so no thread takes two); the calling thread's controller is returned (every
    // thread's reaches the same state: same residuals). A panicking thread would leave the
    // others at a barrier; the kernels index only grains the rows name, which the engine
    // builds in range.
    let mut pieces = pieces.into_iter();
    let first = pieces.next().unwrap_or_default();
    let worker = &worker;
    pool.in_place_scope(|s| {
        for mine in pieces {
            s.spawn(move |_| {
                worker(mine, ctl);
            });
        }
        ctl = worker(first, ctl);
    });
    for (b, s) in bodies.iter_mut().zip(&shared) {
        b.vx = f64::from_bits(s.vx.load(Ordering::Relaxed));
        b.vy = f64::from_bits(s.vy.load(Ordering::Relaxed));
    }
    ctl
}

/// Cuts `rows` into each thread's pieces, in phase order: a parallel phase's chunks to the
/// thread that owns the body of the chunk's first row (thread t owns bodies
/// `t·n/threads..(t+1)·n/threads`, a band of the box when bodies are in spatial order), a
/// serial phase to the first thread. The rows of a class are ordered by their first body
/// ([`order_by_key`]), so each thread's chunks of a phase are contiguous.
fn divide<'a>(
    plan: &Plan,
    rows: &'a mut [Row],
    bodies: usize,
    threads: usize,
) -> Vec<Vec<Piece<'a>>> {
    // (thread, phase, first partial, chunked, rows) in row order.
    let mut cuts: Vec<(usize, usize, usize, bool, usize)> = Vec::new();
    let owner = |row: &Row| (row.i as usize * threads / bodies.max(1)).min(threads - 1);
    for (index, p) in plan.phases.iter().enumerate() {
        if !p.parallel {
            cuts.push((0, index, p.first_partial, false, p.end - p.start));
            continue;
        }
        let chunks = p.partials();
        let mut c = 0;
        while c < chunks {
            let t = owner(&rows[p.start + c * CHUNK_ROWS]);
            let mut e = c + 1;
            while e < chunks && owner(&rows[p.start + e * CHUNK_ROWS]) == t {
                e += 1;
            }
            let len = (e * CHUNK_ROWS).min(p.end - p.start) - c * CHUNK_ROWS;
            cuts.push((t, index, p.first_partial + c, true, len));
            c = e;
        }
    }
    let mut out: Vec<Vec<Piece<'a>>> = (0..threads).map(|_| Vec::new()).collect();
    let mut rest = rows;
    for (t, phase, first_partial, chunked, len) in cuts {
        let (rows, tail) = std::mem::take(&mut rest).split_at_mut(len);
        rest = tail;
        out[t].push(Piece {
            phase,
            first_partial,
            chunked,
            rows,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Colouring;

    /// The linear ordering is the per-class comparison sort it replaced, on a coloured random
    /// system with many keys shared across classes (a grain is the first grain of several
    /// contacts) and with the overflow colour left as it is.
    #[test]
    fn order_by_key_is_the_per_class_sort() {
        let (rows, _, c) = system(900, 2500, 4);
        let (i, _): (Vec<u32>, Vec<u32>) = rows.iter().map(|r| (r.i, r.j)).unzip();
        // Keys: a permutation of the grains (as the spatial rank is).
        let mut rank: Vec<u32> = (0..900).collect();
        let mut rng = crate::rng::Rng::new(5, 1);
        for k in (1..rank.len()).rev() {
            let m = ((rng.uniform() * (k + 1) as f64) as usize).min(k);
            rank.swap(k, m);
        }
        let key = |k: u32| rank[i[k as usize] as usize];
        for starts in [c.starts.clone(), {
            // The same rows with the last third moved into the overflow colour.
            let mut s = c.starts.clone();
            let cut = s[64] - s[64] / 3;
            for e in s.iter_mut().skip(1).take(63) {
                *e = (*e).min(cut);
            }
            s
        }] {
            let mut want = c.order.clone();
            for cl in 0..OVERFLOW_COLOUR {
                let (a, b) = (starts[cl] as usize, starts[cl + 1] as usize);
                want[a..b].sort_unstable_by_key(|&k| (key(k), k));
            }
            let mut got = c.order.clone();
            order_by_key(&mut got, &starts, key, 900, &mut OrderScratch::default());
            assert_eq!(got, want);
        }
    }

    /// A random dense-ish contact system: `n` grains, each in contact with a few random
    /// others, approaching so that impulses are needed.
    fn system(n: usize, contacts: usize, seed: u64) -> (Vec<Row>, Vec<Body>, Colouring) {
        let mut rng = crate::rng::Rng::new(seed, 9);
        let mut pairs = std::collections::BTreeSet::new();
        while pairs.len() < contacts {
            let a = (rng.uniform() * n as f64) as u32 % n as u32;
            // Neighbours close in index, as contacts of a cell-ordered packing are, plus a few
            // far ones.
            let off = 1 + (rng.uniform() * 12.0) as u32;
            let b = (a + off) % n as u32;
            if a != b {
                pairs.insert((a.min(b), a.max(b)));
            }
        }
        let (i, j): (Vec<u32>, Vec<u32>) = pairs.into_iter().unzip();
        let mut c = Colouring::default();
        c.build(&i, &j, n);
        let bodies: Vec<Body> = (0..n)
            .map(|_| Body {
                vx: rng.normal(),
                vy: rng.normal(),
                inv_mass: 0.5 + rng.uniform(),
                pad: 0.0,
            })
            .collect();
        let rows = c
            .order
            .iter()
            .map(|&k| {
                let k = k as usize;
                let a = rng.uniform() * std::f64::consts::TAU;
                let mu = 1.0 / (bodies[i[k] as usize].inv_mass + bodies[j[k] as usize].inv_mass);
                Row {
                    i: i[k],
                    j: j[k],
                    nx: a.cos(),
                    ny: a.sin(),
                    mu,
                    inv_mu: 1.0 / mu,
                    b: 0.3 * rng.normal(),
                    p: 0.0,
                }
            })
            .collect();
        (rows, bodies, c)
    }

    fn bits(rows: &[Row], bodies: &[Body]) -> Vec<u64> {
        rows.iter()
            .map(|r| r.p.to_bits())
            .chain(bodies.iter().flat_map(|b| [b.vx.to_bits(), b.vy.to_bits()]))
            .collect()
    }

    #[test]
    fn every_thread_count_gives_the_same_bits() {
        let (rows0, bodies0, c) = system(3000, 9000, 7);
        let mut plan = Plan::default();
        plan.build(&c.starts);
        let (par, all) = plan.phase_counts();
        assert!(
            par >= 3 && all > par,
            "parallel and serial phases: {par} of {all}"
        );
        for rule in [
            Controller::fixed(1.0, 1e-6, 60),
            Controller::adaptive(1e-6, 60, 3, true),
        ] {
            let run = |threads| {
                let (mut rows, mut bodies) = (rows0.clone(), bodies0.clone());
                let s = solve(
                    &plan,
                    &mut rows,
                    &mut bodies,
                    rule,
                    threads,
                    &mut Pool::default(),
                )
                .stats();
                (bits(&rows, &bodies), s.sweeps, s.residual.to_bits())
            };
            let one = run(1);
            assert!(one.1 > 5, "a real solve: {} sweeps", one.1);
            for threads in [2, 3, 4, 7] {
                assert!(run(threads) == one, "{threads} threads differ from one");
            }
        }
    }

    #[test]
    fn impulses_and_velocities_are_the_sequential_sweeps() {
        // The division only changes how the residual is summed: with the sweep count fixed
        // (tolerance 0), impulses and velocities equal the sequential solve's bit for bit.
        let (rows0, bodies0, c) = system(3000, 9000, 8);
        let mut plan = Plan::default();
        plan.build(&c.starts);
        let (mut r1, mut b1) = (rows0.clone(), bodies0.clone());
        let s1 = solver::solve(&mut r1, &mut b1, 1.3, 0.0, 25);
        let (mut r2, mut b2) = (rows0, bodies0);
        let s2 = solve(
            &plan,
            &mut r2,
            &mut b2,
            Controller::fixed(1.3, 0.0, 25),
            2,
            &mut Pool::default(),
        )
        .stats();
        assert_eq!((s1.sweeps, s2.sweeps), (25, 25));
        assert!(bits(&r1, &b1) == bits(&r2, &b2));
        // The sums differ in rounding only.
        assert!((s1.residual - s2.residual).abs() <= 1e-12 * s1.residual);
    }

    #[test]
    fn a_plan_of_one_phase_is_the_sequential_solve() {
        // Few rows: every colour is below MIN_SPLIT_ROWS, one serial phase, one partial sum.
        let (rows0, bodies0, c) = system(80, 120, 9);
        let mut plan = Plan::default();
        plan.build(&c.starts);
        assert_eq!(plan.phase_counts(), (0, 1));
        let (mut r1, mut b1) = (rows0.clone(), bodies0.clone());
        let s1 = solver::solve(&mut r1, &mut b1, 1.0, 1e-9, 200);
        let (mut r2, mut b2) = (rows0, bodies0);
        let s2 = solve(
            &plan,
            &mut r2,
            &mut b2,
            Controller::fixed(1.0, 1e-9, 200),
            2,
            &mut Pool::default(),
        )
        .stats();
        assert_eq!(s1, s2);
        assert!(bits(&r1, &b1) == bits(&r2, &b2));
    }

    #[test]
    fn each_copy_of_a_twin_is_solved_as_the_system_alone() {
        // Two disjoint copies, 20 sweeps fixed: each copy's impulses and velocities are the
        // system's own, on 1 and 2 threads (the padding rows change nothing).
        let (rows0, bodies0, c) = system(3000, 9000, 10);
        let mut plan = Plan::default();
        plan.build(&c.starts);
        let (mut r1, mut b1) = (rows0.clone(), bodies0.clone());
        let ctl = Controller::fixed(1.0, 0.0, 20);
        solve(&plan, &mut r1, &mut b1, ctl, 1, &mut Pool::default());
        let (twin, tr, tb) = plan.twin(&rows0, &bodies0);
        for threads in [1, 2] {
            let (mut r2, mut b2) = (tr.clone(), tb.clone());
            solve(&twin, &mut r2, &mut b2, ctl, threads, &mut Pool::default());
            let n = bodies0.len();
            assert!(bits(&[], &b2[..n]) == bits(&[], &b1) && bits(&[], &b2[n..]) == bits(&[], &b1));
            let real: Vec<Row> = r2.iter().filter(|r| r.mu != 0.0).copied().collect();
            let (a, b): (Vec<Row>, Vec<Row>) = real.iter().partition(|r| (r.i as usize) < n);
            let p = |v: &[Row]| v.iter().map(|r| r.p.to_bits()).collect::<Vec<_>>();
            let mut want = p(&r1);
            want.sort_unstable();
            for copy in [a, b] {
                let mut got = p(&copy);
                got.sort_unstable();
                assert!(got == want, "{threads} threads: a copy's impulses differ");
            }
        }
    }

    #[test]
    fn the_overflow_colour_is_never_shared() {
        let mut starts = vec![0u32; 65];
        for (c, s) in starts.iter_mut().enumerate().skip(1) {
            *s = if c <= 63 { 0 } else { 1000 };
        }
        // Everything in colour 63.
        let mut plan = Plan::default();
        plan.build(&starts);
        assert_eq!(plan.phase_counts(), (0, 1));
    }
}

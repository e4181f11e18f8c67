//! Contact networks (paper Fig. 2: "grains that collide during a small time interval",
//! coloured by network): within consecutive windows of `network_window` strain (time units
//! without shear; aligned to the first analysed step; a window closes at the first step at
//! which the steps it holds span at least that duration, so 0 means one step; a last,
//! incomplete window is dropped), grains are connected when they were engaged in a common
//! collision episode ([`crate::episodes`]: an impulse, or an episode not yet separated by ε)
//! at any step of the window, so that the solver's flicker neither splits nor joins networks
//! and the result converges as Δt → 0. The connected components with at least two grains are
//! the clusters. Per window (value at its last step):
//! number of clusters, number-mean size, grain-weighted mean size Σs²/Σs, largest size, and the
//! fraction of grains in clusters. Tables: `cluster_sizes` (size distribution over all windows)
//! and `network_snapshot` (the last window: grain positions at its last step, component, window length).

use polars::prelude::*;

use crate::episodes::key_pair;
use crate::error::{AnalysisError, Result};
use crate::frames::Batch;
use crate::observable::{BatchValues, Finished, Inputs, Observable, Series, SeriesSpec};
use crate::options::{RunContext, WindowClock};

/// Union–find with path halving and union by size.
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// Resets to singletons.
    pub fn reset(&mut self) {
        for (k, p) in self.parent.iter_mut().enumerate() {
            *p = k as u32;
        }
        self.size.fill(1);
    }

    /// Root of `a`.
    pub fn find(&mut self, mut a: usize) -> usize {
        while self.parent[a] as usize != a {
            let g = self.parent[self.parent[a] as usize];
            self.parent[a] = g;
            a = g as usize;
        }
        a
    }

    /// Joins the components of `a` and `b`.
    pub fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra as u32;
        self.size[ra] += self.size[rb];
    }

    /// Component label of every element: clusters (size ≥ 2) numbered 0, 1, ... by decreasing
    /// size (ties by smallest member), singletons −1; and the cluster sizes in that order.
    pub fn labels(&mut self) -> (Vec<i32>, Vec<usize>) {
        let n = self.parent.len();
        let roots: Vec<usize> = (0..n).map(|a| self.find(a)).collect();
        let mut first = vec![usize::MAX; n];
        let mut count = vec![0usize; n];
        for (a, &r) in roots.iter().enumerate() {
            count[r] += 1;
            first[r] = first[r].min(a);
        }
        let mut clusters: Vec<usize> = (0..n).filter(|&r| count[r] >= 2).collect();
        clusters.sort_by_key(|&r| (std::cmp::Reverse(count[r]), first[r]));
        let mut label_of = vec![-1i32; n];
        for (l, &r) in clusters.iter().enumerate() {
            label_of[r] = l as i32;
        }
        let labels = roots.iter().map(|&r| label_of[r]).collect();
        (labels, clusters.iter().map(|&r| count[r]).collect())
    }
}

/// Step, x, y, component label and steps of the last window.
type Snapshot = (u64, Vec<f64>, Vec<f64>, Vec<i32>, u64);

/// The contact-network observable.
#[derive(Debug, Default)]
pub struct Networks {
    uf: Option<UnionFind>,
    sizes: Vec<u64>,
    windows: u64,
    snapshot: Option<Snapshot>,
    /// The windows (created with the run's options) and the steps of the current one so far.
    clock: Option<WindowClock>,
    steps: u64,
}

/// Options of the contact networks (`AnalysisOptions::networks`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkOptions {
    /// Duration of a network window (paper Fig. 2) in strain γ̇ t (in time units for a run
    /// without shear); 0 = one step. Grains engaged in a common collision episode during the
    /// window are connected.
    pub window: f64,
}

impl Default for NetworkOptions {
    fn default() -> Self {
        Self {
            window: crate::options::NETWORK_WINDOW_DEFAULT,
        }
    }
}

impl NetworkOptions {
    /// Checks the value, naming the CLI option.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.window.is_finite() && self.window >= 0.0) {
            return Err(format!(
                "--network-window must be ≥ 0 (strain), got {}",
                self.window
            ));
        }
        Ok(())
    }
}

crate::declare_series! {
    CLUSTERS = SeriesSpec::new(
        "clusters",
        "1",
        "collision-episode networks (≥ 2 grains) per window",
    );
    CLUSTER_MEAN = SeriesSpec::new(
        "cluster_mean",
        "grains",
        "number-mean cluster size per window",
    );
    CLUSTER_MEAN_W = SeriesSpec::new(
        "cluster_mean_w",
        "grains",
        "grain-weighted mean cluster size Σs²/Σs",
    );
    CLUSTER_MAX = SeriesSpec::new("cluster_max", "grains", "largest cluster per window");
    CLUSTER_FRACTION = SeriesSpec::new("cluster_fraction", "1", "fraction of grains in clusters");
}

impl Observable for Networks {
    fn name(&self) -> &'static str {
        "networks"
    }
    /// Reads the pairs engaged in an episode.
    fn inputs(&self) -> Inputs {
        Inputs {
            episodes: true,
            ..Inputs::NONE
        }
    }

    fn series(&self) -> &'static [Series] {
        SERIES
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let clock = self
            .clock
            .get_or_insert_with(|| WindowClock::new(ctx.opts.networks.window, ctx.bx.shear_rate));
        let uf = self.uf.get_or_insert_with(|| UnionFind::new(ctx.n));
        let mut out = BatchValues::new(SERIES, batch.len());
        for k in 0..batch.len() {
            let sd = batch.step(k);
            if self.steps == 0 {
                uf.reset();
            }
            for &key in sd.engaged {
                let (i, j) = key_pair(key);
                uf.union(i as usize, j as usize);
            }
            self.steps += 1;
            if clock.tick(sd.dt).is_none() {
                out.push_undefined(SERIES);
                continue;
            }
            let window_steps = std::mem::take(&mut self.steps);
            let (labels, sizes) = uf.labels();
            self.windows += 1;
            for &s in &sizes {
                if self.sizes.len() <= s {
                    self.sizes.resize(s + 1, 0);
                }
                self.sizes[s] += 1;
            }
            let nc = sizes.len() as f64;
            let in_clusters: usize = sizes.iter().sum();
            let s2: usize = sizes.iter().map(|s| s * s).sum();
            out.push(CLUSTERS, nc);
            out.push_opt(CLUSTER_MEAN, (nc > 0.0).then(|| in_clusters as f64 / nc));
            out.push_opt(
                CLUSTER_MEAN_W,
                (in_clusters > 0).then(|| s2 as f64 / in_clusters as f64),
            );
            out.push(CLUSTER_MAX, sizes.first().copied().unwrap_or(0) as f64);
            out.push(CLUSTER_FRACTION, in_clusters as f64 / ctx.n as f64);
            self.snapshot = Some((sd.step, sd.x.to_vec(), sd.y.to_vec(), labels, window_steps));
        }
        Ok(out)
    }

    fn finish(&mut self, ctx: &RunContext) -> Result<Finished> {
        let total: u64 = self.sizes.iter().sum();
        let sizes: Vec<u32> = (0..self.sizes.len() as u32)
            .filter(|&s| self.sizes[s as usize] > 0)
            .collect();
        let counts: Vec<u64> = sizes.iter().map(|&s| self.sizes[s as usize]).collect();
        let frac: Vec<f64> = counts
            .iter()
            .map(|&c| c as f64 / total.max(1) as f64)
            .collect();
        let dist = DataFrame::new(
            sizes.len(),
            vec![
                Column::new("size".into(), sizes),
                Column::new("count".into(), counts),
                Column::new("fraction".into(), frac),
            ],
        )
        .map_err(AnalysisError::polars("building the cluster-size table"))?;
        let mut tables = vec![("cluster_sizes".to_owned(), dist)];
        let mut warnings = Vec::new();
        if let Some((step, x, y, labels, window_steps)) = self.snapshot.take() {
            let n = x.len();
            let snap = DataFrame::new(
                n,
                vec![
                    Column::new("step".into(), vec![step; n]),
                    Column::new("grain".into(), (0..n as u32).collect::<Vec<_>>()),
                    Column::new("x".into(), x),
                    Column::new("y".into(), y),
                    Column::new("diameter".into(), ctx.diameter.clone()),
                    Column::new("component".into(), labels),
                    Column::new("window_steps".into(), vec![window_steps; n]),
                    Column::new("window_strain".into(), vec![ctx.opts.networks.window; n]),
                ],
            )
            .map_err(AnalysisError::polars("building the network snapshot"))?;
            tables.push(("network_snapshot".to_owned(), snap));
        } else {
            warnings.push(format!(
                "contact networks: the selection is shorter than one window of {} strain",
                ctx.opts.networks.window
            ));
        }
        Ok(Finished {
            scalars: vec![],
            tables,
            warnings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_built_graph_gives_its_components() {
        // 0-1-2 chain, 3-4 pair, 5 alone, 6-7-8-9 ring.
        let mut uf = UnionFind::new(10);
        for (a, b) in [(0, 1), (1, 2), (3, 4), (6, 7), (7, 8), (8, 9), (9, 6)] {
            uf.union(a, b);
        }
        let (labels, sizes) = uf.labels();
        assert_eq!(sizes, vec![4, 3, 2]);
        assert_eq!(labels, vec![1, 1, 1, 2, 2, -1, 0, 0, 0, 0]);
        uf.reset();
        let (labels, sizes) = uf.labels();
        assert!(sizes.is_empty());
        assert!(labels.iter().all(|&l| l == -1));
    }
}

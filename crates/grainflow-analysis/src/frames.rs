//! The recording as polars frames, built one MCAP chunk at a time.
//!
//! A [`Batch`] holds the steps of one chunk as three frames:
//!
//! | frame      | one row per      | columns |
//! |------------|------------------|---------|
//! | `steps`    | step             | step, time, strain, lees_edwards_offset, contacts, solver stats, the simulator's online diagnostics |
//! | `grains`   | grain and step   | step, time, strain, grain, diameter, mass, x, y, vx, vy |
//! | `contacts` | active contact   | step, i, j, nx, ny, gap, impulse, normal_velocity_pre, image_x, image_y, was_active_prev |
//!
//! `was_active_prev` is true when the pair (i, j) carried an impulse at the previous step; it is
//! null on the first step of a selection (no previous step read). The previous step's pairs are
//! carried across chunk boundaries by [`FrameBuilder`]. Units and signs: `docs/units.md`.

use grainflow_format::proto;
use polars::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::options::RunContext;

/// Columns of the `grains` frame.
pub const GRAIN_COLUMNS: &[&str] = &[
    "step", "time", "strain", "grain", "diameter", "mass", "x", "y", "vx", "vy",
];
/// Columns of the `contacts` frame.
pub const CONTACT_COLUMNS: &[&str] = &[
    "step",
    "i",
    "j",
    "nx",
    "ny",
    "gap",
    "impulse",
    "normal_velocity_pre",
    "image_x",
    "image_y",
    "was_active_prev",
];

/// The steps of one chunk as polars frames, with per-step row offsets.
pub struct Batch {
    /// One row per step.
    pub steps: DataFrame,
    /// One row per grain and step.
    pub grains: DataFrame,
    /// One row per active contact and step.
    pub contacts: DataFrame,
    grain_off: Vec<usize>,
    contact_off: Vec<usize>,
    was_prev: Vec<bool>,
    has_prev: Vec<bool>,
    meta: Vec<StepMeta>,
}

#[derive(Clone, Copy)]
struct StepMeta {
    step: u64,
    time: f64,
    strain: f64,
    delta: f64,
    diag: proto::Diagnostics,
    solver: proto::SolverStats,
}

/// One step of a [`Batch`]: borrowed columns of the frames, sliced to this step's rows.
#[derive(Clone, Copy)]
pub struct StepData<'a> {
    /// Step index n.
    pub step: u64,
    /// Time n Δt.
    pub time: f64,
    /// Strain γ̇ t.
    pub strain: f64,
    /// Lees–Edwards offset δ of this step's positions.
    pub delta: f64,
    /// The simulator's online observables for this step.
    pub diag: proto::Diagnostics,
    /// Grain positions (wrapped) and laboratory velocities.
    pub x: &'a [f64],
    /// See `x`.
    pub y: &'a [f64],
    /// See `x`.
    pub vx: &'a [f64],
    /// See `x`.
    pub vy: &'a [f64],
    /// Contact pairs (i < j), in the solver's order.
    pub ci: &'a [u32],
    /// See `ci`.
    pub cj: &'a [u32],
    /// Contact normals (i → j's image).
    pub nx: &'a [f64],
    /// See `nx`.
    pub ny: &'a [f64],
    /// Surface gaps at the mid-step configuration.
    pub gap: &'a [f64],
    /// Normal impulses P > 0.
    pub impulse: &'a [f64],
    /// Pre-collision normal relative velocities u⁻.
    pub u_pre: &'a [f64],
    /// x image of j.
    pub image_x: &'a [i32],
    /// y image of j (across the sheared boundary).
    pub image_y: &'a [i32],
    /// Whether each contact's pair was active at the previous step (false if unknown).
    pub was_active_prev: &'a [bool],
    /// Whether the previous step was read (so that `was_active_prev` is meaningful).
    pub has_prev: bool,
}

fn f64_slice<'a>(df: &'a DataFrame, name: &str) -> &'a [f64] {
    df.column(name)
        .ok()
        .and_then(|c| c.f64().ok())
        .and_then(|c| c.cont_slice().ok())
        .unwrap_or(&[])
}

fn u32_slice<'a>(df: &'a DataFrame, name: &str) -> &'a [u32] {
    df.column(name)
        .ok()
        .and_then(|c| c.u32().ok())
        .and_then(|c| c.cont_slice().ok())
        .unwrap_or(&[])
}

fn i32_slice<'a>(df: &'a DataFrame, name: &str) -> &'a [i32] {
    df.column(name)
        .ok()
        .and_then(|c| c.i32().ok())
        .and_then(|c| c.cont_slice().ok())
        .unwrap_or(&[])
}

impl Batch {
    /// Number of steps.
    pub fn len(&self) -> usize {
        self.meta.len()
    }

    /// Whether the batch holds no step.
    pub fn is_empty(&self) -> bool {
        self.meta.is_empty()
    }

    /// Step indices of the batch, in order.
    pub fn step_indices(&self) -> impl Iterator<Item = u64> + '_ {
        self.meta.iter().map(|m| m.step)
    }

    /// The k-th step of the batch.
    pub fn step(&self, k: usize) -> StepData<'_> {
        let m = self.meta[k];
        let (g0, g1) = (self.grain_off[k], self.grain_off[k + 1]);
        let (c0, c1) = (self.contact_off[k], self.contact_off[k + 1]);
        let g = |name| &f64_slice(&self.grains, name)[g0..g1];
        let c = |name| &f64_slice(&self.contacts, name)[c0..c1];
        StepData {
            step: m.step,
            time: m.time,
            strain: m.strain,
            delta: m.delta,
            diag: m.diag,
            x: g("x"),
            y: g("y"),
            vx: g("vx"),
            vy: g("vy"),
            ci: &u32_slice(&self.contacts, "i")[c0..c1],
            cj: &u32_slice(&self.contacts, "j")[c0..c1],
            nx: c("nx"),
            ny: c("ny"),
            gap: c("gap"),
            impulse: c("impulse"),
            u_pre: c("normal_velocity_pre"),
            image_x: &i32_slice(&self.contacts, "image_x")[c0..c1],
            image_y: &i32_slice(&self.contacts, "image_y")[c0..c1],
            was_active_prev: &self.was_prev[c0..c1],
            has_prev: self.has_prev[k],
        }
    }
}

/// Builds [`Batch`]es from decoded steps, remembering the last step's contact pairs so that
/// `was_active_prev` is right across chunk boundaries.
#[derive(Default)]
pub struct FrameBuilder {
    prev: Option<(u64, Vec<u64>)>,
}

fn pair_key(i: u32, j: u32) -> u64 {
    (u64::from(i) << 32) | u64::from(j)
}

fn col<T>(name: &str, v: Vec<T::Native>) -> Column
where
    T: PolarsNumericType,
    ChunkedArray<T>: IntoSeries,
{
    ChunkedArray::<T>::from_vec(name.into(), v)
        .into_series()
        .into_column()
}

impl FrameBuilder {
    /// Converts the steps of one chunk (in step order) into frames, checking every step
    /// against the header.
    pub fn build(&mut self, steps: Vec<proto::Step>, ctx: &RunContext) -> Result<Batch> {
        let n = ctx.n;
        let bad = |step: u64, what: String| AnalysisError::BadStep {
            path: ctx.path.clone(),
            step,
            what,
        };
        let ns = steps.len();
        let nc_total: usize = steps
            .iter()
            .map(|s| s.contacts.as_ref().map_or(0, |c| c.i.len()))
            .sum();
        let ng_total = ns * n;
        let mut g_step = Vec::with_capacity(ng_total);
        let mut g_time = Vec::with_capacity(ng_total);
        let mut g_strain = Vec::with_capacity(ng_total);
        let mut g_id = Vec::with_capacity(ng_total);
        let mut g_d = Vec::with_capacity(ng_total);
        let mut g_m = Vec::with_capacity(ng_total);
        let (mut x, mut y, mut vx, mut vy) = (
            Vec::with_capacity(ng_total),
            Vec::with_capacity(ng_total),
            Vec::with_capacity(ng_total),
            Vec::with_capacity(ng_total),
        );
        let mut c_step = Vec::with_capacity(nc_total);
        let (mut ci, mut cj) = (Vec::with_capacity(nc_total), Vec::with_capacity(nc_total));
        let (mut nx, mut ny, mut gap, mut imp, mut upre) = (
            Vec::with_capacity(nc_total),
            Vec::with_capacity(nc_total),
            Vec::with_capacity(nc_total),
            Vec::with_capacity(nc_total),
            Vec::with_capacity(nc_total),
        );
        let (mut imx, mut imy) = (Vec::with_capacity(nc_total), Vec::with_capacity(nc_total));
        let mut was_prev = Vec::with_capacity(nc_total);
        let mut was_prev_opt: Vec<Option<bool>> = Vec::with_capacity(nc_total);
        let mut has_prev = Vec::with_capacity(ns);
        let mut meta = Vec::with_capacity(ns);
        let mut grain_off = vec![0usize];
        let mut contact_off = vec![0usize];
        let grain_ids: Vec<u32> = (0..n as u32).collect();
        for s in steps {
            let g = s.grains.unwrap_or_default();
            if [g.x.len(), g.y.len(), g.vx.len(), g.vy.len()]
                .iter()
                .any(|&l| l != n)
            {
                return Err(bad(
                    s.step,
                    format!(
                        "grain columns have lengths x {}, y {}, vx {}, vy {}; the header says {n} grains",
                        g.x.len(),
                        g.y.len(),
                        g.vx.len(),
                        g.vy.len()
                    ),
                ));
            }
            let c = s.contacts.unwrap_or_default();
            let k = c.i.len();
            if [
                c.j.len(),
                c.nx.len(),
                c.ny.len(),
                c.gap.len(),
                c.impulse.len(),
                c.normal_velocity_pre.len(),
                c.image_x.len(),
                c.image_y.len(),
            ]
            .iter()
            .any(|&l| l != k)
            {
                return Err(bad(s.step, "contact columns differ in length".into()));
            }
            if let Some(p) =
                c.i.iter()
                    .zip(&c.j)
                    .position(|(&i, &j)| i >= j || j as usize >= n)
            {
                return Err(bad(
                    s.step,
                    format!(
                        "contact {p} has grains ({}, {}): expected i < j < {n}",
                        c.i[p], c.j[p]
                    ),
                ));
            }
            let prev = self
                .prev
                .take()
                .filter(|(ps, _)| s.step > 0 && *ps == s.step - 1);
            has_prev.push(prev.is_some());
            let mut keys: Vec<u64> =
                c.i.iter()
                    .zip(&c.j)
                    .map(|(&i, &j)| pair_key(i, j))
                    .collect();
            for &key in &keys {
                match &prev {
                    Some((_, pk)) => {
                        let w = pk.binary_search(&key).is_ok();
                        was_prev.push(w);
                        was_prev_opt.push(Some(w));
                    }
                    None => {
                        was_prev.push(false);
                        was_prev_opt.push(None);
                    }
                }
            }
            keys.sort_unstable();
            self.prev = Some((s.step, keys));

            g_step.extend(std::iter::repeat_n(s.step, n));
            g_time.extend(std::iter::repeat_n(s.time, n));
            g_strain.extend(std::iter::repeat_n(s.strain, n));
            g_id.extend_from_slice(&grain_ids);
            g_d.extend_from_slice(&ctx.diameter);
            g_m.extend_from_slice(&ctx.mass);
            x.extend_from_slice(&g.x);
            y.extend_from_slice(&g.y);
            vx.extend_from_slice(&g.vx);
            vy.extend_from_slice(&g.vy);
            c_step.extend(std::iter::repeat_n(s.step, k));
            ci.extend_from_slice(&c.i);
            cj.extend_from_slice(&c.j);
            nx.extend_from_slice(&c.nx);
            ny.extend_from_slice(&c.ny);
            gap.extend_from_slice(&c.gap);
            imp.extend_from_slice(&c.impulse);
            upre.extend_from_slice(&c.normal_velocity_pre);
            imx.extend_from_slice(&c.image_x);
            imy.extend_from_slice(&c.image_y);
            grain_off.push(x.len());
            contact_off.push(ci.len());
            meta.push(StepMeta {
                step: s.step,
                time: s.time,
                strain: s.strain,
                delta: s.lees_edwards_offset,
                diag: s.diagnostics.unwrap_or_default(),
                solver: s.solver.unwrap_or_default(),
            });
        }
        let steps_df = steps_frame(&meta, &contact_off)
            .map_err(AnalysisError::polars("building the steps frame"))?;
        let grains = DataFrame::new(
            ng_total,
            vec![
                col::<UInt64Type>("step", g_step),
                col::<Float64Type>("time", g_time),
                col::<Float64Type>("strain", g_strain),
                col::<UInt32Type>("grain", g_id),
                col::<Float64Type>("diameter", g_d),
                col::<Float64Type>("mass", g_m),
                col::<Float64Type>("x", x),
                col::<Float64Type>("y", y),
                col::<Float64Type>("vx", vx),
                col::<Float64Type>("vy", vy),
            ],
        )
        .map_err(AnalysisError::polars("building the grains frame"))?;
        let contacts = DataFrame::new(
            nc_total,
            vec![
                col::<UInt64Type>("step", c_step),
                col::<UInt32Type>("i", ci),
                col::<UInt32Type>("j", cj),
                col::<Float64Type>("nx", nx),
                col::<Float64Type>("ny", ny),
                col::<Float64Type>("gap", gap),
                col::<Float64Type>("impulse", imp),
                col::<Float64Type>("normal_velocity_pre", upre),
                col::<Int32Type>("image_x", imx),
                col::<Int32Type>("image_y", imy),
                BooleanChunked::from_iter_options(
                    "was_active_prev".into(),
                    was_prev_opt.into_iter(),
                )
                .into_series()
                .into_column(),
            ],
        )
        .map_err(AnalysisError::polars("building the contacts frame"))?;
        Ok(Batch {
            steps: steps_df,
            grains,
            contacts,
            grain_off,
            contact_off,
            was_prev,
            has_prev,
            meta,
        })
    }
}

fn steps_frame(meta: &[StepMeta], contact_off: &[usize]) -> PolarsResult<DataFrame> {
    let f = |name: &str, get: &dyn Fn(&StepMeta) -> f64| {
        col::<Float64Type>(name, meta.iter().map(get).collect())
    };
    DataFrame::new(
        meta.len(),
        vec![
            col::<UInt64Type>("step", meta.iter().map(|m| m.step).collect()),
            f("time", &|m| m.time),
            f("strain", &|m| m.strain),
            f("lees_edwards_offset", &|m| m.delta),
            col::<UInt32Type>(
                "contacts",
                contact_off
                    .windows(2)
                    .map(|w| u32::try_from(w[1] - w[0]).unwrap_or(u32::MAX))
                    .collect(),
            ),
            col::<UInt32Type>(
                "solver_sweeps",
                meta.iter().map(|m| m.solver.sweeps).collect(),
            ),
            f("solver_residual", &|m| m.solver.residual),
            BooleanChunked::from_iter_values(
                "solver_converged".into(),
                meta.iter().map(|m| m.solver.converged),
            )
            .into_series()
            .into_column(),
            col::<UInt32Type>(
                "solver_candidates",
                meta.iter().map(|m| m.solver.candidates).collect(),
            ),
            f("max_overlap", &|m| m.solver.max_overlap),
            f("mean_overlap", &|m| m.solver.mean_overlap),
            f("online_static_xx", &|m| m.diag.static_xx),
            f("online_static_xy", &|m| m.diag.static_xy),
            f("online_static_yy", &|m| m.diag.static_yy),
            f("online_collisional_xx", &|m| m.diag.collisional_xx),
            f("online_collisional_xy", &|m| m.diag.collisional_xy),
            f("online_collisional_yy", &|m| m.diag.collisional_yy),
            f("online_kinetic_energy", &|m| m.diag.kinetic_energy),
        ],
    )
}

//! Where steps go: the engine does no I/O, it hands every step to a [`StepSink`] (in the style
//! of ripgrep's `Sink`). The MCAP recorder (`crate::record::McapSink`) is one sink; the
//! in-memory [`MemorySink`] serves tests.
//!
//! The borrowed [`StepView`] mirrors `grainflow_format::StepView` field for field (same names,
//! same units), so a recorder converts it without copying.

/// Solver statistics of one step (mirrors `grainflow.v1.SolverStats`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolverStats {
    /// Gauss–Seidel sweeps performed.
    pub sweeps: u32,
    /// Final value of the relative convergence norm.
    pub residual: f64,
    /// Whether the norm fell below the tolerance within the maximum sweeps.
    pub converged: bool,
    /// Contacts in the solver's system (g_m ≤ 0), active or not.
    pub candidates: u32,
    /// Largest overlap max(0, −gap) over active contacts at the end of the step, in σ.
    pub max_overlap: f64,
    /// Mean overlap over active contacts at the end of the step, in σ.
    pub mean_overlap: f64,
}

/// Online observables (mirrors `grainflow.v1.Diagnostics`), positive in compression.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Static stress Σ^s_xx (paper Eq. 3).
    pub static_xx: f64,
    /// Static stress Σ^s_xy.
    pub static_xy: f64,
    /// Static stress Σ^s_yy.
    pub static_yy: f64,
    /// Collisional stress Σ^bc_xx (paper Eq. 4).
    pub collisional_xx: f64,
    /// Collisional stress Σ^bc_xy.
    pub collisional_xy: f64,
    /// Collisional stress Σ^bc_yy.
    pub collisional_yy: f64,
    /// Fluctuating kinetic energy ½ Σ m |v − γ̇ (y − L_y/2) x̂|².
    pub kinetic_energy: f64,
}

/// Per-grain columns.
#[derive(Clone, Copy, Debug)]
pub struct GrainsView<'a> {
    /// Positions x ∈ [0, L_x).
    pub x: &'a [f64],
    /// Positions y ∈ [0, L_y).
    pub y: &'a [f64],
    /// Laboratory velocity along x (affine part included).
    pub vx: &'a [f64],
    /// Velocity along y.
    pub vy: &'a [f64],
}

/// Per-active-contact columns, sorted by (i, j).
#[derive(Clone, Copy, Debug)]
pub struct ContactsView<'a> {
    /// First grain (i < j).
    pub i: &'a [u32],
    /// Second grain.
    pub j: &'a [u32],
    /// Normal from i to j's image, x component.
    pub nx: &'a [f64],
    /// Normal, y component.
    pub ny: &'a [f64],
    /// Gap at the mid-step configuration (negative = overlap).
    pub gap: &'a [f64],
    /// Normal impulse P > 0 over the step.
    pub impulse: &'a [f64],
    /// Pre-collision normal relative velocity u⁻ (negative when approaching).
    pub normal_velocity_pre: &'a [f64],
    /// x image of j.
    pub image_x: &'a [i32],
    /// y image of j.
    pub image_y: &'a [i32],
}

/// One step, borrowed from the engine.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// Step index n (0 = initial state).
    pub step: u64,
    /// Time n·Δt.
    pub time: f64,
    /// Strain γ̇ t.
    pub strain: f64,
    /// Lees–Edwards offset δ at the end of the step.
    pub lees_edwards_offset: f64,
    /// Grains at the end of the step.
    pub grains: GrainsView<'a>,
    /// Active contacts of the step.
    pub contacts: ContactsView<'a>,
    /// Solver statistics.
    pub solver: SolverStats,
    /// Online diagnostics.
    pub diagnostics: Diagnostics,
}

/// Receives every step of a run.
pub trait StepSink {
    /// Error a sink can fail with (stops the run).
    type Error;
    /// Called once per step, in order, starting with the initial state (step 0) for a fresh run.
    fn step(&mut self, step: &StepView<'_>) -> Result<(), Self::Error>;
}

/// A sink that discards everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct NullSink;

impl StepSink for NullSink {
    type Error = std::convert::Infallible;
    fn step(&mut self, _: &StepView<'_>) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// An owned copy of one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OwnedStep {
    /// Step index.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Strain.
    pub strain: f64,
    /// Lees–Edwards offset.
    pub lees_edwards_offset: f64,
    /// x positions.
    pub x: Vec<f64>,
    /// y positions.
    pub y: Vec<f64>,
    /// x velocities.
    pub vx: Vec<f64>,
    /// y velocities.
    pub vy: Vec<f64>,
    /// Contact i.
    pub ci: Vec<u32>,
    /// Contact j.
    pub cj: Vec<u32>,
    /// Contact normal x.
    pub nx: Vec<f64>,
    /// Contact normal y.
    pub ny: Vec<f64>,
    /// Contact gap.
    pub gap: Vec<f64>,
    /// Contact impulse.
    pub impulse: Vec<f64>,
    /// Contact u⁻.
    pub normal_velocity_pre: Vec<f64>,
    /// Contact image x.
    pub image_x: Vec<i32>,
    /// Contact image y.
    pub image_y: Vec<i32>,
    /// Solver stats.
    pub solver: SolverStats,
    /// Diagnostics.
    pub diagnostics: Diagnostics,
}

impl OwnedStep {
    /// Copies a view.
    pub fn from_view(s: &StepView<'_>) -> OwnedStep {
        OwnedStep {
            step: s.step,
            time: s.time,
            strain: s.strain,
            lees_edwards_offset: s.lees_edwards_offset,
            x: s.grains.x.to_vec(),
            y: s.grains.y.to_vec(),
            vx: s.grains.vx.to_vec(),
            vy: s.grains.vy.to_vec(),
            ci: s.contacts.i.to_vec(),
            cj: s.contacts.j.to_vec(),
            nx: s.contacts.nx.to_vec(),
            ny: s.contacts.ny.to_vec(),
            gap: s.contacts.gap.to_vec(),
            impulse: s.contacts.impulse.to_vec(),
            normal_velocity_pre: s.contacts.normal_velocity_pre.to_vec(),
            image_x: s.contacts.image_x.to_vec(),
            image_y: s.contacts.image_y.to_vec(),
            solver: s.solver,
            diagnostics: s.diagnostics,
        }
    }

    /// Borrows this step as a view.
    pub fn view(&self) -> StepView<'_> {
        StepView {
            step: self.step,
            time: self.time,
            strain: self.strain,
            lees_edwards_offset: self.lees_edwards_offset,
            grains: GrainsView {
                x: &self.x,
                y: &self.y,
                vx: &self.vx,
                vy: &self.vy,
            },
            contacts: ContactsView {
                i: &self.ci,
                j: &self.cj,
                nx: &self.nx,
                ny: &self.ny,
                gap: &self.gap,
                impulse: &self.impulse,
                normal_velocity_pre: &self.normal_velocity_pre,
                image_x: &self.image_x,
                image_y: &self.image_y,
            },
            solver: self.solver,
            diagnostics: self.diagnostics,
        }
    }

    /// Bitwise equality of every number (f64 compared with `to_bits`, so NaN = NaN, 0 ≠ −0).
    pub fn bitwise_eq(&self, o: &OwnedStep) -> bool {
        fn f(a: &[f64], b: &[f64]) -> bool {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        }
        fn g(a: f64, b: f64) -> bool {
            a.to_bits() == b.to_bits()
        }
        let (s, t) = (&self.solver, &o.solver);
        let (d, e) = (&self.diagnostics, &o.diagnostics);
        self.step == o.step
            && g(self.time, o.time)
            && g(self.strain, o.strain)
            && g(self.lees_edwards_offset, o.lees_edwards_offset)
            && f(&self.x, &o.x)
            && f(&self.y, &o.y)
            && f(&self.vx, &o.vx)
            && f(&self.vy, &o.vy)
            && self.ci == o.ci
            && self.cj == o.cj
            && f(&self.nx, &o.nx)
            && f(&self.ny, &o.ny)
            && f(&self.gap, &o.gap)
            && f(&self.impulse, &o.impulse)
            && f(&self.normal_velocity_pre, &o.normal_velocity_pre)
            && self.image_x == o.image_x
            && self.image_y == o.image_y
            && s.sweeps == t.sweeps
            && g(s.residual, t.residual)
            && s.converged == t.converged
            && s.candidates == t.candidates
            && g(s.max_overlap, t.max_overlap)
            && g(s.mean_overlap, t.mean_overlap)
            && g(d.static_xx, e.static_xx)
            && g(d.static_xy, e.static_xy)
            && g(d.static_yy, e.static_yy)
            && g(d.collisional_xx, e.collisional_xx)
            && g(d.collisional_xy, e.collisional_xy)
            && g(d.collisional_yy, e.collisional_yy)
            && g(d.kinetic_energy, e.kinetic_energy)
    }
}

/// Keeps every step in memory (or only every `stride`-th, plus the per-step statistics).
#[derive(Clone, Debug)]
pub struct MemorySink {
    /// Keep the full step when `step % stride == 0`.
    pub stride: u64,
    /// The kept steps.
    pub steps: Vec<OwnedStep>,
    /// Solver statistics of every step.
    pub solver: Vec<SolverStats>,
    /// Diagnostics of every step.
    pub diagnostics: Vec<Diagnostics>,
}

impl Default for MemorySink {
    fn default() -> Self {
        MemorySink::new()
    }
}

impl MemorySink {
    /// Keeps every step.
    pub fn new() -> MemorySink {
        MemorySink::with_stride(1)
    }
    /// Keeps every `stride`-th step in full (stats of all steps).
    pub fn with_stride(stride: u64) -> MemorySink {
        MemorySink {
            stride: stride.max(1),
            steps: Vec::new(),
            solver: Vec::new(),
            diagnostics: Vec::new(),
        }
    }
}

impl StepSink for MemorySink {
    type Error = std::convert::Infallible;
    fn step(&mut self, s: &StepView<'_>) -> Result<(), Self::Error> {
        if s.step.is_multiple_of(self.stride) {
            self.steps.push(OwnedStep::from_view(s));
        }
        self.solver.push(s.solver);
        self.diagnostics.push(s.diagnostics);
        Ok(())
    }
}

/// Any `FnMut(&StepView)` is a sink.
pub struct FnSink<F>(pub F);

impl<F: FnMut(&StepView<'_>)> StepSink for FnSink<F> {
    type Error = std::convert::Infallible;
    fn step(&mut self, s: &StepView<'_>) -> Result<(), Self::Error> {
        (self.0)(s);
        Ok(())
    }
}

//! The arithmetic of one Moreau–Jean step (θ = ½) that a recording's derived columns follow:
//! the mid-step configuration, the contact geometry and the position update, written once.
//!
//! The simulator computes its steps with these functions and the reader of a compact
//! recording (schema 2, `docs/format.md`) re-derives the columns it left out with the same
//! ones, so both get the same bits by construction. Each formula is spelled out, in its order
//! of operations, in `schemas/grainflow/v1/step.proto` (`DerivedPositions`,
//! `Contacts.derived_geometry`), for readers in other languages.

use crate::lees_edwards::LeesEdwardsBox;

/// The mid-step time t_n + Δt/2 and the end time t_{n+1} of the step that leaves state n with
/// fixed steps: computed from the index, never accumulated.
#[inline]
pub fn fixed_step_times(n: u64, dt: f64) -> (f64, f64) {
    ((n as f64 + 0.5) * dt, (n + 1) as f64 * dt)
}

/// One coordinate of the mid-step configuration, q_m = q_n + (Δt/2) · v_n (`half` = Δt/2).
#[inline]
pub fn mid_step(q: f64, half: f64, v: f64) -> f64 {
    q + half * v
}

/// One coordinate at the end of the step, q_{n+1} = q_m + (Δt/2) · v_{n+1}, before wrapping.
#[inline]
pub fn end_of_step(q_mid: f64, half: f64, v_new: f64) -> f64 {
    q_mid + half * v_new
}

/// The geometry of a pair at the mid-step configuration, from its image vector r_j' − r_i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactGeometry {
    /// Unit normal n̂ from i to j's image, x component.
    pub nx: f64,
    /// y component.
    pub ny: f64,
    /// Surface gap |r_j' − r_i| − (D_i + D_j)/2, in σ (negative = overlap).
    pub gap: f64,
}

impl ContactGeometry {
    /// From the image vector (dx, dy) and the diameters of the pair; n̂ = (1, 0) for
    /// coincident centres.
    #[inline]
    pub fn of(dx: f64, dy: f64, diameter_i: f64, diameter_j: f64) -> Self {
        let r = (dx * dx + dy * dy).sqrt();
        let (nx, ny) = if r > 0.0 {
            (dx / r, dy / r)
        } else {
            (1.0, 0.0)
        };
        ContactGeometry {
            nx,
            ny,
            gap: r - 0.5 * (diameter_i + diameter_j),
        }
    }

    /// Normal relative velocity u = (v_j' − v_i) · n̂, where j's image moves with the extra
    /// `image_vx` = image_y · γ̇ L_y along x.
    #[inline]
    pub fn normal_velocity(&self, vi: (f64, f64), vj: (f64, f64), image_vx: f64) -> f64 {
        (vj.0 + image_vx - vi.0) * self.nx + (vj.1 - vi.1) * self.ny
    }
}

/// The state a derived step starts from: step n's index, time, positions and velocities.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PreviousState {
    /// Step index n.
    pub step: u64,
    /// Time t_n.
    pub time: f64,
    /// Positions (wrapped).
    pub x: Vec<f64>,
    /// Positions (wrapped).
    pub y: Vec<f64>,
    /// Laboratory velocities.
    pub vx: Vec<f64>,
    /// Laboratory velocities.
    pub vy: Vec<f64>,
}

impl PreviousState {
    /// Overwrites the state with step `step` at `time`.
    pub fn set(&mut self, step: u64, time: f64, x: &[f64], y: &[f64], vx: &[f64], vy: &[f64]) {
        self.step = step;
        self.time = time;
        for (dst, src) in [
            (&mut self.x, x),
            (&mut self.y, y),
            (&mut self.vx, vx),
            (&mut self.vy, vy),
        ] {
            dst.clear();
            dst.extend_from_slice(src);
        }
    }
}

/// What the step n → n+1 derives from: the scene's constants and the step's Δt.
#[derive(Clone, Debug)]
pub struct StepKinematics<'a> {
    /// The box.
    pub bx: LeesEdwardsBox,
    /// Grain diameters.
    pub diameter: &'a [f64],
    /// The header's Δt (fixed steps) or `None` with adaptive steps (Δt from `Step.dt`).
    pub fixed_dt: Option<f64>,
}

impl StepKinematics<'_> {
    /// Δt/2 and the mid-step offset δ_m of the step from `prev` with `step_dt` (`Step.dt`,
    /// used with adaptive steps only).
    pub fn half_and_mid_offset(&self, prev: &PreviousState, step_dt: f64) -> (f64, f64) {
        match self.fixed_dt {
            Some(dt) => {
                let (t_mid, _) = fixed_step_times(prev.step, dt);
                (0.5 * dt, self.bx.offset(t_mid))
            }
            None => {
                let half = 0.5 * step_dt;
                (half, self.bx.offset(prev.time + half))
            }
        }
    }

    /// Positions at the end of the step from `prev` and the new (stored) velocities, wrapped
    /// at the step's end offset `delta_end`. For a grain that crossed the sheared boundary the
    /// result is not the simulator's (its stored v_x already carries the wrap's −γ̇ L_y): the
    /// writer stores such positions (`proto::DerivedPositions`).
    pub fn positions(
        &self,
        prev: &PreviousState,
        half: f64,
        delta_end: f64,
        (vx, vy): (&[f64], &[f64]),
        (x, y): (&mut Vec<f64>, &mut Vec<f64>),
    ) {
        x.clear();
        y.clear();
        x.reserve(prev.x.len());
        y.reserve(prev.x.len());
        for k in 0..prev.x.len() {
            let mut xk = end_of_step(mid_step(prev.x[k], half, prev.vx[k]), half, vx[k]);
            let mut yk = end_of_step(mid_step(prev.y[k], half, prev.vy[k]), half, vy[k]);
            self.bx.wrap(&mut xk, &mut yk, delta_end);
            x.push(xk);
            y.push(yk);
        }
    }

    /// The geometry and pre-collision normal velocity of contact (i, j) at the given images,
    /// at the mid-step configuration of the step from `prev`.
    #[inline]
    pub fn contact(
        &self,
        prev: &PreviousState,
        half: f64,
        delta_mid: f64,
        (i, j): (usize, usize),
        (image_x, image_y): (i32, i32),
    ) -> (ContactGeometry, f64) {
        let (xi, yi) = (
            mid_step(prev.x[i], half, prev.vx[i]),
            mid_step(prev.y[i], half, prev.vy[i]),
        );
        let (xj, yj) = (
            mid_step(prev.x[j], half, prev.vx[j]),
            mid_step(prev.y[j], half, prev.vy[j]),
        );
        let (dx, dy) = self
            .bx
            .image_vector(xj - xi, yj - yi, delta_mid, image_x, image_y);
        let g = ContactGeometry::of(dx, dy, self.diameter[i], self.diameter[j]);
        let u = g.normal_velocity(
            (prev.vx[i], prev.vy[i]),
            (prev.vx[j], prev.vy[j]),
            f64::from(image_y) * self.bx.image_velocity(),
        );
        (g, u)
    }
}

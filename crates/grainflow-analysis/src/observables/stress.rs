//! Stress tensors: static Σ^s (paper Eq. 3), collisional Σ^bc (Eq. 4) and kinetic Σ^k, with
//! pressure p = (xx + yy)/2 and shear stress s = xy (positive in compression; s < 0 in a flow
//! sheared with γ̇ > 0).
//!
//! Σ^bc is the momentum flux "if all forces resulted from binary collisions": each collision
//! contributes the binary impulse (1+e) μ (−u⁻) once, at the first step of its episode
//! ([`crate::episodes`]), so its time mean converges as Δt → 0. The literal per-step sum over
//! every active contact (`p_bc_steps`, `s_bc_steps`) is what the simulator computes online; it
//! is Δt-dependent in dense flow (pairs that separate by a hair and come back add impulses of
//! the discretisation) and kept for comparison. Σ^s and the literal Σ^bc use the simulator's
//! formula and summation order, so they reproduce its online diagnostics bit for bit;
//! `stress_check` is the largest relative difference per step.

use crate::error::Result;
use crate::frames::{Batch, StepData};
use crate::observable::{BatchValues, Inputs, Observable, Series, SeriesSpec};
use crate::options::RunContext;

/// Σ^s, Σ^bc and Σ^k of one step (each as xx, xy, yy, divided by the area).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stresses {
    /// Static stress (xx, xy, yy).
    pub s: [f64; 3],
    /// Collisional stress over every active contact (xx, xy, yy), the simulator's sum.
    pub bc: [f64; 3],
    /// Collisional stress over the contacts that start a collision episode (xx, xy, yy).
    pub bc_episodes: [f64; 3],
    /// Kinetic stress (xx, xy, yy).
    pub k: [f64; 3],
    /// Fluctuating kinetic energy ½ Σ m |δv|².
    pub kinetic_energy: f64,
}

/// Computes the stresses of one step.
///
/// Static: Σ^s A = Σ_c ½ (D_i + D_j) (P/Δt) n̂ ⊗ n̂. Collisional: Σ^bc A = Σ_c (1+e)/(2Δt)
/// μ_ij (D_i + D_j) (−u⁻) n̂ ⊗ n̂ with μ_ij = 1/(1/m_i + 1/m_j), over every active contact as in
/// the simulator (`bc`) and over the contacts that start an episode (`bc_episodes`). Kinetic:
/// Σ^k A = Σ_i m_i δv_i ⊗ δv_i with δv = v − γ̇ (y − L_y/2) x̂.
#[allow(clippy::needless_range_loop)] // the simulator's loop, for the same summation order
pub fn stresses(sd: &StepData<'_>, ctx: &RunContext) -> Stresses {
    let (d, m, dt, e) = (&ctx.diameter, &ctx.mass, sd.dt, ctx.restitution);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    let (mut exx, mut exy, mut eyy) = (0.0, 0.0, 0.0);
    for k in 0..sd.i.len() {
        let (i, j) = (sd.i[k] as usize, sd.j[k] as usize);
        let (nx, ny) = (sd.nx[k], sd.ny[k]);
        let p = sd.impulse[k];
        let dsum = d[i] + d[j];
        let fs = 0.5 * dsum * p / dt;
        sxx += fs * nx * nx;
        sxy += fs * nx * ny;
        syy += fs * ny * ny;
        let mu = 1.0 / (1.0 / m[i] + 1.0 / m[j]);
        let fc = (1.0 + e) / (2.0 * dt) * mu * dsum * (-sd.normal_velocity_pre[k]);
        cxx += fc * nx * nx;
        cxy += fc * nx * ny;
        cyy += fc * ny * ny;
        if sd.episode_start[k] {
            exx += fc * nx * nx;
            exy += fc * nx * ny;
            eyy += fc * ny * ny;
        }
    }
    let (g, h) = (ctx.bx.shear_rate, 0.5 * ctx.bx.ly);
    let (mut kxx, mut kxy, mut kyy, mut ke) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..sd.x.len() {
        let ux = sd.vx[k] - g * (sd.y[k] - h);
        let uy = sd.vy[k];
        kxx += m[k] * ux * ux;
        kxy += m[k] * ux * uy;
        kyy += m[k] * uy * uy;
        ke += m[k] * (ux * ux + uy * uy);
    }
    let a = ctx.area;
    Stresses {
        s: [sxx / a, sxy / a, syy / a],
        bc: [cxx / a, cxy / a, cyy / a],
        bc_episodes: [exx / a, exy / a, eyy / a],
        k: [kxx / a, kxy / a, kyy / a],
        kinetic_energy: 0.5 * ke,
    }
}

fn rel_diff(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale
    }
}

/// The stress observable.
#[derive(Debug, Default)]
pub struct Stress;

const STRESS_UNIT: &str = "m/t²";

crate::declare_series! {
    SIGMA_S_XX = SeriesSpec::new("sigma_s_xx", STRESS_UNIT, "static stress Σ^s_xx (Eq. 3)")
        .series_only();
    SIGMA_S_YY = SeriesSpec::new("sigma_s_yy", STRESS_UNIT, "static stress Σ^s_yy (Eq. 3)")
        .series_only();
    P_S = SeriesSpec::new(
        "p_s",
        STRESS_UNIT,
        "static pressure (Σ^s_xx + Σ^s_yy)/2 (Eq. 3)",
    );
    S_S = SeriesSpec::new("s_s", STRESS_UNIT, "static shear stress Σ^s_xy (Eq. 3)");
    SIGMA_BC_XX = SeriesSpec::new(
        "sigma_bc_xx",
        STRESS_UNIT,
        "collisional stress Σ^bc_xx over episode starts (Eq. 4)",
    )
    .series_only();
    SIGMA_BC_YY = SeriesSpec::new(
        "sigma_bc_yy",
        STRESS_UNIT,
        "collisional stress Σ^bc_yy over episode starts (Eq. 4)",
    )
    .series_only();
    P_BC = SeriesSpec::new(
        "p_bc",
        STRESS_UNIT,
        "collisional pressure (Σ^bc_xx + Σ^bc_yy)/2, one binary impulse per collision episode (Eq. 4)",
    );
    S_BC = SeriesSpec::new(
        "s_bc",
        STRESS_UNIT,
        "collisional shear stress Σ^bc_xy, one binary impulse per collision episode (Eq. 4)",
    );
    P_BC_STEPS = SeriesSpec::new(
        "p_bc_steps",
        STRESS_UNIT,
        "collisional pressure summed over every active contact of each step (the simulator's; Δt-dependent)",
    );
    S_BC_STEPS = SeriesSpec::new(
        "s_bc_steps",
        STRESS_UNIT,
        "collisional shear stress summed over every active contact of each step (Δt-dependent)",
    );
    P_K = SeriesSpec::new("p_k", STRESS_UNIT, "kinetic pressure Σ_i m δv²/(2A)");
    S_K = SeriesSpec::new(
        "s_k",
        STRESS_UNIT,
        "kinetic shear stress Σ_i m δv_x δv_y / A",
    );
    KINETIC_ENERGY = SeriesSpec::new(
        "kinetic_energy",
        "m σ²/t²",
        "fluctuating kinetic energy ½ Σ m |δv|²",
    )
    .series_only();
    STRESS_CHECK = SeriesSpec::new(
        "stress_check",
        "1",
        "largest relative difference of Σ^s, Σ^bc and the kinetic energy to the simulator's online diagnostics",
    );
}

impl Observable for Stress {
    fn name(&self) -> &'static str {
        "stress"
    }
    /// Reads episode starts (Σ^bc of Eq. 4 once per collision).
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
        let mut out = BatchValues::new(SERIES, batch.len());
        for k in 0..batch.len() {
            let sd = batch.step(k);
            let st = stresses(&sd, ctx);
            let d = sd.diagnostics;
            let check = [
                rel_diff(st.s[0], d.static_xx),
                rel_diff(st.s[1], d.static_xy),
                rel_diff(st.s[2], d.static_yy),
                rel_diff(st.bc[0], d.collisional_xx),
                rel_diff(st.bc[1], d.collisional_xy),
                rel_diff(st.bc[2], d.collisional_yy),
                rel_diff(st.kinetic_energy, d.kinetic_energy),
            ]
            .into_iter()
            .fold(0.0, f64::max);
            // Episode starts are unknown on the first analysed step.
            let ep = |v: f64| if sd.episode_known { v } else { f64::NAN };
            let b = st.bc_episodes;
            out.push(SIGMA_S_XX, st.s[0]);
            out.push(SIGMA_S_YY, st.s[2]);
            out.push(P_S, 0.5 * (st.s[0] + st.s[2]));
            out.push(S_S, st.s[1]);
            out.push(SIGMA_BC_XX, ep(b[0]));
            out.push(SIGMA_BC_YY, ep(b[2]));
            out.push(P_BC, ep(0.5 * (b[0] + b[2])));
            out.push(S_BC, ep(b[1]));
            out.push(P_BC_STEPS, 0.5 * (st.bc[0] + st.bc[2]));
            out.push(S_BC_STEPS, st.bc[1]);
            out.push(P_K, 0.5 * (st.k[0] + st.k[2]));
            out.push(S_K, st.k[1]);
            out.push(KINETIC_ENERGY, st.kinetic_energy);
            out.push(STRESS_CHECK, check);
        }
        Ok(out)
    }
}

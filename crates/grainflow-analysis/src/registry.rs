//! The one place where observables and derived quantities are registered. Adding an
//! observable = one module implementing [`Observable`] plus one line in [`observables`];
//! adding a formula over steady-state means = one entry in [`derived`].

use crate::observable::{Derived, Lookup, Observable, ratio};
use crate::observables::{collisions, forces, networks, stress, temperature, vcorr};
use crate::options::{AnalysisOptions, RunContext};

/// The observables run on every recording, in output-column order.
pub fn observables(_opts: &AnalysisOptions) -> Vec<Box<dyn Observable>> {
    vec![
        Box::new(stress::Stress),
        Box::new(temperature::Temperature),
        Box::new(collisions::Collisions),
        Box::new(vcorr::VelocityCorrelation),
        Box::new(forces::ForceCorrelation::default()),
        Box::new(networks::Networks::default()),
    ]
}

/// Eq. 6, ω = √(2π δv²) χ n σ, solved for χ with the collision frequency `omega`.
fn chi_of(omega: &str, v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    let dv2 = v("dv2")?;
    ratio(
        v(omega),
        Some((2.0 * std::f64::consts::PI * dv2).sqrt() * ctx.number_density * ctx.sigma),
    )
}

/// Eq. 5, p^kt = (1 + e) χ ν p*, with χ from the collision frequency `omega`.
fn p_kt_of(omega: &str, v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    let r = (1.0 + ctx.restitution) * chi_of(omega, v, ctx)? * ctx.packing_fraction * v("p_star")?;
    r.is_finite().then_some(r)
}

fn chi(v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    chi_of("omega", v, ctx)
}

fn p_kt(v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    p_kt_of("omega", v, ctx)
}

/// Formulas over steady-state means (errors by jackknife over blocks).
pub fn derived() -> Vec<Derived> {
    vec![
        Derived {
            name: "p_s_over_p_bc",
            unit: "1",
            description: "p^s / p^bc (Fig. 3)",
            eval: |v, _| ratio(v("p_s"), v("p_bc")),
        },
        Derived {
            name: "s_s_over_s_bc",
            unit: "1",
            description: "s^s / s^bc (Fig. 3)",
            eval: |v, _| ratio(v("s_s"), v("s_bc")),
        },
        Derived {
            name: "chi",
            unit: "1",
            description: "pair correlation at contact from Eq. 6: χ = ω / (√(2π δv²) n σ), ω of collision episodes",
            eval: chi,
        },
        Derived {
            name: "chi_steps",
            unit: "1",
            description: "χ from the per-step count omega_steps (Δt-dependent in dense flow)",
            eval: |v, c| chi_of("omega_steps", v, c),
        },
        Derived {
            name: "p_kt",
            unit: "m/t²",
            description: "kinetic-theory collisional pressure p^kt = (1+e) χ ν p* (Eq. 5)",
            eval: p_kt,
        },
        Derived {
            name: "p_kt_steps",
            unit: "m/t²",
            description: "p^kt from chi_steps (Δt-dependent in dense flow)",
            eval: |v, c| p_kt_of("omega_steps", v, c),
        },
        Derived {
            name: "p_s_over_p_star",
            unit: "1",
            description: "p^s / p* (Fig. 4)",
            eval: |v, _| ratio(v("p_s"), v("p_star")),
        },
        Derived {
            name: "p_bc_over_p_star",
            unit: "1",
            description: "p^bc / p* (Fig. 4)",
            eval: |v, _| ratio(v("p_bc"), v("p_star")),
        },
        Derived {
            name: "p_kt_over_p_star",
            unit: "1",
            description: "p^kt / p* = (1+e) χ ν (Fig. 4)",
            eval: |v, c| ratio(p_kt(v, c), v("p_star")),
        },
        Derived {
            name: "p_kt_over_p_bc",
            unit: "1",
            description: "p^kt / p^bc: the molecular-chaos test (1 when it holds)",
            eval: |v, c| ratio(p_kt(v, c), v("p_bc")),
        },
        Derived {
            name: "vcorr",
            unit: "1",
            description: "pre-collisional velocity correlation ⟨δv₁δv₂⟩ / δv² (Fig. 4 insets)",
            eval: |v, _| ratio(v("dv1dv2"), v("dv2")),
        },
        Derived {
            name: "p_total",
            unit: "m/t²",
            description: "total pressure p^s + p^k",
            eval: |v, _| Some(v("p_s")? + v("p_k")?),
        },
    ]
}

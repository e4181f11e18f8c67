//! The one place where observables and derived quantities are registered. Adding an
//! observable = one module implementing [`Observable`] plus one line in [`observables`];
//! adding a formula over steady-state means = one entry in [`derived`].

use crate::observable::{Derived, Lookup, Observable, Series, ratio};
use crate::observables::{collisions, forces, networks, stress, temperature, vcorr};

/// The summary names of the derived quantities, for the code that reads them (figures).
pub mod names {
    /// p^s / p^bc.
    pub const P_S_OVER_P_BC: &str = "p_s_over_p_bc";
    /// s^s / s^bc.
    pub const S_S_OVER_S_BC: &str = "s_s_over_s_bc";
    /// χ of Eq. 6.
    pub const CHI: &str = "chi";
    /// χ from the per-step count.
    pub const CHI_STEPS: &str = "chi_steps";
    /// p^kt of Eq. 5.
    pub const P_KT: &str = "p_kt";
    /// p^kt from the per-step count.
    pub const P_KT_STEPS: &str = "p_kt_steps";
    /// p^s / p*.
    pub const P_S_OVER_P_STAR: &str = "p_s_over_p_star";
    /// p^bc / p*.
    pub const P_BC_OVER_P_STAR: &str = "p_bc_over_p_star";
    /// p^kt / p*.
    pub const P_KT_OVER_P_STAR: &str = "p_kt_over_p_star";
    /// p^kt / p^bc.
    pub const P_KT_OVER_P_BC: &str = "p_kt_over_p_bc";
    /// ⟨δv₁δv₂⟩ / δv².
    pub const VCORR: &str = "vcorr";
    /// The same about the layers' mean flow.
    pub const VCORR_THERMAL: &str = "vcorr_thermal";
    /// p^s + p^k.
    pub const P_TOTAL: &str = "p_total";
}

/// The steady-state mean of series `s` through a lookup.
fn mean(v: Lookup<'_>, s: Series) -> Option<f64> {
    v(s.spec.name)
}
use crate::options::{AnalysisOptions, RunContext};

/// The names of the observables, in output-column order (`analyze --observables`).
pub const OBSERVABLE_NAMES: [&str; 6] = [
    "stress",
    "temperature",
    "collisions",
    "vcorr",
    "forces",
    "networks",
];

/// The observables run on a recording, in output-column order: all of them, or those named in
/// `opts.observables` (names checked by [`AnalysisOptions::validate`]).
pub fn observables(opts: &AnalysisOptions) -> Vec<Box<dyn Observable>> {
    let all: Vec<Box<dyn Observable>> = vec![
        Box::new(stress::Stress),
        Box::new(temperature::Temperature),
        Box::new(collisions::Collisions),
        Box::new(vcorr::VelocityCorrelation),
        Box::new(forces::ForceCorrelation::default()),
        Box::new(networks::Networks::default()),
    ];
    all.into_iter()
        .filter(|o| opts.observables.is_empty() || opts.observables.iter().any(|n| n == o.name()))
        .collect()
}

/// Eq. 6, ω = √(2π δv²) χ n σ, solved for χ with the collision frequency `omega`.
fn chi_of(omega: Series, v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    let dv2 = mean(v, temperature::DV2)?;
    ratio(
        mean(v, omega),
        Some((2.0 * std::f64::consts::PI * dv2).sqrt() * ctx.number_density * ctx.sigma),
    )
}

/// Eq. 5, p^kt = (1 + e) χ ν p*, with χ from the collision frequency `omega`.
fn p_kt_of(omega: Series, v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    let r = (1.0 + ctx.restitution)
        * chi_of(omega, v, ctx)?
        * ctx.packing_fraction
        * mean(v, temperature::P_STAR)?;
    r.is_finite().then_some(r)
}

fn chi(v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    chi_of(collisions::OMEGA, v, ctx)
}

fn p_kt(v: Lookup<'_>, ctx: &RunContext) -> Option<f64> {
    p_kt_of(collisions::OMEGA, v, ctx)
}

/// Formulas over steady-state means (errors by jackknife over blocks).
pub fn derived() -> Vec<Derived> {
    vec![
        Derived {
            name: names::P_S_OVER_P_BC,
            unit: "1",
            description: "p^s / p^bc (Fig. 3)",
            eval: |v, _| ratio(mean(v, stress::P_S), mean(v, stress::P_BC)),
        },
        Derived {
            name: names::S_S_OVER_S_BC,
            unit: "1",
            description: "s^s / s^bc (Fig. 3)",
            eval: |v, _| ratio(mean(v, stress::S_S), mean(v, stress::S_BC)),
        },
        Derived {
            name: names::CHI,
            unit: "1",
            description: "pair correlation at contact from Eq. 6: χ = ω / (√(2π δv²) n σ), ω of collision episodes",
            eval: chi,
        },
        Derived {
            name: names::CHI_STEPS,
            unit: "1",
            description: "χ from the per-step count omega_steps (Δt-dependent in dense flow)",
            eval: |v, c| chi_of(collisions::OMEGA_STEPS, v, c),
        },
        Derived {
            name: names::P_KT,
            unit: "m/t²",
            description: "kinetic-theory collisional pressure p^kt = (1+e) χ ν p* (Eq. 5)",
            eval: p_kt,
        },
        Derived {
            name: names::P_KT_STEPS,
            unit: "m/t²",
            description: "p^kt from chi_steps (Δt-dependent in dense flow)",
            eval: |v, c| p_kt_of(collisions::OMEGA_STEPS, v, c),
        },
        Derived {
            name: names::P_S_OVER_P_STAR,
            unit: "1",
            description: "p^s / p* (Fig. 4)",
            eval: |v, _| ratio(mean(v, stress::P_S), mean(v, temperature::P_STAR)),
        },
        Derived {
            name: names::P_BC_OVER_P_STAR,
            unit: "1",
            description: "p^bc / p* (Fig. 4)",
            eval: |v, _| ratio(mean(v, stress::P_BC), mean(v, temperature::P_STAR)),
        },
        Derived {
            name: names::P_KT_OVER_P_STAR,
            unit: "1",
            description: "p^kt / p* = (1+e) χ ν (Fig. 4)",
            eval: |v, c| ratio(p_kt(v, c), mean(v, temperature::P_STAR)),
        },
        Derived {
            name: names::P_KT_OVER_P_BC,
            unit: "1",
            description: "p^kt / p^bc: the molecular-chaos test (1 when it holds)",
            eval: |v, c| ratio(p_kt(v, c), mean(v, stress::P_BC)),
        },
        Derived {
            name: names::VCORR,
            unit: "1",
            description: "pre-collisional velocity correlation ⟨δv₁δv₂⟩ / δv² (Fig. 4 insets)",
            eval: |v, _| ratio(mean(v, vcorr::DV1DV2), mean(v, temperature::DV2)),
        },
        Derived {
            name: names::VCORR_THERMAL,
            unit: "1",
            description: "vcorr about the layers' mean flow: dv1dv2_thermal / dv2_thermal (a \
                          box-sized secondary flow left out)",
            eval: |v, _| {
                ratio(
                    mean(v, vcorr::DV1DV2_THERMAL),
                    mean(v, temperature::DV2_THERMAL),
                )
            },
        },
        Derived {
            name: names::P_TOTAL,
            unit: "m/t²",
            description: "total pressure p^s + p^k",
            eval: |v, _| Some(mean(v, stress::P_S)? + mean(v, stress::P_K)?),
        },
    ]
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::collections::HashSet;

    use grainflow_format::StepRange;
    use grainflow_format::lees_edwards::LeesEdwardsBox;

    use super::*;

    /// Every name the analysis produces: series, scalars, derived quantities.
    fn produced() -> HashSet<&'static str> {
        let mut names: HashSet<&'static str> = HashSet::new();
        for o in observables(&AnalysisOptions::default()) {
            for s in o.series() {
                assert!(
                    names.insert(s.spec.name),
                    "series {} declared twice",
                    s.spec.name
                );
            }
        }
        names.extend(forces::SCALARS);
        for d in derived() {
            assert!(names.insert(d.name), "{} declared twice", d.name);
        }
        names
    }

    /// The names `--observables` accepts are the observables' own names, in order.
    #[test]
    fn observable_names_are_the_registered_ones() {
        let names: Vec<&str> = observables(&AnalysisOptions::default())
            .iter()
            .map(|o| o.name())
            .collect();
        assert_eq!(names, OBSERVABLE_NAMES);
        let only = AnalysisOptions {
            observables: vec!["temperature".into(), "stress".into()],
            ..AnalysisOptions::default()
        };
        let names: Vec<&str> = observables(&only).iter().map(|o| o.name()).collect();
        assert_eq!(names, ["stress", "temperature"]);
        let bad = AnalysisOptions {
            observables: vec!["stresss".into()],
            ..AnalysisOptions::default()
        };
        let msg = bad.validate().unwrap_err().to_string();
        assert!(
            msg.contains("\"stresss\"") && msg.contains("networks"),
            "{msg}"
        );
    }

    /// A handle's index is its column: the runner matches values to specs by it.
    #[test]
    fn every_series_handle_is_its_column() {
        for o in observables(&AnalysisOptions::default()) {
            for (k, s) in o.series().iter().enumerate() {
                assert_eq!(
                    s.index,
                    k,
                    "{}: series {} is not column {k}",
                    o.name(),
                    s.spec.name
                );
            }
        }
    }

    /// Every derived formula reads only names that some observable or formula produces (a
    /// rename used to compile and silently give nulls).
    #[test]
    fn derived_quantities_read_only_names_that_exist() {
        let produced = produced();
        let ctx = RunContext {
            path: "check.mcap".into(),
            n: 10,
            diameter: vec![1.0; 10],
            mass: vec![1.0; 10],
            bx: LeesEdwardsBox {
                lx: 10.0,
                ly: 10.0,
                shear_rate: 1.0,
            },
            area: 100.0,
            dt: 1e-3,
            restitution: 0.5,
            packing_fraction: 0.5,
            sigma: 1.0,
            mean_mass: 1.0,
            number_density: 0.1,
            range: StepRange::all(),
            warmup_steps: 0,
            jackknife_blocks: 4,
            opts: AnalysisOptions::default(),
        };
        for d in derived() {
            let asked = RefCell::new(Vec::new());
            // Every lookup succeeds, so that every branch of the formula is taken.
            let lookup = |name: &str| {
                asked.borrow_mut().push(name.to_owned());
                Some(1.0)
            };
            assert!(
                (d.eval)(&lookup, &ctx).is_some(),
                "{} evaluates to nothing",
                d.name
            );
            let asked = asked.into_inner();
            assert!(!asked.is_empty(), "{} reads nothing", d.name);
            for name in asked {
                assert!(
                    produced.contains(name.as_str()),
                    "{} reads {name}, which nothing produces",
                    d.name
                );
            }
        }
    }
}

//! Synthetic recordings with known answers, for tests and benchmarks: a header builder, the
//! simulator's online-diagnostics formula (an independent copy, for the exactness checks) and
//! a random "dense gas" generator.

use std::path::Path;

use grainflow_format::{RecordingWriter, WriterOptions, proto};

use crate::error::Result;

#[allow(clippy::too_many_arguments)]
/// A run header for `n` grains with the given diameters (masses π D²/4, areal density 1).
pub fn header(
    diameter: Vec<f64>,
    box_x: f64,
    box_y: f64,
    restitution: f64,
    shear_rate: f64,
    dt: f64,
    total_steps: u64,
    warmup_steps: u64,
) -> proto::RunHeader {
    let n = diameter.len();
    let mass: Vec<f64> = diameter
        .iter()
        .map(|d| std::f64::consts::PI * d * d / 4.0)
        .collect();
    let nu = mass.iter().sum::<f64>() / (box_x * box_y);
    proto::RunHeader {
        schema_major: grainflow_format::SCHEMA_MAJOR,
        schema_minor: grainflow_format::SCHEMA_MINOR_BASE,
        software: grainflow_format::software_version(),
        scene_toml: String::new(),
        scene: Some(proto::ResolvedScene {
            grain_count: n as u32,
            diameter,
            mass,
            box_x,
            box_y,
            packing_fraction: nu,
            restitution,
            shear_rate,
            dt,
            seed: 0,
            total_steps,
            warmup_steps,
            areal_density: 1.0,
            size_distribution: "synthetic".into(),
            initial_temperature: 0.0,
            solver: None,
            stepping: None,
            // Placed by this module, not by the simulator's packing; the field's zero keeps the
            // header a 1.0 one.
            initial_placement: proto::InitialPlacement::Uniform as i32,
        }),
        first_step: 0,
    }
}

/// The simulator's online diagnostics for a step (same formula and summation order as
/// `grainflow-sim`'s `World::step`): Σ^s, Σ^bc over the active contacts, fluctuating kinetic
/// energy. Written independently of [`crate::observables::stress`].
pub fn online_diagnostics(h: &proto::RunHeader, step: &proto::Step) -> proto::Diagnostics {
    let s = h.scene.as_ref().expect("scene");
    let inv_mass: Vec<f64> = s.mass.iter().map(|m| 1.0 / m).collect();
    let (dt, e) = (s.dt, s.restitution);
    let area = s.box_x * s.box_y;
    let c = step.contacts.clone().unwrap_or_default();
    let g = step.grains.clone().unwrap_or_default();
    let (mut sxx, mut sxy, mut syy, mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..c.i.len() {
        let p = c.impulse[k];
        if p <= 0.0 {
            continue;
        }
        let (i, j) = (c.i[k] as usize, c.j[k] as usize);
        let (nx, ny) = (c.nx[k], c.ny[k]);
        let dsum = s.diameter[i] + s.diameter[j];
        let fs = 0.5 * dsum * p / dt;
        sxx += fs * nx * nx;
        sxy += fs * nx * ny;
        syy += fs * ny * ny;
        let mu = 1.0 / (inv_mass[i] + inv_mass[j]);
        let fc = (1.0 + e) / (2.0 * dt) * mu * dsum * (-c.normal_velocity_pre[k]);
        cxx += fc * nx * nx;
        cxy += fc * nx * ny;
        cyy += fc * ny * ny;
    }
    let (gr, hy) = (s.shear_rate, 0.5 * s.box_y);
    let mut ke = 0.0;
    for k in 0..g.x.len() {
        let ux = g.vx[k] - gr * (g.y[k] - hy);
        ke += s.mass[k] * (ux * ux + g.vy[k] * g.vy[k]);
    }
    proto::Diagnostics {
        static_xx: sxx / area,
        static_xy: sxy / area,
        static_yy: syy / area,
        collisional_xx: cxx / area,
        collisional_xy: cxy / area,
        collisional_yy: cyy / area,
        kinetic_energy: 0.5 * ke,
    }
}

/// One contact of a synthetic step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// First grain (i < j).
    pub i: u32,
    /// Second grain.
    pub j: u32,
    /// Unit normal i → j's image.
    pub n: (f64, f64),
    /// Impulse P > 0.
    pub impulse: f64,
    /// Pre-collision normal relative velocity u⁻.
    pub normal_velocity_pre: f64,
    /// Images (x, y) of j.
    pub image: (i32, i32),
}

/// Assembles a step (time n Δt, strain γ̇ t, Lees–Edwards offset from the header) with the
/// online diagnostics filled in.
pub fn step(
    h: &proto::RunHeader,
    n: u64,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    contacts: &[Contact],
) -> proto::Step {
    let s = h.scene.as_ref().expect("scene");
    let t = n as f64 * s.dt;
    let delta = if s.shear_rate == 0.0 {
        0.0
    } else {
        (s.shear_rate * s.box_y * t).rem_euclid(s.box_x)
    };
    let c = proto::Contacts {
        i: contacts.iter().map(|c| c.i).collect(),
        j: contacts.iter().map(|c| c.j).collect(),
        nx: contacts.iter().map(|c| c.n.0).collect(),
        ny: contacts.iter().map(|c| c.n.1).collect(),
        gap: vec![0.0; contacts.len()],
        impulse: contacts.iter().map(|c| c.impulse).collect(),
        normal_velocity_pre: contacts.iter().map(|c| c.normal_velocity_pre).collect(),
        image_x: contacts.iter().map(|c| c.image.0).collect(),
        image_y: contacts.iter().map(|c| c.image.1).collect(),
        derived_geometry: false,
    };
    let mut st = proto::Step {
        step: n,
        time: t,
        strain: s.shear_rate * t,
        lees_edwards_offset: delta,
        grains: Some(proto::Grains {
            x,
            y,
            vx,
            vy,
            derived_positions: None,
        }),
        contacts: Some(c),
        solver: Some(proto::SolverStats {
            converged: true,
            ..Default::default()
        }),
        diagnostics: None,
        dt: 0.0,
    };
    st.diagnostics = Some(online_diagnostics(h, &st));
    st
}

/// Writes a recording from a header and its steps.
pub fn write(
    path: &Path,
    h: &proto::RunHeader,
    steps: impl IntoIterator<Item = proto::Step>,
    opts: WriterOptions,
) -> Result<()> {
    let mut w = RecordingWriter::create(path, h, opts)?;
    for s in steps {
        w.write_step_message(&s)?;
    }
    w.finish()?;
    Ok(())
}

/// A small deterministic PRNG (SplitMix64) for synthetic data.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// Seeded generator.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A random sheared "gas" for benchmarks: `n` monodisperse grains at packing fraction `nu`
/// in a square box, Maxwellian fluctuations of temperature 1 on top of the affine flow, and
/// about `contacts_per_grain · n / 2` random neighbouring contacts per step (half of them
/// persisting from the previous step).
pub fn random_gas_steps(
    h: &proto::RunHeader,
    steps: u64,
    contacts_per_grain: f64,
    seed: u64,
) -> impl Iterator<Item = proto::Step> + '_ {
    let s = h.scene.clone().expect("scene");
    let n = s.grain_count as usize;
    let mut rng = Rng::new(seed);
    let mut prev: Vec<Contact> = Vec::new();
    (0..steps).map(move |k| {
        let x: Vec<f64> = (0..n).map(|_| rng.uniform() * s.box_x).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.uniform() * s.box_y).collect();
        let vx: Vec<f64> = y
            .iter()
            .map(|&yy| s.shear_rate * (yy - 0.5 * s.box_y) + rng.normal() * 0.5f64.sqrt())
            .collect();
        let vy: Vec<f64> = (0..n).map(|_| rng.normal() * 0.5f64.sqrt()).collect();
        let target = (contacts_per_grain * n as f64 / 2.0) as usize;
        let mut cs: Vec<Contact> = prev.iter().take(target / 2).copied().collect();
        while cs.len() < target {
            let a = (rng.next_u64() % n as u64) as u32;
            let b = (rng.next_u64() % n as u64) as u32;
            if a == b {
                continue;
            }
            let th = rng.uniform() * std::f64::consts::TAU;
            cs.push(Contact {
                i: a.min(b),
                j: a.max(b),
                n: (th.cos(), th.sin()),
                impulse: rng.uniform() * 1e-3,
                normal_velocity_pre: -rng.uniform(),
                image: (0, 0),
            });
        }
        cs.sort_by_key(|c| (c.i, c.j));
        cs.dedup_by_key(|c| (c.i, c.j));
        prev.clone_from(&cs);
        step(h, k, x, y, vx, vy, &cs)
    })
}

/// Isolated binary collisions, for tests of the force correlation with a known answer: grains
/// 2k and 2k + 1 are a distance d apart, uniform in [`separation`, `separation` + `spread`),
/// along a random direction n̂ (grain 2k uniformly placed at least `separation` + `spread` from
/// the box edges, so no pair crosses a boundary), in contact with a random impulse along n̂; an
/// odd last grain has no contact. Action–reaction makes F_{2k+1} = −F_{2k}, so C(ℓ) = −1 in the
/// bins of those distances and zero on average elsewhere: ⟨ℓ⟩ is the mean of their centres
/// (with `spread` = 0, the one bin of `separation`). Velocities: the affine flow plus
/// Maxwellian fluctuations.
pub fn binary_pair_steps(
    h: &proto::RunHeader,
    steps: u64,
    separation: f64,
    spread: f64,
    seed: u64,
) -> impl Iterator<Item = proto::Step> + '_ {
    let s = h.scene.clone().expect("scene");
    let n = s.grain_count as usize;
    let mut rng = Rng::new(seed);
    let far = separation + spread;
    (0..steps).map(move |k| {
        let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
        let mut cs = Vec::with_capacity(n / 2);
        for p in 0..n / 2 {
            let (a, b) = (2 * p, 2 * p + 1);
            x[a] = far + rng.uniform() * (s.box_x - 2.0 * far);
            y[a] = far + rng.uniform() * (s.box_y - 2.0 * far);
            let th = rng.uniform() * std::f64::consts::TAU;
            let d = separation + spread * rng.uniform();
            x[b] = x[a] + d * th.cos();
            y[b] = y[a] + d * th.sin();
            cs.push(Contact {
                i: a as u32,
                j: b as u32,
                n: (th.cos(), th.sin()),
                impulse: (0.5 + rng.uniform()) * 1e-3,
                normal_velocity_pre: -rng.uniform(),
                image: (0, 0),
            });
        }
        if n % 2 == 1 {
            x[n - 1] = rng.uniform() * s.box_x;
            y[n - 1] = rng.uniform() * s.box_y;
        }
        let vx: Vec<f64> = y
            .iter()
            .map(|&yy| s.shear_rate * (yy - 0.5 * s.box_y) + rng.normal() * 0.5f64.sqrt())
            .collect();
        let vy: Vec<f64> = (0..n).map(|_| rng.normal() * 0.5f64.sqrt()).collect();
        step(h, k, x, y, vx, vy, &cs)
    })
}

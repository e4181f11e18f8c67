//! Shared test helpers: a seeded generator of random steps and headers.
#![allow(missing_docs)]
#![allow(dead_code)]

use grainflow_format::proto;

/// splitmix64: a tiny, dependency-free, seeded generator.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Any bit pattern, NaNs and infinities included, to test exactness.
    pub fn any_f64(&mut self) -> f64 {
        f64::from_bits(self.next_u64())
    }
    fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.any_f64()).collect()
    }
}

pub fn header(n: u32) -> proto::RunHeader {
    proto::RunHeader {
        schema_major: grainflow_format::SCHEMA_MAJOR,
        schema_minor: grainflow_format::SCHEMA_MINOR,
        software: grainflow_format::software_version(),
        scene_toml: "[grains]\ncount = 3\n".into(),
        scene: Some(proto::ResolvedScene {
            grain_count: n,
            diameter: vec![1.0; n as usize],
            mass: vec![std::f64::consts::FRAC_PI_4; n as usize],
            box_x: 10.0,
            box_y: 12.0,
            packing_fraction: 0.8,
            restitution: 0.5,
            shear_rate: 1.0,
            dt: 1e-3,
            seed: 7,
            total_steps: 100,
            warmup_steps: 10,
            areal_density: 1.0,
            size_distribution: "monodisperse".into(),
            initial_temperature: 0.0,
            solver: Some(proto::SolverSettings {
                tolerance: 1e-6,
                max_sweeps: 1000,
                relaxation: 1.0,
                norm: "quad".into(),
                activation: proto::Activation::Predictive as i32,
                relaxation_rule: proto::RelaxationRule::RelaxationAdaptive as i32,
            }),
            stepping: Some(proto::AdaptiveStepping {
                max_approach: 0.005,
                end_time: 0.1,
            }),
            initial_placement: proto::InitialPlacement::Stratified as i32,
        }),
        first_step: 0,
    }
}

/// A random step with `n` grains and `c` contacts; every float is an arbitrary bit pattern.
pub fn step(rng: &mut Rng, index: u64, n: usize, c: usize) -> proto::Step {
    proto::Step {
        step: index,
        time: rng.any_f64(),
        strain: rng.any_f64(),
        lees_edwards_offset: rng.unit() * 10.0,
        grains: Some(proto::Grains {
            x: rng.vec(n),
            y: rng.vec(n),
            vx: rng.vec(n),
            vy: rng.vec(n),
            derived_positions: None,
        }),
        contacts: Some(proto::Contacts {
            i: (0..c).map(|_| rng.next_u64() as u32).collect(),
            j: (0..c).map(|_| rng.next_u64() as u32).collect(),
            nx: rng.vec(c),
            ny: rng.vec(c),
            gap: rng.vec(c),
            impulse: rng.vec(c),
            normal_velocity_pre: rng.vec(c),
            image_x: (0..c).map(|_| (rng.next_u64() % 3) as i32 - 1).collect(),
            image_y: (0..c).map(|_| rng.next_u64() as i32).collect(),
            derived_geometry: false,
        }),
        solver: Some(proto::SolverStats {
            sweeps: rng.next_u64() as u32,
            residual: rng.unit(),
            converged: rng.next_u64().is_multiple_of(2),
            candidates: c as u32,
            max_overlap: rng.unit(),
            mean_overlap: rng.unit(),
        }),
        diagnostics: Some(proto::Diagnostics {
            static_xx: rng.unit(),
            static_xy: rng.unit(),
            static_yy: rng.unit(),
            collisional_xx: rng.unit(),
            collisional_xy: rng.unit(),
            collisional_yy: rng.unit(),
            kinetic_energy: rng.unit(),
        }),
        dt: rng.any_f64(),
    }
}

/// Bitwise equality of two steps (NaN payloads and signed zeros included).
pub fn assert_bitwise_eq(a: &proto::Step, b: &proto::Step) {
    assert!(
        grainflow_format::bitwise_eq(a, b),
        "step {} differs",
        a.step
    );
}

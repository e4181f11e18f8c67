//! Time series logged beside the picture, one value per recorded step.
//!
//! | name | meaning | units |
//! |---|---|---|
//! | `p_s` | static pressure ½ tr Σ^s (paper Eq. 3), as recorded by the simulator | stress |
//! | `p_bc` | collisional pressure ½ tr Σ^bc (Eq. 4), as recorded | stress |
//! | `p_k` | kinetic pressure Σ m \|δv\|² / (2A) | stress |
//! | `temperature` | granular temperature ⟨\|δv\|²⟩ per grain | velocity² |
//! | `sweeps` | Gauss–Seidel sweeps of the step | count |
//! | `max_overlap` | largest overlap at the end of the step | σ |

use grainflow_format::proto;

/// Names of the series, in logging order.
pub const NAMES: [&str; 6] = ["p_s", "p_bc", "p_k", "temperature", "sweeps", "max_overlap"];

/// Collected series: step index, strain, and one column per name.
#[derive(Debug, Default)]
pub struct Series {
    /// Step index of each row.
    pub step: Vec<i64>,
    /// Strain of each row.
    pub strain: Vec<f64>,
    /// Values, `values[k]` is the column of `NAMES[k]`.
    pub values: [Vec<f64>; 6],
}

impl Series {
    /// Appends the values of one step.
    pub fn push(&mut self, s: &proto::Step, scene: &proto::ResolvedScene) {
        let d = s.diagnostics.unwrap_or_default();
        let solver = s.solver.unwrap_or_default();
        let (p_k, temperature) = s.grains.as_ref().map_or((0.0, 0.0), |g| kinetic(g, scene));
        let row = [
            0.5 * (d.static_xx + d.static_yy),
            0.5 * (d.collisional_xx + d.collisional_yy),
            p_k,
            temperature,
            f64::from(solver.sweeps),
            solver.max_overlap,
        ];
        self.step.push(i64::try_from(s.step).unwrap_or(i64::MAX));
        self.strain.push(s.strain);
        for (col, v) in self.values.iter_mut().zip(row) {
            col.push(v);
        }
    }
}

/// Kinetic pressure Σ m |δv|² / (2A) and temperature ⟨|δv|²⟩ with δv = v − γ̇ (y − box_y/2) x̂.
fn kinetic(g: &proto::Grains, scene: &proto::ResolvedScene) -> (f64, f64) {
    let n = g.x.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let (mut mv2, mut v2) = (0.0, 0.0);
    for k in 0..n {
        let dvx = g.vx[k] - scene.shear_rate * (g.y[k] - 0.5 * scene.box_y);
        let sq = dvx * dvx + g.vy[k] * g.vy[k];
        mv2 += scene.mass.get(k).copied().unwrap_or(0.0) * sq;
        v2 += sq;
    }
    let area = scene.box_x * scene.box_y;
    (mv2 / (2.0 * area), v2 / n as f64)
}

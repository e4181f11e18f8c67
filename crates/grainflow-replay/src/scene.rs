//! Geometry of one logged frame: the grain disks, their periodic images near the cell's edges,
//! and the contact segments, all in scene units (σ).

use grainflow_analysis::frames::StepData;

/// The box, from the run header.
#[derive(Debug, Clone, Copy)]
pub struct Cell {
    /// Width along x (flow), σ.
    pub box_x: f64,
    /// Height along y (gradient), σ.
    pub box_y: f64,
}

/// Periodic images of the grains that fall within `margin` of the primary cell: the copy
/// of grain g shifted by (kx box_x + ky δ, ky box_y) for kx, ky ∈ {−1, 0, 1}, (kx, ky) ≠ 0.
/// The image above (ky = +1) is shifted by +δ, as in the simulator (docs/units.md).
/// Returns (positions, grain index of each image).
pub fn images(
    cell: Cell,
    offset: f64,
    x: &[f64],
    y: &[f64],
    margin: f64,
) -> (Vec<[f32; 2]>, Vec<u32>) {
    let mut pos = Vec::new();
    let mut who = Vec::new();
    let (lx, ly) = (cell.box_x, cell.box_y);
    for (g, (&gx, &gy)) in x.iter().zip(y).enumerate() {
        for ky in -1i32..=1 {
            for kx in -1i32..=1 {
                if kx == 0 && ky == 0 {
                    continue;
                }
                let ix = gx + f64::from(kx) * lx + f64::from(ky) * offset;
                let iy = gy + f64::from(ky) * ly;
                if ix > -margin && ix < lx + margin && iy > -margin && iy < ly + margin {
                    pos.push([ix as f32, iy as f32]);
                    who.push(g as u32);
                }
            }
        }
    }
    (pos, who)
}

/// Centre-to-centre segment of each active contact, from grain i along the solver's normal to
/// j's image: length (D_i + D_j)/2 + gap (the mid-step geometry the impulse acted on).
pub fn contact_segments(sd: &StepData<'_>, diameter: &[f64]) -> Vec<[[f32; 2]; 2]> {
    (0..sd.i.len())
        .map(|k| {
            let (i, j) = (sd.i[k] as usize, sd.j[k] as usize);
            let len = 0.5
                * (diameter.get(i).copied().unwrap_or(1.0)
                    + diameter.get(j).copied().unwrap_or(1.0))
                + sd.gap[k];
            let (xi, yi) = (
                sd.x.get(i).copied().unwrap_or(0.0),
                sd.y.get(i).copied().unwrap_or(0.0),
            );
            [
                [xi as f32, yi as f32],
                [(xi + len * sd.nx[k]) as f32, (yi + len * sd.ny[k]) as f32],
            ]
        })
        .collect()
}

/// Total contact force on each grain, |Σ ±P n̂| / Δt (j receives +P n̂, i receives −P n̂).
pub fn force_magnitudes(sd: &StepData<'_>, n: usize, dt: f64) -> Vec<f64> {
    let mut fx = vec![0.0; n];
    let mut fy = vec![0.0; n];
    for k in 0..sd.i.len() {
        let (i, j) = (sd.i[k] as usize, sd.j[k] as usize);
        if i >= n || j >= n {
            continue;
        }
        let (px, py) = (sd.impulse[k] * sd.nx[k] / dt, sd.impulse[k] * sd.ny[k] / dt);
        fx[j] += px;
        fy[j] += py;
        fx[i] -= px;
        fy[i] -= py;
    }
    fx.iter().zip(&fy).map(|(a, b)| a.hypot(*b)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn images_across_the_sheared_boundary_are_shifted_by_the_offset() {
        let cell = Cell {
            box_x: 10.0,
            box_y: 8.0,
        };
        // A grain near the bottom edge: its image above sits at y + 8, x + δ.
        let (pos, who) = images(cell, 3.0, &[5.0], &[0.2], 0.5);
        assert_eq!(who, vec![0]);
        assert_eq!(pos, vec![[8.0, 8.2]]);
        // Near the bottom-left corner with δ = 0: images right, above, and above-right.
        let (pos, _) = images(cell, 0.0, &[0.1], &[0.1], 0.5);
        assert_eq!(pos.len(), 3);
        // A grain in the middle has no image in the margin.
        assert!(images(cell, 3.0, &[5.0], &[4.0], 0.5).0.is_empty());
    }

    #[test]
    fn contact_forces_cancel_in_pairs() {
        let (x, y) = ([1.0, 2.0, 0.0], [1.0, 1.0, 0.0]);
        let zeros = [0.0; 3];
        let sd = StepData {
            step: 0,
            time: 0.0,
            strain: 0.0,
            lees_edwards_offset: 0.0,
            diagnostics: grainflow_format::proto::Diagnostics::default(),
            x: &x,
            y: &y,
            vx: &zeros,
            vy: &zeros,
            i: &[0],
            j: &[1],
            nx: &[0.6],
            ny: &[0.8],
            gap: &[0.0],
            impulse: &[2.0],
            normal_velocity_pre: &[-1.0],
            image_x: &[0],
            image_y: &[0],
            was_active_prev: &[false],
            has_prev: false,
            dt: 0.5,
            episode_start: &[false],
            episode_known: false,
            engaged: &[],
        };
        let f = force_magnitudes(&sd, 3, 0.5);
        assert_eq!(f, vec![4.0, 4.0, 0.0]);
        let seg = contact_segments(&sd, &[1.0, 1.0, 1.0]);
        assert_eq!(seg, vec![[[1.0, 1.0], [1.6, 1.8]]]);
    }
}

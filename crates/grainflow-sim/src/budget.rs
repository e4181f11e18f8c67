//! The disk a run will need: an estimate of its recording's size from the scene, made before
//! the run starts, and the free space of the file system that will hold it.
//!
//! A step's message holds the four grain columns (x, y, v_x, v_y: 32 bytes per grain) and the
//! nine contact columns (two indices, five doubles, two image shifts: ~46 bytes per active
//! contact), plus ~160 bytes of scalars and MCAP framing. zstd cannot shrink positions (their
//! mantissas change every step) but finds a velocity again one message back when the grain
//! felt no impulse in between (free flight leaves it bit-identical), and shrinks the contact
//! columns to ~0.7 of their size. So the estimate needs the active contacts per grain, which
//! is not known before the run: [`contacts_per_grain`] takes it from a table measured on the
//! example scenes at Δt·γ̇ = 10⁻³ (`docs/simulator.md`, "Disk space", with the measured sizes
//! and the estimate's error). The progress display refines it from the real bytes per step
//! after the first chunk ([`crate::Progress::watch_recording`]).

use std::path::Path;

use grainflow_format::Encoding;

use crate::scene::{ResolvedScene, Stepping};

/// Estimated size of a run's recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeEstimate {
    /// Steps the recording will hold (initial state included); with adaptive steps the least
    /// possible number (every step at the largest Δt).
    pub steps: u64,
    /// Whether `steps` is only a lower bound (adaptive steps).
    pub at_least: bool,
    /// Estimated bytes per recorded step.
    pub bytes_per_step: f64,
    /// Active contacts per grain the estimate assumed.
    pub contacts_per_grain: f64,
}

impl SizeEstimate {
    /// Estimated bytes of the whole recording.
    pub fn total_bytes(&self) -> f64 {
        self.steps as f64 * self.bytes_per_step
    }
}

/// Scalars of one step (time, strain, offset, solver statistics, diagnostics) and its MCAP
/// framing (message record, message index entry), bytes; measured: a 1000-grain step with no
/// contact takes 32 156 bytes uncompressed.
const FIXED_BYTES_PER_STEP: f64 = 160.0;
/// Bytes of one grain's columns (4 doubles).
const BYTES_PER_GRAIN: f64 = 32.0;
/// Compressed / raw size of the contact columns at zstd level 1 (measured 0.56–0.87 on the
/// scenes of the table of [`contacts_per_grain`]).
const CONTACT_COMPRESSION: f64 = 0.7;

/// Bytes of one active contact: five doubles, two indices and two image shifts as varints.
fn bytes_per_contact(grains: usize) -> f64 {
    let index = match grains {
        0..=128 => 1.0,
        129..=16_384 => 2.0,
        _ => 3.0,
    };
    40.0 + 2.0 * index + 2.0
}

/// Packing fractions of the rows of [`CONTACTS`].
const NU: [f64; 6] = [0.0, 0.6, 0.7, 0.75, 0.8, 0.82];
/// Restitutions of the columns of [`CONTACTS`].
const E: [f64; 3] = [0.0, 0.5, 0.92];
/// Active contacts per grain measured in sheared bidisperse flow at Δt·γ̇ = 10⁻³ (N = 500,
/// strain 3, and N = 1000, strain 20, at ν = 0.8, e ∈ {0, 0.92}), rows [`NU`], columns [`E`].
const CONTACTS: [[f64; 3]; 6] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.039, 0.018, 0.023],
    [0.117, 0.051, 0.040],
    [0.62, 0.39, 0.12],
    [1.14, 0.835, 0.36],
];
/// An isostatic frictionless packing has 4 contacts per grain, 2 per grain counted once.
const MAX_CONTACTS_PER_GRAIN: f64 = 2.0;

/// Active contacts per grain in the flow the scene will produce: the measured table
/// [`CONTACTS`], bilinear in (ν, e), extrapolated above ν = 0.82 with its last slope (capped
/// at the isostatic 2 per grain) and held at e = 0.92 above it. An overestimate at Δt·γ̇ below
/// 10⁻³ in collisional flow (fewer pairs overlap within a shorter step).
pub fn contacts_per_grain(scene: &ResolvedScene) -> f64 {
    let e = scene.restitution.clamp(0.0, E[E.len() - 1]);
    let column: Vec<f64> = CONTACTS
        .iter()
        .map(|row| {
            interpolate(
                &E.iter()
                    .copied()
                    .zip(row.iter().copied())
                    .collect::<Vec<_>>(),
                e,
            )
        })
        .collect();
    let table: Vec<(f64, f64)> = NU.iter().copied().zip(column).collect();
    interpolate(&table, scene.packing_fraction).clamp(0.0, MAX_CONTACTS_PER_GRAIN)
}

/// Piecewise-linear `table` at `x` (points sorted by x), extrapolated with the last slope above
/// the last point and held at the first value below the first.
fn interpolate(table: &[(f64, f64)], x: f64) -> f64 {
    let last = table[table.len() - 1];
    if x >= last.0 {
        let prev = table[table.len() - 2];
        return last.1 + (x - last.0) * (last.1 - prev.1) / (last.0 - prev.0);
    }
    if x <= table[0].0 {
        return table[0].1;
    }
    for w in table.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if x <= x1 {
            return y0 + (x - x0) * (y1 - y0) / (x1 - x0);
        }
    }
    last.1
}

/// log₂ of zstd's window at compression `level` for large inputs (zstd's `clevels.h`): how far
/// back a match can be found.
fn zstd_window_log(level: i32) -> u32 {
    match level {
        ..=1 => 19,
        2 => 20,
        3..=7 => 21,
        8..=16 => 22,
        _ => 23,
    }
}

/// Bytes of a contact's derived columns (n̂, gap, u⁻: four doubles), left out of compact steps.
const GEOMETRY_BYTES_PER_CONTACT: f64 = 32.0;
/// Compressed / raw size of the velocities that changed since the previous message (their
/// sign and exponent bytes repeat across grains).
const CHANGED_VELOCITY_COMPRESSION: f64 = 0.8;
/// Grains whose velocity changes in a step per active contact per grain, in
/// 1 − exp(−k c): more than the 2 grains of each contact at the step's end because collisions
/// between the recorded steps' contact lists touch others (fitted with the constant above on
/// the example scenes' compact recordings, `docs/simulator.md`, "Disk space").
const CHANGED_PER_CONTACT: f64 = 2.8;
/// The least fraction of grains whose velocity changes in a step: the table's c is 0 below
/// ν = 0.7, where gases still collide (the cooling gas at ν = 0.4 changes ≈ 2 % a step, the
/// hard-disk equilibrium at ν = 0.5 less).
const MIN_CHANGED_FRACTION: f64 = 0.01;

/// Bytes per step of a compact recording (schema 2): the velocities an impulse changed (the
/// others repeat one message back, which zstd finds), the stored contact columns (impulse,
/// pair, images), and the key frame that opens each chunk (positions and contact geometry)
/// shared by the chunk's steps.
fn compact_bytes_per_step(scene: &ResolvedScene, n: f64, c: f64, level: i32) -> f64 {
    let stored_contact =
        (bytes_per_contact(scene.grain_count()) - GEOMETRY_BYTES_PER_CONTACT) * c * n;
    let raw = FIXED_BYTES_PER_STEP + 16.0 * n + stored_contact;
    let key_extra_raw = 16.0 * n + GEOMETRY_BYTES_PER_CONTACT * c * n;
    let defaults = grainflow_format::WriterOptions::default();
    let chunk_size =
        scene
            .record
            .chunk_size
            .unwrap_or(grainflow_format::writer::default_chunk_size(
                Encoding::Compact,
            )) as f64;
    let flush = scene
        .record
        .flush_every_steps
        .unwrap_or(defaults.flush_every_steps)
        .min(
            scene
                .record
                .key_frame_interval
                .unwrap_or(defaults.key_frame_interval),
        ) as f64;
    let steps_per_chunk = (chunk_size / raw).ceil().clamp(1.0, flush.max(1.0));
    if level <= 0 {
        return raw + key_extra_raw / steps_per_chunk;
    }
    let in_window = raw < f64::from(1u32 << zstd_window_log(level));
    let changed = if in_window {
        (1.0 - (-CHANGED_PER_CONTACT * c).exp()).max(MIN_CHANGED_FRACTION)
    } else {
        1.0
    };
    FIXED_BYTES_PER_STEP
        + 16.0 * n * changed * CHANGED_VELOCITY_COMPRESSION
        + CONTACT_COMPRESSION * stored_contact
        + (16.0 * n + CONTACT_COMPRESSION * GEOMETRY_BYTES_PER_CONTACT * c * n) / steps_per_chunk
}

/// Steps a recording of `scene` holds: `total_steps + 1` with fixed steps (the initial state
/// included), `None` with adaptive steps (the count is known only at the end).
pub fn recorded_steps(scene: &ResolvedScene) -> Option<u64> {
    match scene.stepping {
        Stepping::Fixed => Some(scene.total_steps + 1),
        Stepping::Adaptive { .. } => None,
    }
}

/// Estimates the size of the recording of `scene`.
pub fn estimate(scene: &ResolvedScene) -> SizeEstimate {
    let n = scene.grain_count() as f64;
    let c = contacts_per_grain(scene);
    let contact_bytes = bytes_per_contact(scene.grain_count()) * c * n;
    let raw = FIXED_BYTES_PER_STEP + BYTES_PER_GRAIN * n + contact_bytes;
    let level = scene
        .record
        .compression_level
        .unwrap_or(grainflow_format::WriterOptions::default().compression_level);
    let bytes_per_step = match scene.record.encoding() {
        Encoding::Full if level <= 0 => raw,
        Encoding::Full => {
            // Velocities repeat one message back unless an impulse changed them (2 grains per
            // contact), and only if the previous message is within zstd's window.
            let in_window = raw < f64::from(1u32 << zstd_window_log(level));
            let changed = if in_window { (2.0 * c).min(1.0) } else { 1.0 };
            FIXED_BYTES_PER_STEP
                + 16.0 * n
                + 16.0 * n * changed
                + CONTACT_COMPRESSION * contact_bytes
        }
        Encoding::Compact => compact_bytes_per_step(scene, n, c, level),
    };
    let (steps, at_least) = match recorded_steps(scene) {
        Some(s) => (s, false),
        None => ((scene.end_time / scene.dt).ceil() as u64 + 1, true),
    };
    SizeEstimate {
        steps,
        at_least,
        bytes_per_step,
        contacts_per_grain: c,
    }
}

/// Bytes available to this user on the file system holding `dir` (`""` = the working
/// directory).
pub fn available_space(dir: &Path) -> std::io::Result<u64> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    fs4::available_space(dir)
}

/// `bytes` with a binary prefix, e.g. `12.3 MiB`.
pub fn human_bytes(bytes: f64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = bytes;
    let mut k = 0;
    while v >= 1024.0 && k + 1 < UNITS.len() {
        v /= 1024.0;
        k += 1;
    }
    if k == 0 {
        format!("{v:.0} B")
    } else {
        format!("{v:.1} {}", UNITS[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_between_points_and_extrapolates_above() {
        let t = [(0.0, 0.0), (0.5, 1.0), (0.8, 4.0)];
        assert!((interpolate(&t, -1.0) - 0.0).abs() < 1e-12);
        assert!((interpolate(&t, 0.25) - 0.5).abs() < 1e-12);
        assert!((interpolate(&t, 0.65) - 2.5).abs() < 1e-12);
        assert!((interpolate(&t, 0.9) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn human_bytes_uses_binary_prefixes() {
        assert_eq!(human_bytes(512.0), "512 B");
        assert_eq!(human_bytes(1536.0), "1.5 KiB");
        assert_eq!(human_bytes(3.0 * 1024.0 * 1024.0 * 1024.0), "3.0 GiB");
    }
}

//! Colours of the grains: by contact network (the paper's Fig. 2), by speed, or by force.

use rerun::Color;

/// What the grain colour shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColourBy {
    /// Contact networks: one colour per connected component of grains in contact within the
    /// window; grey for grains in no collision.
    #[default]
    Network,
    /// Speed of the fluctuating velocity |δv| = |v − γ̇ (y − box_y/2) x̂|.
    Speed,
    /// Magnitude of the total contact force on the grain, Σ P n̂ / Δt.
    Force,
}

/// Grey of grains that took part in no collision within the window.
pub fn idle() -> Color {
    Color::from_rgb(170, 170, 170)
}

/// A distinct, stable colour for network `id` (its smallest grain index): hues spaced by the
/// golden angle, so neighbouring ids differ strongly.
pub fn network_colour(id: u32) -> Color {
    let hue = (f64::from(id) * 0.618_033_988_749_895).fract();
    hsv(hue, 0.8, 0.92)
}

/// A perceptually ordered map of `t ∈ [0, 1]` (clamped), dark blue → yellow (viridis-like).
pub fn sequential(t: f64) -> Color {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let lerp = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    Color::from_rgb(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

fn hsv(h: f64, s: f64, v: f64) -> Color {
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    let (r, g, b) = match (i as i64).rem_euclid(6) {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    let c = |x: f64| (x * 255.0).round() as u8;
    Color::from_rgb(c(r), c(g), c(b))
}

/// Colours for a sequential quantity, scaled by `scale` (values ≥ scale are saturated).
pub fn by_magnitude(values: &[f64], scale: f64) -> Vec<Color> {
    let s = if scale > 0.0 && scale.is_finite() {
        scale
    } else {
        1.0
    };
    values.iter().map(|v| sequential(v / s)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbouring_network_ids_get_distinct_colours() {
        let colours: Vec<Color> = (0..50).map(network_colour).collect();
        for w in colours.windows(2) {
            assert_ne!(w[0], w[1]);
        }
        assert!(!colours.contains(&idle()));
    }

    #[test]
    fn sequential_map_is_clamped_and_ordered_in_brightness() {
        assert_eq!(sequential(-1.0), sequential(0.0));
        assert_eq!(sequential(2.0), sequential(1.0));
        assert_eq!(sequential(f64::NAN), sequential(0.0));
        let lum = |c: Color| {
            let [r, g, b, _] = c.to_array();
            0.2126 * f64::from(r) + 0.7152 * f64::from(g) + 0.0722 * f64::from(b)
        };
        let l: Vec<f64> = (0..=10)
            .map(|k| lum(sequential(f64::from(k) / 10.0)))
            .collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
    }
}

//! Scenes for the benchmarks, Markdown tables and the report header (command, machine, load).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use grainflow_sim::{ResolvedScene, Scene};

/// A benchmark scene: the handful of parameters the reports vary (everything else at the
/// scene defaults of docs/simulator.md).
#[derive(Clone, Debug)]
pub struct Spec {
    pub n: usize,
    pub nu: f64,
    pub e: f64,
    /// Δt·γ̇ (sheared) or Δt.
    pub dt: f64,
    /// Total strain of the run (or time when `shear_rate` = 0).
    pub length: f64,
    pub tolerance: f64,
    pub max_sweeps: u32,
    pub seed: u64,
    pub shear_rate: f64,
    pub initial_temperature: f64,
    /// Extra lines of the `[grains]` table (size distribution).
    pub grains: String,
    /// `solver.activation` (None: the scene default).
    pub activation: Option<&'static str>,
    /// `solver.relaxation` ω (None: the scene default).
    pub relaxation: Option<f64>,
    /// `solver.relaxation_rule` (None: the scene default).
    pub relaxation_rule: Option<&'static str>,
    /// `time.stepping` (None: the scene default, adaptive for sheared elastic grains).
    pub stepping: Option<&'static str>,
}

impl Spec {
    /// N grains, bidisperse 1.4, γ̇ = 1, the default tolerance 10⁻⁴, seed 1.
    pub fn sheared(n: usize, nu: f64, e: f64, dt: f64, strain: f64) -> Spec {
        Spec {
            n,
            nu,
            e,
            dt,
            length: strain,
            tolerance: 1e-4,
            max_sweeps: 5000,
            seed: 1,
            shear_rate: 1.0,
            initial_temperature: 0.0,
            grains: String::new(),
            activation: None,
            relaxation: None,
            relaxation_rule: None,
            stepping: None,
        }
    }

    /// The scene file text.
    pub fn toml(&self) -> String {
        let mut length = if self.shear_rate > 0.0 {
            format!("strain = {:e}", self.length)
        } else {
            format!("duration = {:e}", self.length)
        };
        if let Some(s) = self.stepping {
            length.push_str(&format!("\nstepping = \"{s}\""));
        }
        format!(
            "seed = {}\n[grains]\ncount = {}\n{}\n[flow]\npacking_fraction = {}\nrestitution = {}\nshear_rate = {}\ninitial_temperature = {}\n[time]\ndt = {:e}\n{length}\n[solver]\ntolerance = {:e}\nmax_sweeps = {}\n{}{}{}",
            self.seed,
            self.n,
            self.grains,
            self.nu,
            self.e,
            self.shear_rate,
            self.initial_temperature,
            self.dt,
            self.tolerance,
            self.max_sweeps,
            self.activation
                .map_or(String::new(), |a| format!("activation = \"{a}\"\n")),
            self.relaxation
                .map_or(String::new(), |w| format!("relaxation = {w:?}\n")),
            self.relaxation_rule
                .map_or(String::new(), |r| format!("relaxation_rule = \"{r}\"\n")),
        )
    }

    /// The resolved scene (an invalid spec is a bug of the report, reported as an error).
    pub fn resolve(&self) -> Result<ResolvedScene> {
        let text = self.toml();
        Scene::from_toml(&text)
            .and_then(|s| s.resolve())
            .with_context(|| format!("benchmark scene is invalid:\n{text}"))
    }
}

/// A Markdown table.
pub struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new(head: &[&str]) -> Table {
        Table {
            head: head.iter().map(ToString::to_string).collect(),
            rows: Vec::new(),
        }
    }
    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }
    pub fn markdown(&self) -> String {
        let mut s = format!("| {} |\n|", self.head.join(" | "));
        for _ in &self.head {
            s.push_str("---|");
        }
        s.push('\n');
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }
}

/// Number with `d` significant digits in plain or scientific notation, whichever reads better.
pub fn sig(x: f64, d: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        let decimals = (d as i32 - 1 - mag).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{:.*e}", d.saturating_sub(1), x)
    }
}

/// One-minute load average (from /proc/loadavg; NaN elsewhere).
pub fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN)
}

/// The report's header: title, regenerating command, machine, date, load.
pub fn header(title: &str, command: &str, quick: bool) -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, std::num::NonZero::get);
    let mut s = format!(
        "# {title}\n\nGenerated by `{command}` (grainflow {}, release build) on {cpu}, {cores} \
         logical cores, {} UTC; 1-minute load average {} at the start (other jobs running on the \
         machine slow absolute timings; ratios are measured within one run).\n\n",
        env!("CARGO_PKG_VERSION"),
        utc_now(),
        sig(load_average(), 2)
    );
    if quick {
        s.push_str(
            "**`--quick` run: small systems and short runs, for checking the command only. \
             These numbers are not the report.**\n\n",
        );
    }
    s
}

/// The JSON data `name` (`error.json`, …) an earlier `grainflow bench <what>` wrote to `dir`,
/// for `--from-data` and `--reuse`; an error naming the file and the command that writes it.
pub fn read_data<T: serde::de::DeserializeOwned>(dir: &Path, name: &str, what: &str) -> Result<T> {
    let p = dir.join(name);
    let text = std::fs::read_to_string(&p).with_context(|| {
        format!(
            "cannot read {} (run `grainflow bench {what}` first)",
            p.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not the data of `grainflow bench {what}`",
            p.display()
        )
    })
}

/// ` — FAILED: why` for a progress line, empty without a failure.
pub fn failure_note(failure: Option<&str>) -> String {
    failure
        .map(|f| format!(" — FAILED: {f}"))
        .unwrap_or_default()
}

/// Writes `text` to `dir/name` and says so on stderr.
pub fn write(dir: &Path, name: &str, text: &str) -> Result<()> {
    let p = dir.join(name);
    grainflow_format::write_atomically(
        &p,
        |f| std::io::Write::write_all(f, text.as_bytes()),
        |_, e| e,
    )
    .with_context(|| format!("cannot write {}", p.display()))?;
    errln!("wrote {}", p.display());
    Ok(())
}

/// Current UTC time as `YYYY-MM-DD HH:MM`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}",
        rem / 3600,
        (rem % 3600) / 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sig_formats() {
        assert_eq!(sig(1234.6, 3), "1235");
        assert_eq!(sig(0.012345, 3), "0.0123");
        assert_eq!(sig(1.5e-7, 2), "1.5e-7");
        assert_eq!(sig(0.0, 2), "0");
    }

    #[test]
    fn specs_resolve() {
        let s = Spec::sheared(100, 0.7, 0.5, 1e-3, 0.01).resolve().unwrap();
        assert_eq!(s.grain_count(), 100);
        assert_eq!(s.total_steps, 10);
    }
}

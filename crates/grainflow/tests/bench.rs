//! `grainflow bench` end to end in `--quick` mode: the report commands run, write their files,
//! and the hard-case suite finds nothing non-finite. (Timings are not asserted: speed targets
//! live in the reports, never in tests.)

use std::process::Command;

fn bench(what: &str, out: &std::path::Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(["bench", what, "--quick", "--out"])
        .arg(out)
        .output()
        .expect("run grainflow");
    assert!(
        o.status.success(),
        "grainflow bench {what} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::read_to_string(out.join(format!("{what}.md"))).expect("report written")
}

#[test]
fn stability_report_has_every_case_and_nothing_non_finite() {
    let dir = tempfile::tempdir().unwrap();
    let md = bench("stability", dir.path());
    assert!(md.contains("`--quick` run"), "quick reports say so");
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| case"))
        .collect();
    assert_eq!(rows.len(), 8, "eight hard cases:\n{md}");
    for r in rows {
        let cells: Vec<&str> = r.split('|').map(str::trim).collect();
        assert_eq!(cells[10], "no", "non-finite values in: {r}");
    }
}

#[test]
fn kernel_report_compares_against_the_throughput_limit() {
    let dir = tempfile::tempdir().unwrap();
    let md = bench("kernel", dir.path());
    for name in [
        "real, colour order",
        "real, (i, j) order",
        "independent",
        "chained",
    ] {
        assert!(md.contains(name), "row {name} missing:\n{md}");
    }
    assert!(md.contains("% of the throughput limit"));
}

#[test]
fn bad_flags_are_rejected_with_the_allowed_range() {
    let o = Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(["bench", "sim", "--jobs", "0"])
        .output()
        .expect("run grainflow");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--jobs") && err.contains("1..=64"), "{err}");
}

#[test]
fn sim_report_has_every_section_and_threaded_runs_match() {
    let dir = tempfile::tempdir().unwrap();
    let md = bench("sim", dir.path());
    for section in [
        "## Throughput at N",
        "## Scaling with N",
        "## Recording overhead",
        "## Threads",
        "## Simulate, analyse, replay",
    ] {
        assert!(md.contains(section), "section {section} missing:\n{md}");
    }
    assert!(
        md.contains("bitwise equal to the sequential ones: **yes**"),
        "threaded runs must reproduce the sequential ones:\n{md}"
    );
    assert!(dir.path().join("scaling.png").exists());
}

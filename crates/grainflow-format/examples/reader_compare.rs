//! The recording reader against the `mcap` crate's own streaming reader, on the same file: every
//! step decoded into a `grainflow.v1.Step`, wall time, throughput and peak memory, and the steps
//! each recovers from a copy of the file cut in the middle of a chunk (a killed run).
//!
//! ```sh
//! cargo run --release -p grainflow-format --example reader_compare -- FILE.mcap
//! ```
//!
//! Each reader runs in its own process (so that its peak resident memory, `VmHWM`, is its own),
//! three times interleaved; the best time is kept. The numbers and the decision they support are
//! in docs/format.md ("Why a reader of our own").

use std::io::Read as _;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use grainflow_format::{Recording, StepRange, proto};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use prost::Message as _;

/// Steps decoded and the sum of their grain counts (so that nothing is optimised away), or the
/// error that stopped the reader after that many steps.
struct Outcome {
    steps: u64,
    grains: u64,
    error: Option<String>,
}

/// grainflow's reader: chunk index, `window` chunks decoded at a time in parallel.
fn grainflow(path: &Path, window: usize) -> Outcome {
    let mut out = Outcome {
        steps: 0,
        grains: 0,
        error: None,
    };
    let rec = match Recording::open(path) {
        Ok(r) => r,
        Err(e) => {
            out.error = Some(e.to_string());
            return out;
        }
    };
    for batch in rec.step_batches(StepRange::all(), window) {
        match batch {
            Ok(steps) => {
                for s in steps {
                    out.steps += 1;
                    out.grains += s.grains.map_or(0, |g| g.x.len() as u64);
                }
            }
            Err(e) => {
                out.error = Some(e.to_string());
                break;
            }
        }
    }
    out
}

/// The `mcap` crate's sans-I/O linear reader over the file, each message of the step channel
/// decoded with prost. `checked`: chunk CRCs validated before any of a chunk's messages is
/// yielded, the data section's CRC validated and records limited to 64 MiB (what grainflow's
/// reader does); otherwise the crate's defaults (no CRC checked, no length limit).
fn mcap_linear(path: &Path, checked: bool) -> Outcome {
    let mut out = Outcome {
        steps: 0,
        grains: 0,
        error: None,
    };
    let mut file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) => {
            out.error = Some(e.to_string());
            return out;
        }
    };
    let mut reader = if checked {
        LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_prevalidate_chunk_crcs(true)
                .with_validate_data_section_crc(true)
                .with_record_length_limit(64 << 20),
        )
    } else {
        LinearReader::new()
    };
    let mut step_channel = None;
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(e) => e,
            Err(e) => {
                out.error = Some(e.to_string());
                break;
            }
        };
        match event {
            LinearReadEvent::ReadRequest(need) => match file.read(reader.insert(need)) {
                Ok(n) => reader.notify_read(n),
                Err(e) => {
                    out.error = Some(e.to_string());
                    break;
                }
            },
            LinearReadEvent::Record { opcode, data } => match mcap::parse_record(opcode, data) {
                Ok(mcap::records::Record::Channel(c))
                    if c.topic == grainflow_format::STEP_TOPIC =>
                {
                    step_channel = Some(c.id);
                }
                Ok(mcap::records::Record::Message { header, data })
                    if Some(header.channel_id) == step_channel =>
                {
                    match proto::Step::decode(&*data) {
                        Ok(s) => {
                            out.steps += 1;
                            out.grains += s.grains.map_or(0, |g| g.x.len() as u64);
                        }
                        Err(e) => {
                            out.error = Some(e.to_string());
                            break;
                        }
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    out.error = Some(e.to_string());
                    break;
                }
            },
        }
    }
    out
}

/// Peak resident memory of this process in kB (Linux `VmHWM`; 0 elsewhere).
fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

const READERS: [&str; 4] = [
    "grainflow",
    "grainflow-window-2",
    "mcap-linear",
    "mcap-linear-checked",
];

/// One reader in this process: prints `steps grains seconds peak_kb error`.
fn child(path: &Path, reader: &str) {
    let t = Instant::now();
    let o = match reader {
        "grainflow" => grainflow(path, 1),
        "grainflow-window-2" => grainflow(path, 2),
        "mcap-linear" => mcap_linear(path, false),
        "mcap-linear-checked" => mcap_linear(path, true),
        other => panic!("unknown reader {other}"),
    };
    let s = t.elapsed().as_secs_f64();
    println!(
        "{}\t{}\t{s}\t{}\t{}",
        o.steps,
        o.grains,
        peak_rss_kb(),
        o.error.unwrap_or_default().replace(['\t', '\n'], " ")
    );
}

fn run_child(path: &Path, reader: &str) -> (u64, f64, u64, String) {
    let out = Command::new(std::env::current_exe().expect("own path"))
        .args(["--child", reader])
        .arg(path)
        .output()
        .expect("run a reader");
    let text = String::from_utf8_lossy(&out.stdout);
    let f: Vec<&str> = text.trim_end_matches('\n').split('\t').collect();
    assert!(
        f.len() >= 4,
        "reader {reader} printed {text:?}: {:?}",
        out.stderr
    );
    (
        f[0].parse().expect("steps"),
        f[2].parse().expect("seconds"),
        f[3].parse().expect("kB"),
        f.get(4).copied().unwrap_or("").to_owned(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--child") {
        child(Path::new(&args[2]), &args[1]);
        return;
    }
    let Some(file) = args.first() else {
        eprintln!("usage: reader_compare FILE.mcap");
        std::process::exit(2);
    };
    let path = Path::new(file);
    let bytes = std::fs::metadata(path).expect("the recording").len();
    println!(
        "file {} ({:.1} MB), rayon threads {}\n",
        path.display(),
        bytes as f64 / 1e6,
        rayon::current_num_threads()
    );
    println!("| reader | steps | best wall (s) | MB/s | peak RSS (MB) |");
    println!("|---|---|---|---|---|");
    let mut best = [f64::MAX; READERS.len()];
    let mut rss = [0u64; READERS.len()];
    let mut steps = [0u64; READERS.len()];
    for _ in 0..3 {
        for (k, r) in READERS.iter().enumerate() {
            let (n, s, kb, err) = run_child(path, r);
            assert!(err.is_empty(), "{r}: {err}");
            best[k] = best[k].min(s);
            rss[k] = rss[k].max(kb);
            steps[k] = n;
        }
    }
    for (k, r) in READERS.iter().enumerate() {
        println!(
            "| {r} | {} | {:.3} | {:.0} | {:.1} |",
            steps[k],
            best[k],
            bytes as f64 / 1e6 / best[k],
            rss[k] as f64 / 1024.0
        );
    }
    // A killed run: the file cut in the middle of a chunk, 60 % of the way in.
    let cut = tempfile_path(path);
    {
        let mut src = std::fs::File::open(path).expect("the recording");
        let mut head = vec![0u8; (bytes * 6 / 10) as usize];
        src.read_exact(&mut head).expect("read");
        std::fs::write(&cut, head).expect("write the cut copy");
    }
    println!("\nCut at 60 % of the bytes ({}):\n", cut.display());
    println!("| reader | steps recovered | stopped with |");
    println!("|---|---|---|");
    for r in READERS {
        let (n, _, _, err) = run_child(&cut, r);
        println!(
            "| {r} | {n} | {} |",
            if err.is_empty() { "—".into() } else { err }
        );
    }
    let _ = std::fs::remove_file(&cut);
}

fn tempfile_path(path: &Path) -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "reader-compare-cut-{}-{}",
        std::process::id(),
        path.file_name().map_or("x".into(), |n| n.to_string_lossy())
    ))
}

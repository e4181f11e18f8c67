//! Do this machine's two logical CPUs share one physical core? (docs/bench/machine.md)
//!
//! Three loops, each timed alone on one CPU and then as two copies at once, one per CPU:
//!
//! - `latency`: one dependent chain of multiply-adds (x = x·a + b): bound by the latency of
//!   one operation, it leaves most of a core's execution ports idle, so a second copy on an
//!   SMT sibling barely slows it;
//! - `throughput`: eight independent chains: bound by the core's floating-point ports, so two
//!   copies on SMT siblings share them and each runs at about half speed, while on two
//!   physical cores each runs at full speed;
//! - `l2`: repeated reads of a 512 kB buffer (half of one core's L2 here): two copies on one
//!   core share its L2, on two cores they do not;
//! - `l3`: the same over 8 MB (beyond L2, within the 32 MB L3 the cores share), and `memory`
//!   over 256 MB (beyond L3): what two copies get of the shared levels' bandwidth.
//!
//! Usage: `cores LOOP SECONDS` prints the loop's work per second (one number).
//! Built and run by `cores.sh`, which writes the table.

use std::hint::black_box;
use std::time::Instant;

fn latency(iters: u64) -> f64 {
    let (a, b) = (black_box(0.999_999_9_f64), black_box(1e-9_f64));
    let mut x = 1.0f64;
    for _ in 0..iters {
        x = x.mul_add(a, b);
    }
    x
}

fn throughput(iters: u64) -> f64 {
    let (a, b) = (black_box(0.999_999_9_f64), black_box(1e-9_f64));
    let mut x = [1.0f64, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7];
    for _ in 0..iters {
        for v in &mut x {
            *v = v.mul_add(a, b);
        }
    }
    x.iter().sum()
}

fn read(buf: &[f64], passes: u64) -> f64 {
    let mut s = [0.0f64; 8];
    for _ in 0..passes {
        for c in buf.chunks_exact(8) {
            for k in 0..8 {
                s[k] += c[k];
            }
        }
    }
    s.iter().sum()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (which, seconds): (&str, f64) = (&args[1], args[2].parse().unwrap());
    let len = match which {
        "l3" => 1 << 20,      // 8 MB
        "memory" => 1 << 25, // 256 MB
        _ => 1 << 16,        // 512 kB
    };
    let buf: Vec<f64> = (0..len).map(|k| k as f64 * 1e-6).collect();
    let passes = (100u64 << 16) / len as u64;
    let (mut work, start) = (0u64, Instant::now());
    let mut sink = 0.0;
    while start.elapsed().as_secs_f64() < seconds {
        match which {
            "latency" => {
                sink += latency(10_000_000);
                work += 10_000_000;
            }
            "throughput" => {
                sink += throughput(10_000_000);
                work += 80_000_000;
            }
            "l2" | "l3" | "memory" => {
                sink += read(&buf, passes.max(1));
                work += passes.max(1) * buf.len() as u64;
            }
            _ => panic!("loop must be latency, throughput, l2, l3 or memory"),
        }
    }
    black_box(sink);
    println!("{:.6e}", work as f64 / start.elapsed().as_secs_f64());
}

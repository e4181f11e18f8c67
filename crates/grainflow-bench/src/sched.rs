//! What the operating system says about a measurement: the calling thread's time on a core,
//! and the time the hypervisor took from the machine's CPUs (steal). On a virtual machine a
//! wall-time ratio mixes the code's own work with the host's: steal is time a CPU wanted to
//! run and the host ran something else, which the guest's per-thread CPU time leaves out.
//! Steal is zero where `/proc` is not there.

/// The calling thread's CPU time so far, in seconds (`CLOCK_THREAD_CPUTIME_ID`, to the
/// nanosecond): its time running on a core, without time waiting for one or sleeping. On a
/// kernel built with `CONFIG_PARAVIRT_TIME_ACCOUNTING` (this machine's) the task clock also
/// leaves out the hypervisor's steal.
pub fn thread_on_cpu_s() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Steal time of all CPUs together so far, in CPU seconds (`/proc/stat`, the `cpu` line's
/// eighth value, in USER_HZ = 100 ticks per second: resolution 10 ms).
pub fn steal_s() -> f64 {
    steal_of("cpu")
}

/// Steal time of CPU `cpu` alone so far, in seconds (its `cpuN` line of `/proc/stat`).
pub fn cpu_steal_s(cpu: usize) -> f64 {
    steal_of(&format!("cpu{cpu}"))
}

/// The steal value of the `/proc/stat` line labelled `label`, in seconds.
fn steal_of(label: &str) -> f64 {
    std::fs::read_to_string("/proc/stat")
        .ok()
        .and_then(|s| {
            let line = s
                .lines()
                .find(|l| l.split_whitespace().next() == Some(label))?;
            line.split_whitespace().nth(8)?.parse::<f64>().ok()
        })
        .map_or(0.0, |ticks| ticks / 100.0)
}

//! CPU time of the calling thread, for the "CPU seconds per hour of data" figure.
//!
//! The thread CPU clock (`CLOCK_THREAD_CPUTIME_ID`, nanoseconds, via the `cpu-time` crate);
//! failing that on Linux the first field of `/proc/thread-self/schedstat` (zero when the kernel
//! keeps no schedstats, as on this build machine), or else `utime + stime` of
//! `/proc/thread-self/stat` (clock ticks of 10 ms — too coarse for a 30 ms run). It counts only
//! this thread's work, not the other processes sharing the machine; elsewhere it falls back to
//! wall-clock time. Either way, CPU timings are the only non-deterministic numbers of a report.

use std::time::Instant;

/// Ticks per second of `/proc` times (`sysconf(_SC_CLK_TCK)`, 100 on every mainstream Linux).
const CLK_TCK: f64 = 100.0;

/// This thread's CPU time, s, if the platform tells.
pub fn thread_cpu_s() -> Option<f64> {
    cpu_time::ThreadTime::try_now()
        .ok()
        .map(|t| t.as_duration().as_secs_f64())
        .filter(|&s| s > 0.0)
        .or_else(schedstat_s)
        .or_else(stat_s)
}

fn schedstat_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    (ns > 0).then_some(ns as f64 * 1e-9)
}

fn stat_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may contain spaces).
    let rest = &text[text.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the full line = indices 11 and 12 here.
    let ut: f64 = f.get(11)?.parse().ok()?;
    let st: f64 = f.get(12)?.parse().ok()?;
    Some((ut + st) / CLK_TCK)
}

/// Run `f` and return its result with the CPU seconds it took (wall clock where CPU time is not
/// available).
pub fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let c0 = thread_cpu_s();
    let w0 = Instant::now();
    let out = f();
    let wall = w0.elapsed().as_secs_f64();
    let cpu = match (c0, thread_cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    (out, cpu)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn busy_loop_takes_cpu_time() {
        let (x, cpu) = timed(|| {
            let mut x = 0u64;
            let t = Instant::now();
            while t.elapsed().as_secs_f64() < 0.15 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
            x
        });
        assert!(x != 1);
        // 150 ms of spinning: at least 2 ticks (20 ms) of CPU even if another process takes most
        // of the core, and no more than the wall time plus tick rounding.
        assert!((0.02..=0.5).contains(&cpu), "cpu {cpu}");
    }
}

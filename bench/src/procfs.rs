//! What `/proc` says about a process: CPU time and resident memory.

use std::path::PathBuf;

/// CPU time (user + system) and memory of one process at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProcSample {
    /// CPU time (s) summed over its threads: run time from `schedstat` (ns), or
    /// `utime + stime` from `stat`.
    pub cpu_s: f64,
    /// Resident set size, `VmRSS` (kB).
    pub rss_kb: u64,
    /// Peak resident set size, `VmHWM` (kB).
    pub hwm_kb: u64,
}

/// Clock ticks per second of `/proc/<pid>/stat`.
fn clk_tck() -> f64 {
    // SAFETY: plain FFI, no pointers.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 { t as f64 } else { 100.0 }
}

/// Reads `/proc/<pid>/stat` and `/proc/<pid>/status`; `None` once the process is gone.
pub fn sample(pid: u32) -> Option<ProcSample> {
    let base = PathBuf::from(format!("/proc/{pid}"));
    let stat = std::fs::read_to_string(base.join("stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the full line: 11 and 12 after ")".
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    let status = std::fs::read_to_string(base.join("status")).ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    // The sum over the threads' schedstat is exact to the ns; stat's ticks are not.
    let threads = threads(pid);
    let cpu_s = if threads.is_empty() {
        (utime + stime) / clk_tck()
    } else {
        threads.iter().map(|(_, c)| c).sum()
    };
    Some(ProcSample {
        cpu_s,
        rss_kb: kb("VmRSS:"),
        hwm_kb: kb("VmHWM:"),
    })
}

/// CPU time (s) of each thread of `pid`, by thread name (`/proc/<pid>/task/*/schedstat`,
/// or `stat` where schedstat is missing).
pub fn threads(pid: u32) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return out;
    };
    for t in tasks.flatten() {
        let Ok(stat) = std::fs::read_to_string(t.path().join("stat")) else {
            continue;
        };
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = stat[open + 1..close].to_owned();
        // schedstat's first field is the time run, in ns; stat's utime + stime are in
        // clock ticks (10 ms), too coarse for a thread that runs a few µs at a time.
        let exact = std::fs::read_to_string(t.path().join("schedstat"))
            .ok()
            .and_then(|s| {
                s.split_whitespace()
                    .next()
                    .and_then(|v| v.parse::<f64>().ok())
            })
            .map(|ns| ns * 1e-9);
        let fields: Vec<&str> = stat[close + 2..].split_whitespace().collect();
        let cpu = |i: usize| {
            fields
                .get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        out.push((name, exact.unwrap_or((cpu(11) + cpu(12)) / clk_tck())));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_has_memory_and_cpu_time() {
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        let s = sample(std::process::id()).unwrap();
        assert!(s.rss_kb > 0 && s.hwm_kb >= s.rss_kb);
        assert!(s.cpu_s >= 0.0);
    }
}

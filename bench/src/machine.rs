//! The machine a run was made on: CPU, cores, kernel, date, and the reference tools'
//! versions.

use std::process::Command;

/// Facts for the head of `BENCHMARKS.md`.
#[derive(Debug, Clone)]
pub struct Machine {
    /// CPU model (`/proc/cpuinfo`).
    pub cpu: String,
    /// Cores this process may run on.
    pub cores: usize,
    /// Kernel release and version (`/proc/sys/kernel`).
    pub kernel: String,
    /// The kernel's preemption model, as far as it can be read ([`preemption`]).
    pub preemption: String,
    /// Date and time (UTC).
    pub date: String,
    /// cyclictest's version line, or why it is missing.
    pub cyclictest: String,
    /// stress-ng's version line, or why it is missing.
    pub stress_ng: String,
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_owned())
        .unwrap_or_default()
}

fn version(tool: &str, arg: &str) -> String {
    match Command::new(tool).arg(arg).output() {
        Ok(o) => {
            let text = String::from_utf8_lossy(if o.stdout.is_empty() {
                &o.stderr
            } else {
                &o.stdout
            })
            .into_owned();
            text.lines()
                .find(|l| l.to_lowercase().contains("version") || l.contains(" V "))
                .or_else(|| text.lines().next())
                .unwrap_or("")
                .trim()
                .to_owned()
        }
        Err(_) => format!("not installed (Debian: apt-get install {})", package(tool)),
    }
}

fn package(tool: &str) -> &'static str {
    if tool == "cyclictest" {
        "rt-tests"
    } else {
        "stress-ng"
    }
}

/// Whether `tool` can be started.
pub fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("--help")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// The facts now.
pub fn facts() -> Machine {
    let cpu = read("/proc/cpuinfo")
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|| "unknown".into());
    let date = Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_default();
    Machine {
        cpu,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        kernel: format!(
            "Linux {} {}",
            read("/proc/sys/kernel/osrelease"),
            read("/proc/sys/kernel/version")
        ),
        preemption: preemption_now(),
        date,
        cyclictest: version("cyclictest", "--help"),
        stress_ng: version("stress-ng", "--version"),
    }
}

/// The kernel's preemption model, from its command line (`preempt=`), the current mode
/// of a `PREEMPT_DYNAMIC` kernel (`/sys/kernel/debug/sched/preempt`, its choice in
/// parentheses, readable with debugfs mounted), or its build (`/proc/sys/kernel/version`).
///
/// It decides whether a real-time loop can take the CPU from a normal task inside a
/// system call: under `none` or `voluntary`, the loop waits until the call returns or
/// reaches a preemption point, so another task's long system call can stall the loop
/// without the loop or the hypervisor causing it (class "other" in the jitter notes).
pub fn preemption(cmdline: &str, debugfs: &str, version: &str) -> String {
    let consequence = |mode: &str| match mode {
        "none" | "voluntary" => format!(
            "{mode}: a real-time task waits for another task's system call to return or reach \
             a preemption point"
        ),
        "full" | "lazy" => format!("{mode}: a real-time task preempts system calls"),
        other => other.to_owned(),
    };
    if let Some(mode) = cmdline
        .split_whitespace()
        .find_map(|w| w.strip_prefix("preempt="))
    {
        return format!("{} (kernel command line)", consequence(mode));
    }
    if let Some(mode) = debugfs
        .split_whitespace()
        .find_map(|w| w.strip_prefix('(').and_then(|w| w.strip_suffix(')')))
    {
        return format!("{} (sched/preempt)", consequence(mode));
    }
    if version.contains("PREEMPT_RT") {
        "PREEMPT_RT (fully preemptible)".into()
    } else if version.contains("PREEMPT_DYNAMIC") {
        "PREEMPT_DYNAMIC, mode not readable (mount debugfs for sched/preempt)".into()
    } else if version.contains("PREEMPT") {
        "PREEMPT (full)".into()
    } else {
        "not preemptible in system calls, or unknown".into()
    }
}

/// [`preemption`] of this machine's kernel.
pub fn preemption_now() -> String {
    preemption(
        &read("/proc/cmdline"),
        &read("/sys/kernel/debug/sched/preempt"),
        &read("/proc/sys/kernel/version"),
    )
}

/// The 1, 5 and 15 minute load averages, as `/proc/loadavg` gives them.
pub fn loadavg() -> String {
    read("/proc/loadavg")
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

/// CPU time of the whole machine from `/proc/stat`, in clock ticks: (steal, total).
/// Steal is the time the hypervisor ran something else while a vCPU wanted to run.
pub fn cpu_ticks() -> (u64, u64) {
    stat_ticks(&read("/proc/stat"), "cpu")
}

/// The same for one CPU (`cpuN` of `/proc/stat`).
pub fn cpu_ticks_of(cpu: usize) -> (u64, u64) {
    stat_ticks(&read("/proc/stat"), &format!("cpu{cpu}"))
}

/// (steal, total) of the line of `/proc/stat` named `name`: user nice system idle
/// iowait irq softirq steal (guest time is inside user already); (0, 0) without it.
pub fn stat_ticks(stat: &str, name: &str) -> (u64, u64) {
    let Some(line) = stat
        .lines()
        .find(|l| l.split_whitespace().next() == Some(name))
    else {
        return (0, 0);
    };
    let v: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    (v.get(7).copied().unwrap_or(0), v.iter().take(8).sum())
}

/// Steal time over an interval: taken at the start, read at the end.
#[derive(Debug, Clone, Copy)]
pub struct Steal {
    cpu: usize,
    all: (u64, u64),
    one: (u64, u64),
}

/// What [`Steal::since`] measured, in `/proc/stat` clock ticks: (steal, total) of the
/// whole machine and of the watched CPU. Intervals add up.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StealSpent {
    /// (steal, total) of all CPUs together.
    pub all: (u64, u64),
    /// (steal, total) of the watched CPU.
    pub cpu: (u64, u64),
}

impl StealSpent {
    /// Adds another interval's.
    pub fn add(&mut self, o: &StealSpent) {
        self.all = (self.all.0 + o.all.0, self.all.1 + o.all.1);
        self.cpu = (self.cpu.0 + o.cpu.0, self.cpu.1 + o.cpu.1);
    }

    /// `N ms (x %) of all CPUs, M ms (y %) of CPU c`.
    pub fn describe(&self, cpu: usize) -> String {
        let part = |(s, t): (u64, u64)| {
            format!(
                "{:.0} ms ({:.2} %)",
                s as f64 * ms_per_tick(),
                100.0 * s as f64 / t.max(1) as f64
            )
        };
        format!(
            "{} of all CPUs, {} of CPU {cpu}",
            part(self.all),
            part(self.cpu)
        )
    }
}

impl Steal {
    /// Starts watching the machine and CPU `cpu`.
    pub fn start(cpu: usize) -> Self {
        Self {
            cpu,
            all: cpu_ticks(),
            one: cpu_ticks_of(cpu),
        }
    }

    /// The steal since [`Steal::start`].
    pub fn since(&self) -> StealSpent {
        let d = |then: (u64, u64), now: (u64, u64)| {
            (now.0.saturating_sub(then.0), now.1.saturating_sub(then.1))
        };
        StealSpent {
            all: d(self.all, cpu_ticks()),
            cpu: d(self.one, cpu_ticks_of(self.cpu)),
        }
    }
}

/// Milliseconds per clock tick of `/proc/stat`.
pub fn ms_per_tick() -> f64 {
    // SAFETY: plain FFI, no pointers.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 { 1000.0 / t as f64 } else { 10.0 }
}

/// What else happened on the machine while a benchmark ran: load average and the
/// hypervisor's steal time.
#[derive(Debug, Clone)]
pub struct Disturbance {
    load: String,
    ticks: (u64, u64),
}

impl Disturbance {
    /// Starts watching.
    pub fn start() -> Self {
        Self {
            load: loadavg(),
            ticks: cpu_ticks(),
        }
    }

    /// One sentence for the notes.
    pub fn finish(&self) -> String {
        let (steal, total) = cpu_ticks();
        let ds = steal.saturating_sub(self.ticks.0);
        let dt = total.saturating_sub(self.ticks.1).max(1);
        format!(
            "Machine during this benchmark: load average {} at the start, {} at the end; \
             hypervisor steal {:.0} ms ({:.2} % of all CPU time).",
            self.load,
            loadavg(),
            ds as f64 * ms_per_tick(),
            100.0 * ds as f64 / dt as f64
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steal_is_the_eighth_number_of_its_line() {
        let stat = "cpu  100 0 50 800 10 0 5 35 0 0\ncpu0 50 0 25 400 5 0 2 18 0 0\ncpu1 50 0 25 400 5 0 3 17 0 0\nintr 1";
        assert_eq!(stat_ticks(stat, "cpu"), (35, 1000));
        assert_eq!(stat_ticks(stat, "cpu1"), (17, 500));
        assert_eq!(stat_ticks(stat, "cpu7"), (0, 0));
    }

    #[test]
    fn the_preemption_model_comes_from_the_command_line_then_debugfs_then_the_build() {
        let dynamic = "#1 SMP PREEMPT_DYNAMIC Tue Jan  1 00:00:00 UTC 1980";
        let none = preemption("console=ttyS0 preempt=none ro", "", dynamic);
        assert!(none.starts_with("none: a real-time task waits"), "{none}");
        assert!(none.ends_with("(kernel command line)"), "{none}");
        let full = preemption("ro", "none voluntary (full) lazy", dynamic);
        assert!(
            full.starts_with("full: a real-time task preempts"),
            "{full}"
        );
        assert!(preemption("ro", "", dynamic).contains("not readable"));
        assert!(preemption("", "", "#1 SMP PREEMPT_RT").starts_with("PREEMPT_RT"));
    }
}

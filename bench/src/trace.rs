//! The kernel's own account of every late wake-up of a periodic thread, from tracefs
//! (issue 11, SPEC §14: every stall over 5 ms is attributed by tracing).
//!
//! A [`Capture`] makes a tracefs instance of its own (so it never disturbs another
//! user of the global buffer), traces only the measured thread's CPU on the
//! `CLOCK_MONOTONIC` trace clock, and enables `sched_switch`, `sched_wakeup`, the
//! hard and soft interrupt handlers, the local timer interrupt and `hrtimer_start`. A
//! reader thread on another CPU streams `trace_pipe` and keeps the last
//! [`WINDOW_NS`] of events. The measured thread's `clock_nanosleep(TIMER_ABSTIME)`
//! arms an hrtimer (`hrtimer_start … function=hrtimer_wakeup … mode=ABS`) whose
//! `expires` is its deadline on the same clock; the `sched_switch` that puts the
//! thread back on the CPU is its wake-up. So the lateness of every wake-up is known
//! from the kernel alone, for hapticd's loop and for cyclictest alike, and the daemon
//! needs no channel of its own: its tick makes no extra system call.
//!
//! A wake-up later than the threshold is a [`Stall`]; its verdict comes from what the
//! CPU did between the deadline and the switch: if tasks other than the measured one
//! (once it was woken), or interrupt handlers, held it for a fifth of the gap or more,
//! the stall is the guest's
//! ("ours", naming them); if the CPU was idle and the trace is silent, no runnable
//! competitor existed and the vCPU itself was not running ("the VM").

use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use std::collections::VecDeque;
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// How much of the trace before a late wake-up is kept (ns): the longest stall that
/// can be attributed in full.
pub const WINDOW_NS: u64 = 200_000_000;

/// The events a capture enables (tracefs `events/<system>/<event>`); the ones this
/// kernel lacks are left out and named in [`TraceReport::missing_events`].
pub const EVENTS: [&str; 9] = [
    "sched/sched_switch",
    "sched/sched_wakeup",
    "irq/irq_handler_entry",
    "irq/irq_handler_exit",
    "irq/softirq_entry",
    "irq/softirq_exit",
    "irq_vectors/local_timer_entry",
    "irq_vectors/local_timer_exit",
    "timer/hrtimer_start",
];

/// Where tracefs is, mounting it at `/sys/kernel/tracing` if it is not mounted yet.
pub fn tracefs() -> Result<PathBuf> {
    for dir in ["/sys/kernel/tracing", "/sys/kernel/debug/tracing"] {
        if Path::new(dir).join("instances").is_dir() {
            return Ok(PathBuf::from(dir));
        }
    }
    let target = c"/sys/kernel/tracing";
    // SAFETY: plain FFI with NUL-terminated constant strings and no data.
    let rc = unsafe {
        libc::mount(
            c"nodev".as_ptr(),
            target.as_ptr(),
            c"tracefs".as_ptr(),
            0,
            std::ptr::null(),
        )
    };
    if rc != 0 {
        bail!(
            "tracefs is not mounted and mounting it at /sys/kernel/tracing failed: {} (needs root)",
            std::io::Error::last_os_error()
        );
    }
    if Path::new("/sys/kernel/tracing/instances").is_dir() {
        Ok(PathBuf::from("/sys/kernel/tracing"))
    } else {
        bail!("tracefs mounted at /sys/kernel/tracing has no instances/")
    }
}

/// One parsed trace line.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Time stamp on the trace clock (`mono`: CLOCK_MONOTONIC), ns (µs resolution).
    pub ts_ns: u64,
    /// The task that was current when the event was recorded.
    pub comm: String,
    /// Its pid (thread id).
    pub pid: i32,
    /// What happened.
    pub kind: Kind,
    /// The line as the kernel wrote it.
    pub line: String,
}

/// The events a stall's verdict uses.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// `sched_switch`: `next` now runs.
    Switch {
        /// The task switched out.
        prev_comm: String,
        /// Its pid.
        prev_pid: i32,
        /// The task switched in.
        next_comm: String,
        /// Its pid (0: the idle task).
        next_pid: i32,
    },
    /// `sched_wakeup` of `pid`.
    Wakeup {
        /// The task woken.
        comm: String,
        /// Its pid.
        pid: i32,
    },
    /// `hrtimer_start` of a sleep's timer (`function=hrtimer_wakeup`).
    SleepTimer {
        /// The absolute expiry (ns, the timer's clock).
        expires_ns: u64,
        /// Whether it was armed as absolute (`mode=ABS…`).
        absolute: bool,
    },
    /// Entry into an interrupt handler, hard or soft (`name`), or the local timer.
    IrqEntry {
        /// The handler's name (`irq 11 virtio0`, `softirq TIMER`, `local timer`).
        name: String,
    },
    /// Exit of the handler entered last.
    IrqExit,
    /// Anything else.
    Other,
}

fn after<'a>(s: &'a str, key: &str) -> Option<&'a str> {
    let at = s.find(key)? + key.len();
    Some(&s[at..])
}

fn word<'a>(s: &'a str, key: &str) -> Option<&'a str> {
    after(s, key).map(|r| r.split_whitespace().next().unwrap_or(""))
}

fn num<T: std::str::FromStr>(s: &str, key: &str) -> Option<T> {
    word(s, key)?.parse().ok()
}

/// Parses one line of `trace_pipe` in the default text format:
/// `  comm-pid  [cpu] flags  secs.usecs: event: fields`. `None` for what is not an
/// event line (a lost-events notice, a comment).
pub fn parse(line: &str) -> Option<Event> {
    let open = line.find(" [")?;
    let task = line[..open].trim();
    let (comm, pid) = task.rsplit_once('-')?;
    let pid: i32 = pid.parse().ok()?;
    let close = open + line[open..].find(']')?;
    let rest = &line[close + 1..];
    let (head, tail) = rest.split_once(": ")?;
    let stamp = head.split_whitespace().last()?;
    let (secs, frac) = stamp.split_once('.')?;
    let frac_ns: u64 = format!("{frac:0<9}").get(..9)?.parse().ok()?;
    let ts_ns = secs.parse::<u64>().ok()? * 1_000_000_000 + frac_ns;
    let (event, fields) = tail
        .split_once(": ")
        .unwrap_or((tail.trim_end_matches(':'), ""));
    let kind = match event {
        "sched_switch" => Kind::Switch {
            prev_comm: after(fields, "prev_comm=")?
                .split(" prev_pid=")
                .next()?
                .to_owned(),
            prev_pid: num(fields, "prev_pid=")?,
            next_comm: after(fields, "next_comm=")?
                .split(" next_pid=")
                .next()?
                .to_owned(),
            next_pid: num(fields, "next_pid=")?,
        },
        "sched_wakeup" => Kind::Wakeup {
            comm: after(fields, "comm=")?.split(" pid=").next()?.to_owned(),
            pid: num(fields, " pid=")?,
        },
        "hrtimer_start" if word(fields, "function=") == Some("hrtimer_wakeup") => {
            Kind::SleepTimer {
                expires_ns: num(fields, "expires=")?,
                absolute: word(fields, "mode=").is_some_and(|m| m.starts_with("ABS")),
            }
        }
        "irq_handler_entry" => Kind::IrqEntry {
            name: format!(
                "irq {} {}",
                word(fields, "irq=").unwrap_or("?"),
                word(fields, "name=").unwrap_or("?")
            ),
        },
        "softirq_entry" => Kind::IrqEntry {
            name: format!(
                "softirq {}",
                word(fields, "action=").unwrap_or("?").trim_end_matches(']')
            ),
        },
        "local_timer_entry" => Kind::IrqEntry {
            name: "local timer".into(),
        },
        "irq_handler_exit" | "softirq_exit" | "local_timer_exit" => Kind::IrqExit,
        _ => Kind::Other,
    };
    Some(Event {
        ts_ns,
        comm: comm.to_owned(),
        pid,
        kind,
        line: line.to_owned(),
    })
}

/// Whose a stall is.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// No runnable competitor held the CPU: it was idle, and the vCPU was not running
    /// (the trace is silent), or the timer reached the guest late.
    Vm {
        /// The longest silence of the trace inside the gap (ns).
        silence_ns: u64,
    },
    /// Something in the guest held the CPU: the tasks and handlers, with their time.
    Ours {
        /// What ran, the longest first: `(name, ns)`.
        ran: Vec<(String, u64)>,
    },
}

impl Verdict {
    /// Whether the stall is the guest's own.
    pub fn is_ours(&self) -> bool {
        matches!(self, Verdict::Ours { .. })
    }
}

/// One wake-up later than the threshold, and what the CPU did meanwhile.
#[derive(Debug, Clone, PartialEq)]
pub struct Stall {
    /// The measured thread.
    pub comm: String,
    /// Its thread id.
    pub pid: i32,
    /// Its deadline (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When its timer woke it (`sched_wakeup`), if seen.
    pub woken_ns: Option<u64>,
    /// When it was switched in.
    pub running_ns: u64,
    /// The verdict.
    pub verdict: Verdict,
    /// The task on the CPU at the deadline.
    pub on_cpu_at_deadline: String,
    /// The trace from 2 ms before the deadline to the switch, as the kernel wrote it.
    pub lines: Vec<String>,
}

impl Stall {
    /// Switched in − deadline (ns).
    pub fn late_ns(&self) -> u64 {
        self.running_ns.saturating_sub(self.deadline_ns)
    }

    /// One line for the notes.
    pub fn describe(&self) -> String {
        let ms = |ns: u64| ns as f64 / 1e6;
        let wake = match self.woken_ns {
            Some(w) => format!(
                "timer fired {:.2} ms after the deadline, switched in {:.2} ms after that",
                ms(w.saturating_sub(self.deadline_ns)),
                ms(self.running_ns.saturating_sub(w))
            ),
            None => "no wake-up seen".into(),
        };
        let verdict = match &self.verdict {
            Verdict::Vm { silence_ns } => format!(
                "**the VM**: no runnable competitor, the vCPU was not running or its timer \
                 reached the guest late (on the CPU at the deadline: {}; the trace silent for \
                 {:.2} ms)",
                self.on_cpu_at_deadline,
                ms(*silence_ns)
            ),
            Verdict::Ours { ran } => format!(
                "**ours**: {}",
                ran.iter()
                    .take(4)
                    .map(|(n, t)| format!("{n} ran {:.2} ms", ms(*t)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        format!(
            "{} ({}) {:.2} ms late at {:.6} s: {wake}; {verdict}",
            self.comm,
            self.pid,
            ms(self.late_ns()),
            self.deadline_ns as f64 / 1e9
        )
    }
}

/// The verdict for a wake-up of `pid` due at `deadline_ns`, switched in at
/// `running_ns`, from the CPU's `events` (oldest first; those before the deadline
/// tell who held the CPU at it). Held means: the competitors' and handlers' time in
/// the gap is at least a fifth of it. A task counts only once the measured thread
/// was woken: before that, its timer had not reached the guest, and no task of a
/// lower priority can hold back a SCHED_FIFO thread's timer interrupt, so a task
/// that merely ran then (as the idle task would) is no competitor. Handlers count
/// all through the gap.
pub fn attribute(
    events: &[Event],
    pid: i32,
    comm: &str,
    deadline_ns: u64,
    running_ns: u64,
) -> Stall {
    let gap = running_ns.saturating_sub(deadline_ns).max(1);
    // Who was on the CPU at the deadline.
    let mut current: Option<(String, i32)> = None;
    // A handler entered before the deadline and still running at it counts too.
    let mut irq: Option<(String, u64)> = None;
    for e in events.iter().take_while(|e| e.ts_ns <= deadline_ns) {
        match &e.kind {
            Kind::Switch {
                next_comm,
                next_pid,
                ..
            } => current = Some((next_comm.clone(), *next_pid)),
            Kind::IrqEntry { name } => irq = Some((name.clone(), e.ts_ns)),
            Kind::IrqExit => irq = None,
            _ => {}
        }
    }
    let on_cpu_at_deadline =
        current
            .as_ref()
            .map_or("unknown (before the window)".into(), |(c, p)| {
                if *p == 0 {
                    "idle".into()
                } else {
                    format!("{c}:{p}")
                }
            });
    let mut ran: Vec<(String, u64)> = Vec::new();
    let mut add = |name: String, ns: u64| {
        if ns == 0 {
            return;
        }
        match ran.iter_mut().find(|(n, _)| *n == name) {
            Some(slot) => slot.1 += ns,
            None => ran.push((name, ns)),
        }
    };
    let mut since = deadline_ns;
    let mut woken_ns = None;
    let mut last = deadline_ns;
    let mut silence_ns = 0;
    let task_name = |c: &(String, i32)| format!("task {}:{}", c.0, c.1);
    for e in events
        .iter()
        .filter(|e| e.ts_ns > deadline_ns && e.ts_ns <= running_ns)
    {
        silence_ns = silence_ns.max(e.ts_ns.saturating_sub(last));
        last = e.ts_ns;
        match &e.kind {
            Kind::Switch {
                next_comm,
                next_pid,
                ..
            } => {
                if let Some(c) = &current
                    && c.1 != 0
                    && c.1 != pid
                    && woken_ns.is_some()
                {
                    add(task_name(c), e.ts_ns.saturating_sub(since));
                }
                current = Some((next_comm.clone(), *next_pid));
                since = e.ts_ns;
            }
            Kind::Wakeup { pid: p, .. } if *p == pid && woken_ns.is_none() => {
                woken_ns = Some(e.ts_ns);
                since = e.ts_ns;
            }
            Kind::IrqEntry { name } => irq = Some((name.clone(), e.ts_ns)),
            Kind::IrqExit => {
                if let Some((name, at)) = irq.take() {
                    add(name, e.ts_ns.saturating_sub(at.max(deadline_ns)));
                }
            }
            _ => {}
        }
    }
    silence_ns = silence_ns.max(running_ns.saturating_sub(last));
    if let Some(c) = &current
        && c.1 != 0
        && c.1 != pid
        && woken_ns.is_some()
    {
        add(task_name(c), running_ns.saturating_sub(since));
    }
    ran.sort_by_key(|r| std::cmp::Reverse(r.1));
    let held: u64 = ran.iter().map(|(_, t)| t).sum();
    let verdict = if held * 5 >= gap {
        Verdict::Ours { ran }
    } else {
        Verdict::Vm { silence_ns }
    };
    let lines = events
        .iter()
        .filter(|e| e.ts_ns + 2_000_000 >= deadline_ns && e.ts_ns <= running_ns)
        .map(|e| e.line.clone())
        .collect();
    Stall {
        comm: comm.to_owned(),
        pid,
        deadline_ns,
        woken_ns,
        running_ns,
        verdict,
        on_cpu_at_deadline,
        lines,
    }
}

/// What the reader found.
#[derive(Debug)]
pub struct TraceReport {
    /// The measured threads' wake-up lateness, switched in − deadline (ns).
    pub lateness: Histogram<u64>,
    /// Every wake-up later than the threshold, attributed.
    pub stalls: Vec<Stall>,
    /// Events of [`EVENTS`] this kernel does not have.
    pub missing_events: Vec<String>,
    /// Lines the reader could not parse, and lost-event notices.
    pub unparsed: u64,
}

/// The reader's state: the window and the measured threads' armed deadlines.
struct Tracker {
    targets: Vec<String>,
    threshold_ns: u64,
    window: VecDeque<Event>,
    armed: Vec<(i32, u64)>,
    lateness: Histogram<u64>,
    stalls: Vec<Stall>,
    unparsed: u64,
}

impl Tracker {
    fn new(targets: &[&str], threshold_ns: u64) -> Self {
        Self {
            targets: targets.iter().map(|s| (*s).to_owned()).collect(),
            threshold_ns,
            window: VecDeque::new(),
            armed: Vec::new(),
            lateness: crate::stats::histogram(),
            stalls: Vec::new(),
            unparsed: 0,
        }
    }

    fn line(&mut self, line: &str) {
        let Some(e) = parse(line) else {
            if !line.trim().is_empty() {
                self.unparsed += 1;
            }
            return;
        };
        while self
            .window
            .front()
            .is_some_and(|f| f.ts_ns + WINDOW_NS < e.ts_ns)
        {
            self.window.pop_front();
        }
        match &e.kind {
            Kind::SleepTimer {
                expires_ns,
                absolute: true,
            } if self.targets.contains(&e.comm) => {
                match self.armed.iter_mut().find(|(p, _)| *p == e.pid) {
                    Some(slot) => slot.1 = *expires_ns,
                    None => self.armed.push((e.pid, *expires_ns)),
                }
            }
            Kind::Switch { next_pid, .. } => {
                if let Some(i) = self.armed.iter().position(|(p, _)| p == next_pid) {
                    let (pid, deadline) = self.armed.swap_remove(i);
                    let late = e.ts_ns.saturating_sub(deadline);
                    crate::stats::record(&mut self.lateness, late);
                    if late > self.threshold_ns {
                        let comm = match &e.kind {
                            Kind::Switch { next_comm, .. } => next_comm.clone(),
                            _ => String::new(),
                        };
                        let events: Vec<Event> = self.window.iter().cloned().collect();
                        let mut stall = attribute(&events, pid, &comm, deadline, e.ts_ns);
                        stall.lines.push(e.line.clone());
                        self.stalls.push(stall);
                    }
                }
            }
            _ => {}
        }
        self.window.push_back(e);
    }
}

/// A running capture; [`Capture::finish`] stops it and reports.
pub struct Capture {
    instance: PathBuf,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<Tracker>>,
    missing_events: Vec<String>,
    shared_err: Arc<Mutex<Option<String>>>,
}

fn write(path: &Path, value: &str) -> Result<()> {
    std::fs::write(path, value).with_context(|| format!("write {value:?} to {}", path.display()))
}

impl Capture {
    /// Starts tracing CPU `cpu` for wake-ups of the threads named `targets`
    /// (their `comm`), keeping stalls over `threshold_ns`; the reader runs on
    /// `reader_cpu`.
    pub fn start(
        cpu: usize,
        reader_cpu: usize,
        targets: &[&str],
        threshold_ns: u64,
    ) -> Result<Self> {
        let root = tracefs()?;
        let instance = root
            .join("instances")
            .join(format!("hapticd-bench-{}", crate::scene::unique("")));
        std::fs::create_dir(&instance)
            .with_context(|| format!("make the tracefs instance {}", instance.display()))?;
        let mut capture = Self {
            instance: instance.clone(),
            stop: Arc::new(AtomicBool::new(false)),
            reader: None,
            missing_events: Vec::new(),
            shared_err: Arc::new(Mutex::new(None)),
        };
        write(&instance.join("trace_clock"), "mono")?;
        write(&instance.join("buffer_size_kb"), "8192")?;
        write(
            &instance.join("tracing_cpumask"),
            &format!("{:x}", 1u64 << cpu),
        )?;
        for ev in EVENTS {
            let enable = instance.join("events").join(ev).join("enable");
            if enable.exists() {
                write(&enable, "1")?;
            } else {
                capture.missing_events.push(ev.to_owned());
            }
        }
        let pipe = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(instance.join("trace_pipe"))
            .context("open trace_pipe")?;
        write(&instance.join("tracing_on"), "1")?;
        let mut tracker = Tracker::new(targets, threshold_ns);
        let stop = Arc::clone(&capture.stop);
        let err = Arc::clone(&capture.shared_err);
        capture.reader = Some(
            std::thread::Builder::new()
                .name("trace-reader".into())
                .spawn(move || {
                    // Off the traced CPU, so the reader is not what it measures.
                    let _ = hapticd::rt::pin_to_cpu(reader_cpu);
                    let mut pipe = pipe;
                    let mut buf = vec![0u8; 1 << 16];
                    let mut pending: Vec<u8> = Vec::new();
                    let mut stopping = false;
                    loop {
                        match pipe.read(&mut buf) {
                            Ok(0) if stopping => break,
                            Ok(0) => std::thread::sleep(Duration::from_millis(5)),
                            Ok(n) => {
                                pending.extend_from_slice(&buf[..n]);
                                let mut start = 0;
                                while let Some(nl) =
                                    pending[start..].iter().position(|&b| b == b'\n')
                                {
                                    let line = String::from_utf8_lossy(&pending[start..start + nl]);
                                    tracker.line(&line);
                                    start += nl + 1;
                                }
                                pending.drain(..start);
                                continue;
                            }
                            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                                // Drained: after a stop, one more look, then done.
                                if stopping {
                                    break;
                                }
                                std::thread::sleep(Duration::from_millis(5));
                            }
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => {
                                *err.lock().unwrap_or_else(PoisonError::into_inner) =
                                    Some(format!("read trace_pipe: {e}"));
                                break;
                            }
                        }
                        if stop.load(Ordering::Relaxed) {
                            stopping = true;
                        }
                    }
                    tracker
                })
                .context("start the trace reader")?,
        );
        Ok(capture)
    }

    /// Stops tracing, drains the pipe and reports.
    pub fn finish(mut self) -> Result<TraceReport> {
        let _ = write(&self.instance.join("tracing_on"), "0");
        self.stop.store(true, Ordering::Relaxed);
        let tracker = self
            .reader
            .take()
            .context("the capture was finished already")?
            .join()
            .map_err(|_| anyhow::anyhow!("the trace reader panicked"))?;
        if let Some(e) = self
            .shared_err
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
        {
            bail!(e);
        }
        Ok(TraceReport {
            lateness: tracker.lateness,
            stalls: tracker.stalls,
            missing_events: std::mem::take(&mut self.missing_events),
            unparsed: tracker.unparsed,
        })
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        let _ = std::fs::write(self.instance.join("tracing_on"), "0");
        self.stop.store(true, Ordering::Relaxed);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        // An instance is removed with its directory, once nothing holds its files.
        let _ = std::fs::remove_dir(&self.instance);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOOP: i32 = 4567;

    fn lines(text: &str) -> Vec<Event> {
        text.lines().filter_map(parse).collect()
    }

    #[test]
    fn parses_the_kernels_lines() {
        let e = parse(
            "    hapticd-loop-4567    [001] d..2.   123.456800: sched_switch: prev_comm=hapticd-loop \
             prev_pid=4567 prev_prio=19 prev_state=S ==> next_comm=Web Content next_pid=88 next_prio=120",
        )
        .unwrap();
        assert_eq!(e.ts_ns, 123_456_800_000);
        assert_eq!((e.comm.as_str(), e.pid), ("hapticd-loop", LOOP));
        assert_eq!(
            e.kind,
            Kind::Switch {
                prev_comm: "hapticd-loop".into(),
                prev_pid: LOOP,
                next_comm: "Web Content".into(),
                next_pid: 88
            }
        );
        let t = parse(
            "    hapticd-loop-4567    [001] d..1.   123.456790: hrtimer_start: hrtimer=00000000abcd \
             function=hrtimer_wakeup expires=123457000000 softexpires=123457000000 mode=ABS was_armed=0",
        )
        .unwrap();
        assert_eq!(
            t.kind,
            Kind::SleepTimer {
                expires_ns: 123_457_000_000,
                absolute: true
            }
        );
        let w = parse(
            "          <idle>-0       [001] d.h2.   123.457001: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001",
        )
        .unwrap();
        assert_eq!(
            w.kind,
            Kind::Wakeup {
                comm: "hapticd-loop".into(),
                pid: LOOP
            }
        );
        let s = parse("  stress-ng-9-9 [001] ..s1. 5.000001: softirq_entry: vec=1 [action=TIMER]")
            .unwrap();
        assert_eq!(
            s.kind,
            Kind::IrqEntry {
                name: "softirq TIMER".into()
            }
        );
        assert_eq!(parse("CPU:1 [LOST 42 EVENTS]"), None);
    }

    /// The loop sleeps to 10.000 s; `between` is what the CPU does until 10.007 s,
    /// when the loop is switched in, 7 ms late.
    fn stall_with(between: &str) -> Stall {
        let text = format!(
            "hapticd-loop-4567 [001] d..1. 9.999500: hrtimer_start: hrtimer=0000000001 function=hrtimer_wakeup expires=10000000000 softexpires=10000000000 mode=ABS was_armed=0\n\
             hapticd-loop-4567 [001] d..2. 9.999510: sched_switch: prev_comm=hapticd-loop prev_pid=4567 prev_prio=19 prev_state=S ==> next_comm=swapper/1 next_pid=0 next_prio=120\n\
             {between}\
             <idle>-0 [001] d..2. 10.007000: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=hapticd-loop next_pid=4567 next_prio=19\n"
        );
        let mut t = Tracker::new(&["hapticd-loop"], 5_000_000);
        for l in text.lines() {
            t.line(l.trim());
        }
        assert_eq!(t.lateness.len(), 1);
        assert_eq!(t.stalls.len(), 1, "one stall");
        t.stalls.remove(0)
    }

    #[test]
    fn a_silent_idle_cpu_is_the_vm() {
        let s = stall_with(
            "<idle>-0 [001] d.h2. 10.006900: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n",
        );
        assert_eq!(s.late_ns(), 7_000_000);
        assert_eq!(s.on_cpu_at_deadline, "idle");
        assert_eq!(s.woken_ns, Some(10_006_900_000));
        assert_eq!(
            s.verdict,
            Verdict::Vm {
                silence_ns: 6_900_000
            }
        );
        assert!(s.describe().contains("the VM"), "{}", s.describe());
        assert!(s.lines.len() >= 4);
    }

    #[test]
    fn a_competitor_on_the_cpu_is_ours_and_named() {
        let s = stall_with(
            "<idle>-0 [001] d..2. 9.999900: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=kworker/1:2 next_pid=77 next_prio=120\n\
             kworker/1:2-77 [001] d.h2. 10.000001: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             kworker/1:2-77 [001] d..2. 10.006500: sched_switch: prev_comm=kworker/1:2 prev_pid=77 prev_prio=120 prev_state=R ==> next_comm=swapper/1 next_pid=0 next_prio=120\n",
        );
        assert_eq!(s.on_cpu_at_deadline, "kworker/1:2:77");
        let Verdict::Ours { ran } = &s.verdict else {
            panic!("{:?}", s.verdict)
        };
        // From the wake-up (10.000001 s) to the switch away (10.0065 s).
        assert_eq!(ran[0], ("task kworker/1:2:77".into(), 6_499_000));
        assert!(s.describe().contains("ours"), "{}", s.describe());
    }

    #[test]
    fn a_task_that_ran_while_the_timer_was_late_is_not_the_cause() {
        // The timer reaches the guest 6.9 ms late; a compiler ran meanwhile, and the
        // loop is switched in at once after the wake-up.
        let s = stall_with(
            "<idle>-0 [001] d..2. 9.999900: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=rustc next_pid=99 next_prio=120\n\
             rustc-99 [001] d.h2. 10.006900: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             rustc-99 [001] d..2. 10.006950: sched_switch: prev_comm=rustc prev_pid=99 prev_prio=120 prev_state=R ==> next_comm=swapper/1 next_pid=0 next_prio=120\n",
        );
        assert_eq!(s.on_cpu_at_deadline, "rustc:99");
        assert!(matches!(s.verdict, Verdict::Vm { .. }), "{:?}", s.verdict);
    }

    #[test]
    fn a_long_interrupt_handler_is_ours() {
        let s = stall_with(
            "<idle>-0 [001] d.h1. 10.000100: irq_handler_entry: irq=11 name=virtio0\n\
             <idle>-0 [001] d.h1. 10.006100: irq_handler_exit: irq=11 ret=handled\n",
        );
        let Verdict::Ours { ran } = &s.verdict else {
            panic!("{:?}", s.verdict)
        };
        assert_eq!(ran[0], ("irq 11 virtio0".into(), 6_000_000));
    }

    #[test]
    fn an_on_time_wake_up_is_counted_not_a_stall() {
        let mut t = Tracker::new(&["cyclictest"], 5_000_000);
        for l in lines(
            "cyclictest-9 [001] d..1. 1.000000: hrtimer_start: hrtimer=01 function=hrtimer_wakeup expires=1001000000 softexpires=1001000000 mode=ABS was_armed=0\n\
             <idle>-0 [001] d..2. 1.001060: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=cyclictest next_pid=9 next_prio=19\n\
             other-5 [001] d..1. 1.001100: hrtimer_start: hrtimer=02 function=hrtimer_wakeup expires=1001000000 softexpires=1001000000 mode=ABS was_armed=0\n",
        ) {
            t.line(&l.line);
        }
        assert_eq!(t.lateness.len(), 1);
        assert!((t.lateness.max() as i64 - 60_000).abs() < 100);
        assert!(t.stalls.is_empty());
        assert!(t.armed.is_empty(), "another task's timer is not watched");
    }
}

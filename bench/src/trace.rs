//! The kernel's own account of every late wake-up of a periodic thread, from tracefs
//! (issue 11, SPEC §14: every stall over 5 ms is attributed by tracing).
//!
//! A [`Capture`] makes a tracefs instance of its own (so it never disturbs another
//! user of the global buffer), traces only the measured thread's CPU on the
//! `CLOCK_MONOTONIC` trace clock with every event's thread group id (`record-tgid`),
//! and enables `sched_switch`, `sched_wakeup`, the hard and soft interrupt handlers,
//! the x86 interrupt vectors (local timer, irq_work, IPIs) and `hrtimer_start`. A
//! reader thread on another CPU streams `trace_pipe` and keeps the last
//! [`WINDOW_NS`] of events; a sampler beside it reads the traced CPU's steal counter
//! from `/proc/stat`. The measured thread's `clock_nanosleep(TIMER_ABSTIME)` arms an
//! hrtimer (`hrtimer_start … function=hrtimer_wakeup … mode=ABS`) whose `expires` is
//! its deadline on the same clock; the `sched_switch` that puts the thread back on
//! the CPU is its wake-up. So the lateness of every wake-up is known from the kernel
//! alone, for hapticd's loop and for cyclictest alike, and the daemon needs no channel
//! of its own: its tick makes no extra system call. Only the process under test
//! counts: a thread of the same name in another process (another daemon on the
//! machine) is left out by its thread group id.
//!
//! A wake-up later than the threshold is a [`Stall`]. Its gap (deadline to switch-in)
//! is split into who held the CPU ([`Span`]s) and its [`Class`] is:
//! - the [`Class::Vm`]'s when the guest held the CPU for less than a fifth of the gap:
//!   the CPU was idle and the trace silent (no runnable competitor, the vCPU was not
//!   running, or its timer reached the guest late), or an interrupt handler ran
//!   longer than [`HANDLER_VM_NS`]. Linux handlers run for microseconds; one that
//!   spans milliseconds on an otherwise idle vCPU is the vCPU taken away inside it
//!   (steal when the host preempted the vCPU's thread, or the host's own handling of
//!   an exit, which steal does not count), so its time is the hypervisor's. The
//!   steal counter read around the stall corroborates: it is kept with every stall
//!   ([`Stall::steal_ticks`]), but `/proc/stat` counts steal in clock ticks of 10 ms,
//!   so a 5 ms stall may leave it unmoved and it cannot decide a verdict alone;
//! - else the class of whoever held the CPU longest: [`Class::Ours`] for any thread
//!   of the process under test, [`Class::Harness`] for the benchmark's own threads,
//!   [`Class::Other`] for any other task and for interrupt handlers up to
//!   [`HANDLER_VM_NS`] (the guest kernel's own work). A task counts from the measured
//!   thread's wake-up on (before it, the timer had not reached the guest, and no task
//!   of a lower priority holds back a SCHED_FIFO thread's timer interrupt), less the
//!   handlers that interrupted it; handlers count all through the gap.

use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use std::collections::{HashMap, VecDeque};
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

/// An interrupt or softirq handler that runs longer than this (ns), from its entry to
/// its exit less the handlers nested in it, is the hypervisor's time: Linux handlers
/// run in microseconds, so a millisecond inside one is the vCPU not running.
pub const HANDLER_VM_NS: u64 = 1_000_000;

/// The steal read around a stall: from this long before its deadline (ns)…
pub const STEAL_BEFORE_NS: u64 = 4_000_000;

/// …to this long after its switch-in (ns): the guest charges steal at its CPU's next
/// tick (4 ms apart at HZ=250) or on leaving idle, so a stall's steal shows up a
/// little after it.
pub const STEAL_AFTER_NS: u64 = 12_000_000;

/// How often the sampler reads `/proc/stat`.
const STEAL_PERIOD: Duration = Duration::from_millis(2);

/// The events a capture enables (tracefs `events/<system>/<event>`); the ones this
/// kernel lacks are left out and named in [`TraceReport::missing_events`].
pub const EVENTS: [&str; 17] = [
    "sched/sched_switch",
    "sched/sched_wakeup",
    "irq/irq_handler_entry",
    "irq/irq_handler_exit",
    "irq/softirq_entry",
    "irq/softirq_exit",
    "irq_vectors/local_timer_entry",
    "irq_vectors/local_timer_exit",
    "irq_vectors/irq_work_entry",
    "irq_vectors/irq_work_exit",
    "irq_vectors/reschedule_entry",
    "irq_vectors/reschedule_exit",
    "irq_vectors/call_function_entry",
    "irq_vectors/call_function_exit",
    "irq_vectors/call_function_single_entry",
    "irq_vectors/call_function_single_exit",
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
    /// Its thread group id (the process), when `record-tgid` recorded it.
    pub tgid: Option<i32>,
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
    /// Entry into an interrupt handler, hard or soft (`name`), or an interrupt vector.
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
/// `  comm-pid  [cpu] flags  secs.usecs: event: fields`, or with `record-tgid`
/// `  comm-pid  (  tgid) [cpu] …` (`(-------)` when the tgid is not known). `None` for
/// what is not an event line (a lost-events notice, a comment).
pub fn parse(line: &str) -> Option<Event> {
    let open = line.find(" [")?;
    let task = line[..open].trim();
    let (task, tgid) = match task.strip_suffix(')').and_then(|t| t.rsplit_once('(')) {
        Some((t, g)) => (t.trim_end(), g.trim().parse::<i32>().ok()),
        None => (task, None),
    };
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
    let vector = |name: &str| Kind::IrqEntry { name: name.into() };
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
        "local_timer_entry" => vector("local timer"),
        "irq_work_entry" => vector("irq_work"),
        "reschedule_entry" => vector("reschedule IPI"),
        "call_function_entry" => vector("call function IPI"),
        "call_function_single_entry" => vector("call function single IPI"),
        "irq_handler_exit"
        | "softirq_exit"
        | "local_timer_exit"
        | "irq_work_exit"
        | "reschedule_exit"
        | "call_function_exit"
        | "call_function_single_exit" => Kind::IrqExit,
        _ => Kind::Other,
    };
    Some(Event {
        ts_ns,
        comm: comm.to_owned(),
        pid,
        tgid,
        kind,
        line: line.to_owned(),
    })
}

/// Whose a stall, or a stretch of one, is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Class {
    /// The hypervisor's: the vCPU was not running (idle and silent, or inside an
    /// interrupt handler that ran for milliseconds).
    Vm,
    /// A thread of the process under test.
    Ours,
    /// A thread of the benchmark itself (its pty feeder, twist publisher, readers).
    Harness,
    /// Any other task of the guest, or a short interrupt handler (its kernel's work).
    Other,
}

impl Class {
    /// Every class, in the order the report lists them.
    pub const ALL: [Class; 4] = [Class::Vm, Class::Ours, Class::Harness, Class::Other];

    /// As the report names it.
    pub fn name(self) -> &'static str {
        match self {
            Class::Vm => "the VM",
            Class::Ours => "ours",
            Class::Harness => "harness",
            Class::Other => "other",
        }
    }
}

/// What held the CPU for a stretch of a stall's gap.
#[derive(Debug, Clone, PartialEq)]
pub enum Holder {
    /// A task, from the measured thread's wake-up on, less the handlers inside.
    Task {
        /// Its name.
        comm: String,
        /// Its thread id.
        pid: i32,
        /// Its process, when the trace recorded it.
        tgid: Option<i32>,
    },
    /// One run of an interrupt handler.
    Handler {
        /// Its name.
        name: String,
        /// Its whole run, entry to exit less the handlers nested in it (ns); the
        /// span's own `ns` is the part inside the gap.
        run_ns: u64,
    },
}

/// One holder's time inside a stall's gap.
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    /// Who.
    pub holder: Holder,
    /// How long, inside the gap (ns).
    pub ns: u64,
}

/// The processes a stall's holders are told apart by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Owners {
    /// The process under test (the measured thread's tgid), when known.
    pub measured: Option<i32>,
    /// The measured thread itself.
    pub measured_pid: i32,
    /// The benchmark's own process.
    pub harness: i32,
}

impl Owners {
    /// The class of one span.
    pub fn class_of(&self, span: &Span) -> Class {
        match &span.holder {
            Holder::Handler { run_ns, .. } if *run_ns > HANDLER_VM_NS => Class::Vm,
            Holder::Handler { .. } => Class::Other,
            Holder::Task { pid, .. } if *pid == self.measured_pid => Class::Ours,
            Holder::Task { tgid: Some(t), .. } if Some(*t) == self.measured => Class::Ours,
            Holder::Task { tgid: Some(t), .. } if *t == self.harness => Class::Harness,
            Holder::Task { .. } => Class::Other,
        }
    }
}

/// One wake-up later than the threshold, and what the CPU did meanwhile.
#[derive(Debug, Clone, PartialEq)]
pub struct Stall {
    /// The measured thread.
    pub comm: String,
    /// Its thread id.
    pub pid: i32,
    /// Its process, when the trace recorded it.
    pub tgid: Option<i32>,
    /// Its deadline (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When its timer woke it (`sched_wakeup`), if seen.
    pub woken_ns: Option<u64>,
    /// When it was switched in.
    pub running_ns: u64,
    /// Whose it is.
    pub class: Class,
    /// Who held the CPU in the gap, each with its class, the longest first.
    pub spans: Vec<(Class, Span)>,
    /// The longest silence of the trace inside the gap (ns).
    pub silence_ns: u64,
    /// How far the CPU's steal counter (`/proc/stat`, clock ticks) moved from
    /// [`STEAL_BEFORE_NS`] before the deadline to [`STEAL_AFTER_NS`] after the
    /// switch-in; `None` where it was not read.
    pub steal_ticks: Option<u64>,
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

    /// The time of the gap the spans of `class` held (ns).
    pub fn held_ns(&self, class: Class) -> u64 {
        self.spans
            .iter()
            .filter(|(c, _)| *c == class)
            .map(|(_, s)| s.ns)
            .sum()
    }

    /// Whether the steal counter moved around the stall.
    pub fn steal_moved(&self) -> bool {
        self.steal_ticks.is_some_and(|t| t > 0)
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
        let long_handler = self
            .spans
            .iter()
            .filter(|(c, _)| *c == Class::Vm)
            .map(|(_, s)| s.ns)
            .max();
        let why = match (self.class, long_handler) {
            (Class::Vm, Some(h)) => format!(
                "an interrupt handler held the CPU {:.2} ms, longer than {:.0} ms: the vCPU \
                 was not running inside it",
                ms(h),
                ms(HANDLER_VM_NS)
            ),
            (Class::Vm, None) => format!(
                "no runnable competitor, the vCPU was not running or its timer reached the \
                 guest late (on the CPU at the deadline: {}; the trace silent for {:.2} ms)",
                self.on_cpu_at_deadline,
                ms(self.silence_ns)
            ),
            (c, _) => format!(
                "{} held the CPU {:.2} ms of the {:.2} ms gap",
                c.name(),
                ms(self.held_ns(c)),
                ms(self.late_ns())
            ),
        };
        let held = self
            .spans
            .iter()
            .take(4)
            .map(|(c, s)| {
                let who = match &s.holder {
                    Holder::Task { comm, pid, .. } => format!("task {comm}:{pid}"),
                    Holder::Handler { name, .. } => name.clone(),
                };
                format!("{who} ({}) {:.2} ms", c.name(), ms(s.ns))
            })
            .collect::<Vec<_>>();
        let held = if held.is_empty() {
            String::new()
        } else {
            format!("; held: {}", held.join(", "))
        };
        let steal = match self.steal_ticks {
            Some(t) => format!(
                "; steal +{t} tick{} of {:.0} ms from {:.0} ms before the deadline to {:.0} ms \
                 after the switch-in",
                if t == 1 { "" } else { "s" },
                crate::machine::ms_per_tick(),
                ms(STEAL_BEFORE_NS),
                ms(STEAL_AFTER_NS)
            ),
            None => "; steal not read".into(),
        };
        format!(
            "{} ({}) {:.2} ms late at {:.6} s: {wake}; **{}**: {why}{held}{steal}",
            self.comm,
            self.pid,
            ms(self.late_ns()),
            self.deadline_ns as f64 / 1e9,
            self.class.name()
        )
    }
}

/// The thread whose wake-up is attributed.
#[derive(Debug, Clone, Copy)]
pub struct Measured<'a> {
    /// Its name.
    pub comm: &'a str,
    /// Its thread id.
    pub pid: i32,
    /// Its process, when known.
    pub tgid: Option<i32>,
}

/// A handler being run: its name, entry, and the time of handlers nested in it.
struct Open {
    name: String,
    at: u64,
    nested_ns: u64,
}

/// The stall of `m`'s wake-up due at `deadline_ns`, switched in at `running_ns`, from
/// the CPU's `events` (oldest first; those before the deadline tell who held the CPU
/// at it), with the tasks' processes from `tgids` (pid → tgid) and the benchmark's
/// own process `harness`. The rule is the module's: the guest held the CPU when its
/// tasks' and short handlers' time in the gap is at least a fifth of it, and the
/// stall is then the class that held it longest; else it is the VM's.
pub fn attribute(
    events: &[Event],
    m: Measured<'_>,
    tgids: &HashMap<i32, i32>,
    harness: i32,
    deadline_ns: u64,
    running_ns: u64,
) -> Stall {
    let gap = running_ns.saturating_sub(deadline_ns).max(1);
    let owners = Owners {
        measured: m.tgid,
        measured_pid: m.pid,
        harness,
    };
    // Who was on the CPU at the deadline, and the handlers running at it.
    let mut current: Option<(String, i32)> = None;
    let mut irqs: Vec<Open> = Vec::new();
    let mut spans: Vec<Span> = Vec::new();
    // Handler time since `since` (subtracted from the current task's).
    let mut irq_since_ns = 0;
    let close_irq = |irqs: &mut Vec<Open>, at: u64, since: u64, spans: &mut Vec<Span>| {
        let Some(o) = irqs.pop() else { return 0 };
        let whole = at.saturating_sub(o.at);
        let run_ns = whole.saturating_sub(o.nested_ns);
        if let Some(parent) = irqs.last_mut() {
            parent.nested_ns += whole;
        }
        // The part inside the gap, less the nested handlers (their own spans).
        let inside = at
            .saturating_sub(o.at.max(deadline_ns))
            .saturating_sub(o.nested_ns);
        if inside > 0 && at > deadline_ns {
            spans.push(Span {
                holder: Holder::Handler {
                    name: o.name,
                    run_ns,
                },
                ns: inside,
            });
        }
        // Only the outermost handler's time after `since` is the task's loss.
        if irqs.is_empty() {
            at.saturating_sub(o.at.max(since))
        } else {
            0
        }
    };
    for e in events.iter().take_while(|e| e.ts_ns <= deadline_ns) {
        match &e.kind {
            Kind::Switch {
                next_comm,
                next_pid,
                ..
            } => {
                current = Some((next_comm.clone(), *next_pid));
                // A switch is never inside a handler: a lost exit ends here.
                irqs.clear();
            }
            Kind::IrqEntry { name } => irqs.push(Open {
                name: name.clone(),
                at: e.ts_ns,
                nested_ns: 0,
            }),
            Kind::IrqExit => {
                close_irq(&mut irqs, e.ts_ns, deadline_ns, &mut spans);
            }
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
    let mut since = deadline_ns;
    let mut woken_ns = None;
    let mut last = deadline_ns;
    let mut silence_ns = 0;
    let task_span = |c: &(String, i32), ns: u64| Span {
        holder: Holder::Task {
            comm: c.0.clone(),
            pid: c.1,
            tgid: tgids.get(&c.1).copied(),
        },
        ns,
    };
    let counts =
        |c: &(String, i32), woken: Option<u64>| c.1 != 0 && c.1 != m.pid && woken.is_some();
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
                irqs.clear();
                if let Some(c) = &current
                    && counts(c, woken_ns)
                {
                    let ns = e.ts_ns.saturating_sub(since).saturating_sub(irq_since_ns);
                    if ns > 0 {
                        spans.push(task_span(c, ns));
                    }
                }
                current = Some((next_comm.clone(), *next_pid));
                since = e.ts_ns;
                irq_since_ns = 0;
            }
            Kind::Wakeup { pid: p, .. } if *p == m.pid && woken_ns.is_none() => {
                woken_ns = Some(e.ts_ns);
                since = e.ts_ns;
                irq_since_ns = 0;
            }
            Kind::IrqEntry { name } => irqs.push(Open {
                name: name.clone(),
                at: e.ts_ns,
                nested_ns: 0,
            }),
            Kind::IrqExit => {
                irq_since_ns += close_irq(&mut irqs, e.ts_ns, since, &mut spans);
            }
            _ => {}
        }
    }
    silence_ns = silence_ns.max(running_ns.saturating_sub(last));
    if let Some(c) = &current
        && counts(c, woken_ns)
    {
        let ns = running_ns
            .saturating_sub(since)
            .saturating_sub(irq_since_ns);
        if ns > 0 {
            spans.push(task_span(c, ns));
        }
    }
    let mut spans: Vec<(Class, Span)> = spans
        .into_iter()
        .map(|s| (owners.class_of(&s), s))
        .collect();
    spans.sort_by_key(|(_, s)| std::cmp::Reverse(s.ns));
    let held = |class: Class| -> u64 {
        spans
            .iter()
            .filter(|(c, _)| *c == class)
            .map(|(_, s)| s.ns)
            .sum()
    };
    let guest = [Class::Ours, Class::Harness, Class::Other];
    let guest_ns: u64 = guest.iter().map(|c| held(*c)).sum();
    let class = if guest_ns * 5 >= gap {
        // The longest holder; on a tie, the first of ours, harness, other.
        guest
            .iter()
            .copied()
            .rev()
            .max_by_key(|c| held(*c))
            .unwrap_or(Class::Other)
    } else {
        Class::Vm
    };
    let lines = events
        .iter()
        .filter(|e| e.ts_ns + 2_000_000 >= deadline_ns && e.ts_ns <= running_ns)
        .map(|e| e.line.clone())
        .collect();
    Stall {
        comm: m.comm.to_owned(),
        pid: m.pid,
        tgid: m.tgid,
        deadline_ns,
        woken_ns,
        running_ns,
        class,
        spans,
        silence_ns,
        steal_ticks: None,
        on_cpu_at_deadline,
        lines,
    }
}

/// The traced CPU's steal counter over time: `(CLOCK_MONOTONIC ns, ticks)` at every
/// change, from the first reading to the last.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StealSeries {
    changes: Vec<(u64, u64)>,
    last_ns: u64,
}

impl StealSeries {
    /// Takes one reading.
    pub fn sample(&mut self, at_ns: u64, ticks: u64) {
        if self.changes.last().is_none_or(|&(_, t)| t != ticks) {
            self.changes.push((at_ns, ticks));
        }
        self.last_ns = self.last_ns.max(at_ns);
    }

    /// The counter's advance from `from_ns` to `to_ns`: the last reading at or before
    /// each. `None` unless readings cover both.
    pub fn advance(&self, from_ns: u64, to_ns: u64) -> Option<u64> {
        let first = self.changes.first()?.0;
        if from_ns < first || to_ns > self.last_ns {
            return None;
        }
        let at = |t: u64| {
            self.changes
                .iter()
                .take_while(|(ts, _)| *ts <= t)
                .last()
                .map(|(_, v)| *v)
        };
        Some(at(to_ns)?.saturating_sub(at(from_ns)?))
    }
}

/// What the reader found.
#[derive(Debug)]
pub struct TraceReport {
    /// The measured thread's wake-up lateness, switched in − deadline (ns), in the
    /// process under test.
    pub lateness: Histogram<u64>,
    /// Every wake-up of the process under test later than the threshold, attributed.
    pub stalls: Vec<Stall>,
    /// Wake-ups of threads of the same name in other processes, left out.
    pub others_left_out: u64,
    /// Events of [`EVENTS`] this kernel does not have.
    pub missing_events: Vec<String>,
    /// Lines the reader could not parse, and lost-event notices.
    pub unparsed: u64,
    /// Whether the traced CPU's steal counter was read.
    pub steal_read: bool,
}

/// The reader's state: the window and the measured threads' armed deadlines.
struct Tracker {
    targets: Vec<String>,
    threshold_ns: u64,
    harness: i32,
    window: VecDeque<Event>,
    /// pid → tgid of every task the trace showed with its tgid.
    tgids: HashMap<i32, i32>,
    /// `(pid, deadline)` of the measured threads' sleeps.
    armed: Vec<(i32, u64)>,
    /// Lateness by the measured thread's process (`None`: not recorded).
    lateness: HashMap<Option<i32>, Histogram<u64>>,
    stalls: Vec<Stall>,
    unparsed: u64,
}

impl Tracker {
    fn new(targets: &[&str], threshold_ns: u64, harness: i32) -> Self {
        Self {
            targets: targets.iter().map(|s| (*s).to_owned()).collect(),
            threshold_ns,
            harness,
            window: VecDeque::new(),
            tgids: HashMap::new(),
            armed: Vec::new(),
            lateness: HashMap::new(),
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
        if let Some(t) = e.tgid {
            self.tgids.insert(e.pid, t);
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
            Kind::Switch {
                next_pid,
                next_comm,
                ..
            } => {
                if let Some(i) = self.armed.iter().position(|(p, _)| p == next_pid) {
                    let (pid, deadline) = self.armed.swap_remove(i);
                    let tgid = self.tgids.get(&pid).copied();
                    let late = e.ts_ns.saturating_sub(deadline);
                    crate::stats::record(
                        self.lateness
                            .entry(tgid)
                            .or_insert_with(crate::stats::histogram),
                        late,
                    );
                    if late > self.threshold_ns {
                        let events: Vec<Event> = self.window.iter().cloned().collect();
                        let m = Measured {
                            comm: next_comm,
                            pid,
                            tgid,
                        };
                        let mut stall =
                            attribute(&events, m, &self.tgids, self.harness, deadline, e.ts_ns);
                        stall.lines.push(e.line.clone());
                        self.stalls.push(stall);
                    }
                }
            }
            _ => {}
        }
        self.window.push_back(e);
    }

    /// The report on the process `under_test` (every process when `None`, and the
    /// wake-ups whose process was not recorded in any case), with each stall's steal
    /// from `steal`.
    fn report(self, under_test: Option<i32>, steal: Option<&StealSeries>) -> TraceReport {
        let ours = |t: &Option<i32>| under_test.is_none() || t.is_none() || *t == under_test;
        let mut lateness = crate::stats::histogram();
        let mut others_left_out = 0;
        for (t, h) in &self.lateness {
            if ours(t) {
                let _ = lateness.add(h);
            } else {
                others_left_out += h.len();
            }
        }
        let stalls = self
            .stalls
            .into_iter()
            .filter(|s| ours(&s.tgid))
            .map(|mut s| {
                s.steal_ticks = steal.and_then(|st| {
                    st.advance(
                        s.deadline_ns.saturating_sub(STEAL_BEFORE_NS),
                        s.running_ns + STEAL_AFTER_NS,
                    )
                });
                s
            })
            .collect();
        TraceReport {
            lateness,
            stalls,
            others_left_out,
            missing_events: Vec::new(),
            unparsed: self.unparsed,
            steal_read: steal.is_some(),
        }
    }
}

/// The steal ticks of `cpu` now, from `/proc/stat`; `None` without its line.
fn steal_now(cpu: usize) -> Option<u64> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let (steal, total) = crate::machine::stat_ticks(&text, &format!("cpu{cpu}"));
    (total > 0).then_some(steal)
}

/// A running capture; [`Capture::finish`] stops it and reports.
pub struct Capture {
    instance: PathBuf,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<Tracker>>,
    sampler: Option<JoinHandle<Option<StealSeries>>>,
    missing_events: Vec<String>,
    shared_err: Arc<Mutex<Option<String>>>,
}

fn write(path: &Path, value: &str) -> Result<()> {
    std::fs::write(path, value).with_context(|| format!("write {value:?} to {}", path.display()))
}

impl Capture {
    /// Starts tracing CPU `cpu` for wake-ups of the threads named `targets`
    /// (their `comm`), keeping stalls over `threshold_ns`; the reader and the steal
    /// sampler run on `reader_cpu`. This process's threads are the harness.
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
            sampler: None,
            missing_events: Vec::new(),
            shared_err: Arc::new(Mutex::new(None)),
        };
        write(&instance.join("trace_clock"), "mono")?;
        write(&instance.join("buffer_size_kb"), "8192")?;
        // Every line names its task's process, so a stall's holders are told apart.
        write(&instance.join("options").join("record-tgid"), "1")?;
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
        let harness = i32::try_from(std::process::id()).unwrap_or(i32::MAX);
        let mut tracker = Tracker::new(targets, threshold_ns, harness);
        let stop = Arc::clone(&capture.stop);
        capture.sampler = Some(
            std::thread::Builder::new()
                .name("steal-sampler".into())
                .spawn(move || {
                    let _ = hapticd::rt::pin_to_cpu(reader_cpu);
                    let mut series = StealSeries::default();
                    loop {
                        let ticks = steal_now(cpu)?;
                        series.sample(hapticd::time::monotonic_ns(), ticks);
                        if stop.load(Ordering::Relaxed) {
                            return Some(series);
                        }
                        std::thread::sleep(STEAL_PERIOD);
                    }
                })
                .context("start the steal sampler")?,
        );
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

    /// Stops tracing, drains the pipe and reports on the process `under_test` (its
    /// pid; every process with `None`).
    pub fn finish(mut self, under_test: Option<u32>) -> Result<TraceReport> {
        // The steal a late stall is charged comes at most this long after it.
        std::thread::sleep(Duration::from_nanos(STEAL_AFTER_NS) + 2 * STEAL_PERIOD);
        let _ = write(&self.instance.join("tracing_on"), "0");
        self.stop.store(true, Ordering::Relaxed);
        let steal = self.sampler.take().and_then(|s| s.join().ok()).flatten();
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
        let under_test = under_test.and_then(|p| i32::try_from(p).ok());
        let mut report = tracker.report(under_test, steal.as_ref());
        report.missing_events = std::mem::take(&mut self.missing_events);
        Ok(report)
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        let _ = std::fs::write(self.instance.join("tracing_on"), "0");
        self.stop.store(true, Ordering::Relaxed);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        if let Some(s) = self.sampler.take() {
            let _ = s.join();
        }
        // An instance is removed with its directory, once nothing holds its files.
        let _ = std::fs::remove_dir(&self.instance);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOOP: i32 = 4567;
    /// The daemon under test.
    const DAEMON: i32 = 4560;
    /// The benchmark's process.
    const HARNESS: i32 = 777;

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
        assert_eq!(
            (e.comm.as_str(), e.pid, e.tgid),
            ("hapticd-loop", LOOP, None)
        );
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

    #[test]
    fn parses_the_thread_group_of_record_tgid() {
        // As this kernel writes it with options/record-tgid.
        let e = parse(
            "           rustc-7590    (   7588) [001] d.h1. 14251.896038: local_timer_entry: vector=236",
        )
        .unwrap();
        assert_eq!(
            (e.comm.as_str(), e.pid, e.tgid),
            ("rustc", 7590, Some(7588))
        );
        assert_eq!(
            e.kind,
            Kind::IrqEntry {
                name: "local timer".into()
            }
        );
        let unknown =
            parse("  Web Content-88 (-------) [001] d.h1. 1.000000: irq_work_exit: vector=246")
                .unwrap();
        assert_eq!((unknown.comm.as_str(), unknown.tgid), ("Web Content", None));
        assert_eq!(unknown.kind, Kind::IrqExit);
        let ipi =
            parse("  <idle>-0 (      0) [001] d.h1. 1.0: reschedule_entry: vector=253").unwrap();
        assert_eq!(
            ipi.kind,
            Kind::IrqEntry {
                name: "reschedule IPI".into()
            }
        );
    }

    /// The loop (tid 4567 of the daemon 4560) sleeps to 10.000 s; `between` is what
    /// the CPU does until 10.007 s (or `end`), when the loop is switched in.
    fn stall_ending(between: &str, end: &str) -> Stall {
        let text = format!(
            "hapticd-loop-4567 (4560) [001] d..1. 9.999500: hrtimer_start: hrtimer=0000000001 function=hrtimer_wakeup expires=10000000000 softexpires=10000000000 mode=ABS was_armed=0\n\
             hapticd-loop-4567 (4560) [001] d..2. 9.999510: sched_switch: prev_comm=hapticd-loop prev_pid=4567 prev_prio=19 prev_state=S ==> next_comm=swapper/1 next_pid=0 next_prio=120\n\
             {between}\
             {end}\n"
        );
        let mut t = Tracker::new(&["hapticd-loop"], 5_000_000, HARNESS);
        for l in text.lines() {
            t.line(l.trim());
        }
        let report = t.report(Some(DAEMON), None);
        assert_eq!(report.lateness.len(), 1);
        assert_eq!(report.stalls.len(), 1, "one stall");
        report.stalls.into_iter().next().unwrap()
    }

    fn stall_with(between: &str) -> Stall {
        stall_ending(
            between,
            "<idle>-0 (0) [001] d..2. 10.007000: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=hapticd-loop next_pid=4567 next_prio=19",
        )
    }

    fn held(s: &Stall) -> Vec<(Class, u64)> {
        s.spans.iter().map(|(c, sp)| (*c, sp.ns)).collect()
    }

    #[test]
    fn a_silent_idle_cpu_is_the_vm() {
        let s = stall_with(
            "<idle>-0 (0) [001] d.h2. 10.006900: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n",
        );
        assert_eq!(s.late_ns(), 7_000_000);
        assert_eq!(s.on_cpu_at_deadline, "idle");
        assert_eq!(s.woken_ns, Some(10_006_900_000));
        assert_eq!((s.class, s.silence_ns), (Class::Vm, 6_900_000));
        assert!(s.spans.is_empty());
        assert_eq!(s.tgid, Some(DAEMON));
        assert!(s.describe().contains("the VM"), "{}", s.describe());
        assert!(s.describe().contains("steal not read"), "{}", s.describe());
        assert!(s.lines.len() >= 4);
    }

    #[test]
    fn another_task_on_the_cpu_is_other_and_named() {
        let s = stall_with(
            "<idle>-0 (0) [001] d..2. 9.999900: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=kworker/1:2 next_pid=77 next_prio=120\n\
             kworker/1:2-77 (77) [001] d.h2. 10.000001: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             kworker/1:2-77 (77) [001] d..2. 10.006500: sched_switch: prev_comm=kworker/1:2 prev_pid=77 prev_prio=120 prev_state=R ==> next_comm=swapper/1 next_pid=0 next_prio=120\n",
        );
        assert_eq!(s.on_cpu_at_deadline, "kworker/1:2:77");
        assert_eq!(s.class, Class::Other);
        // From the wake-up (10.000001 s) to the switch away (10.0065 s).
        assert_eq!(held(&s), vec![(Class::Other, 6_499_000)]);
        assert!(
            s.describe().contains("task kworker/1:2:77 (other) 6.50 ms"),
            "{}",
            s.describe()
        );
    }

    #[test]
    fn a_thread_of_the_daemon_under_test_is_ours() {
        // The daemon's perception thread (another tid, the same process) holds CPU 1
        // after the loop's wake-up.
        let s = stall_with(
            "<idle>-0 (0) [001] d.h2. 10.000010: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             <idle>-0 (0) [001] d..2. 10.000020: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=hapticd-percep next_pid=4570 next_prio=19\n\
             hapticd-percep-4570 (4560) [001] d..2. 10.006990: sched_switch: prev_comm=hapticd-percep prev_pid=4570 prev_prio=19 prev_state=R ==> next_comm=swapper/1 next_pid=0 next_prio=120\n",
        );
        assert_eq!(s.class, Class::Ours);
        assert_eq!(held(&s), vec![(Class::Ours, 6_970_000)]);
        assert!(s.describe().contains("**ours**"), "{}", s.describe());
    }

    #[test]
    fn the_benchmarks_feeder_is_the_harness_and_a_long_timer_inside_it_the_vm() {
        // The second listed stall of the last run: the pty feeder ran 8.6 ms on the
        // loop's CPU, 6.4 ms of it inside the local timer's handler.
        let s = stall_ending(
            "<idle>-0 (0) [001] d.h1. 10.000040: local_timer_entry: vector=236\n\
             <idle>-0 (0) [001] d.h2. 10.000050: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             <idle>-0 (0) [001] d.h1. 10.000060: local_timer_exit: vector=236\n\
             <idle>-0 (0) [001] d..2. 10.000100: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=bench-feed next_pid=780 next_prio=120\n\
             bench-feed-780 (777) [001] d.h1. 10.001000: local_timer_entry: vector=236\n\
             bench-feed-780 (777) [001] d.h1. 10.007400: local_timer_exit: vector=236\n",
            "bench-feed-780 (777) [001] d..2. 10.008700: sched_switch: prev_comm=bench-feed prev_pid=780 prev_prio=120 prev_state=R ==> next_comm=hapticd-loop next_pid=4567 next_prio=19",
        );
        assert_eq!(s.late_ns(), 8_700_000);
        // The feeder's 8.6 ms less the 6.4 ms handler: 2.2 ms, over a fifth of 8.7 ms.
        assert_eq!(
            held(&s),
            vec![
                (Class::Vm, 6_400_000),
                (Class::Harness, 2_200_000),
                (Class::Other, 20_000)
            ]
        );
        assert_eq!(s.class, Class::Harness);
        assert!(
            s.describe()
                .contains("task bench-feed:780 (harness) 2.20 ms")
        );
    }

    #[test]
    fn a_long_interrupt_handler_on_an_idle_cpu_is_the_vm() {
        // The last run's "ours": the local timer's handler ran 6 ms on an idle vCPU.
        let s = stall_with(
            "<idle>-0 (0) [001] d.h1. 10.000100: local_timer_entry: vector=236\n\
             <idle>-0 (0) [001] d.h2. 10.000110: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             <idle>-0 (0) [001] d.h1. 10.006100: local_timer_exit: vector=236\n",
        );
        assert_eq!(s.class, Class::Vm);
        assert_eq!(held(&s), vec![(Class::Vm, 6_000_000)]);
        let Holder::Handler { name, run_ns } = &s.spans[0].1.holder else {
            panic!("{:?}", s.spans)
        };
        assert_eq!((name.as_str(), *run_ns), ("local timer", 6_000_000));
        assert!(
            s.describe()
                .contains("an interrupt handler held the CPU 6.00 ms"),
            "{}",
            s.describe()
        );
    }

    #[test]
    fn short_handlers_are_the_guests_own_work() {
        // Two 0.9 ms handlers in a 7 ms gap: each under the 1 ms rule, together over a
        // fifth of the gap, so the guest's kernel held the CPU: other, not the VM.
        let s = stall_with(
            "<idle>-0 (0) [001] d.h1. 10.001000: irq_handler_entry: irq=11 name=virtio0\n\
             <idle>-0 (0) [001] d.h1. 10.001900: irq_handler_exit: irq=11 ret=handled\n\
             <idle>-0 (0) [001] ..s1. 10.003000: softirq_entry: vec=3 [action=NET_RX]\n\
             <idle>-0 (0) [001] ..s1. 10.003900: softirq_exit: vec=3 [action=NET_RX]\n\
             <idle>-0 (0) [001] d.h2. 10.006900: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n",
        );
        assert_eq!(s.class, Class::Other);
        assert_eq!(
            held(&s),
            vec![(Class::Other, 900_000), (Class::Other, 900_000)]
        );
        // One of them alone (0.9 ms of 7 ms) would have left the stall the VM's.
        let one = stall_with(
            "<idle>-0 (0) [001] d.h1. 10.001000: irq_handler_entry: irq=11 name=virtio0\n\
             <idle>-0 (0) [001] d.h1. 10.001900: irq_handler_exit: irq=11 ret=handled\n",
        );
        assert_eq!(one.class, Class::Vm);
    }

    #[test]
    fn a_nested_handler_is_counted_once() {
        // A hard interrupt of 2 ms inside a softirq of 2.5 ms: the softirq ran 0.5 ms
        // of its own, under the rule; the hard one is the VM's.
        let s = stall_with(
            "<idle>-0 (0) [001] ..s1. 10.001000: softirq_entry: vec=1 [action=TIMER]\n\
             <idle>-0 (0) [001] d.h1. 10.001200: irq_handler_entry: irq=11 name=virtio0\n\
             <idle>-0 (0) [001] d.h1. 10.003200: irq_handler_exit: irq=11 ret=handled\n\
             <idle>-0 (0) [001] ..s1. 10.003500: softirq_exit: vec=1 [action=TIMER]\n\
             <idle>-0 (0) [001] d.h2. 10.006900: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n",
        );
        assert_eq!(
            held(&s),
            vec![(Class::Vm, 2_000_000), (Class::Other, 500_000)]
        );
        assert_eq!(s.class, Class::Vm);
        let owners = Owners {
            measured: Some(DAEMON),
            measured_pid: LOOP,
            harness: HARNESS,
        };
        let handler = |run_ns| Span {
            holder: Holder::Handler {
                name: "local timer".into(),
                run_ns,
            },
            ns: run_ns,
        };
        assert_eq!(owners.class_of(&handler(HANDLER_VM_NS)), Class::Other);
        assert_eq!(owners.class_of(&handler(HANDLER_VM_NS + 1)), Class::Vm);
    }

    #[test]
    fn a_task_that_ran_while_the_timer_was_late_is_not_the_cause() {
        // The timer reaches the guest 6.9 ms late; a compiler ran meanwhile, and the
        // loop is switched in at once after the wake-up.
        let s = stall_with(
            "<idle>-0 (0) [001] d..2. 9.999900: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=rustc next_pid=99 next_prio=120\n\
             rustc-99 (98) [001] d.h2. 10.006900: sched_wakeup: comm=hapticd-loop pid=4567 prio=19 target_cpu=001\n\
             rustc-99 (98) [001] d..2. 10.006950: sched_switch: prev_comm=rustc prev_pid=99 prev_prio=120 prev_state=R ==> next_comm=swapper/1 next_pid=0 next_prio=120\n",
        );
        assert_eq!(s.on_cpu_at_deadline, "rustc:99");
        assert_eq!(s.class, Class::Vm);
    }

    #[test]
    fn a_same_named_thread_of_another_process_is_left_out() {
        // Two daemons' loops on CPU 1: 4567 of the daemon under test, 9001 of another.
        let mut t = Tracker::new(&["hapticd-loop"], 5_000_000, HARNESS);
        for l in lines(
            "hapticd-loop-4567 (4560) [001] d..1. 1.000000: hrtimer_start: hrtimer=01 function=hrtimer_wakeup expires=1001000000 softexpires=1001000000 mode=ABS was_armed=0\n\
             hapticd-loop-9001 (9000) [001] d..1. 1.000100: hrtimer_start: hrtimer=02 function=hrtimer_wakeup expires=1001000000 softexpires=1001000000 mode=ABS was_armed=0\n\
             <idle>-0 (0) [001] d..2. 1.007000: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=hapticd-loop next_pid=9001 next_prio=19\n\
             hapticd-loop-9001 (9000) [001] d..2. 1.007100: sched_switch: prev_comm=hapticd-loop prev_pid=9001 prev_prio=19 prev_state=S ==> next_comm=hapticd-loop next_pid=4567 next_prio=19\n",
        ) {
            t.line(&l.line);
        }
        let r = t.report(Some(DAEMON), None);
        assert_eq!((r.lateness.len(), r.others_left_out), (1, 1));
        assert_eq!(r.stalls.len(), 1);
        assert_eq!((r.stalls[0].pid, r.stalls[0].tgid), (LOOP, Some(DAEMON)));
        // No wake-up of our loop was seen, so no task counts against it: the VM's.
        assert_eq!(r.stalls[0].class, Class::Vm);
    }

    #[test]
    fn steal_is_read_around_each_stall() {
        let mut st = StealSeries::default();
        // A reading every 2 ms from 9.990 s to 10.030 s; the counter moves once, at
        // 10.009 s, after a stall from 10.000 to 10.007 s.
        for i in 0..=20u64 {
            let at = 9_990_000_000 + i * 2_000_000;
            st.sample(at, if at >= 10_009_000_000 { 101 } else { 100 });
        }
        assert_eq!(st.advance(9_996_000_000, 10_019_000_000), Some(1));
        assert_eq!(st.advance(9_996_000_000, 10_005_000_000), Some(0));
        assert_eq!(
            st.advance(9_980_000_000, 10_019_000_000),
            None,
            "before the first reading"
        );
        assert_eq!(
            st.advance(9_996_000_000, 10_031_000_000),
            None,
            "after the last reading"
        );
        let mut t = Tracker::new(&["hapticd-loop"], 5_000_000, HARNESS);
        for l in lines(
            "hapticd-loop-4567 (4560) [001] d..1. 9.999500: hrtimer_start: hrtimer=01 function=hrtimer_wakeup expires=10000000000 softexpires=10000000000 mode=ABS was_armed=0\n\
             <idle>-0 (0) [001] d..2. 10.007000: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=hapticd-loop next_pid=4567 next_prio=19\n",
        ) {
            t.line(&l.line);
        }
        let r = t.report(Some(DAEMON), Some(&st));
        assert!(r.steal_read);
        assert_eq!(r.stalls[0].steal_ticks, Some(1));
        assert!(r.stalls[0].steal_moved());
        assert!(
            r.stalls[0].describe().contains("steal +1 tick"),
            "{}",
            r.stalls[0].describe()
        );
    }

    #[test]
    fn an_on_time_wake_up_is_counted_not_a_stall() {
        let mut t = Tracker::new(&["cyclictest"], 5_000_000, HARNESS);
        for l in lines(
            "cyclictest-9 [001] d..1. 1.000000: hrtimer_start: hrtimer=01 function=hrtimer_wakeup expires=1001000000 softexpires=1001000000 mode=ABS was_armed=0\n\
             <idle>-0 [001] d..2. 1.001060: sched_switch: prev_comm=swapper/1 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=cyclictest next_pid=9 next_prio=19\n\
             other-5 [001] d..1. 1.001100: hrtimer_start: hrtimer=02 function=hrtimer_wakeup expires=1001000000 softexpires=1001000000 mode=ABS was_armed=0\n",
        ) {
            t.line(&l.line);
        }
        assert!(t.armed.is_empty(), "another task's timer is not watched");
        let r = t.report(None, None);
        assert_eq!(r.lateness.len(), 1);
        assert!((r.lateness.max() as i64 - 60_000).abs() < 100);
        assert!(r.stalls.is_empty());
    }
}

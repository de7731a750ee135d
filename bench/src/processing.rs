//! Processing per range frame (SPEC §14): one 12-reading RANGE frame from its wire
//! bytes to the threat — decode, take into the reading store, carry by dead
//! reckoning, judge every reading against the swept path, rank — exactly what the
//! daemon's perception thread does per frame. Timed frame by frame into an
//! HdrHistogram for the evidence map (`perception.mode = "map"`, the default, exact
//! model) beside the reference bearings in the same run, `exact` + `worst_case`
//! (15-point arc, trim) and the thesis's `thesis` + `axis`, interleaved in blocks; then
//! the frames per second one core sustains for each. The haptic tick's heap operations
//! are counted too.

use crate::report::{Row, Section, times};
use crate::stats::{self, Pcts, ratio};
use crate::{CLUTTERED_RANGES_M, Ctx};
use hapticd::collision::Twist;
use hapticd::config::{BearingMode, Config, ModelKind, PerceptionMode};
use hapticd::haptics::tick::{HapticTick, LoopConfig};
use hapticd::perception::snapshot::Snapshot;
use hapticd::perception::stage::PerceptionStage;
use hapticd::perception::threat::Threat;
use hapticd::time::monotonic_ns;
use ipc_types::force::ForceSample;
use ipc_types::wire::{
    Decoder, GroupCount, MAX_FRAME_LEN, Message, RangeFrame, encode_range_frame,
    pulse::range_m_to_pulse_us,
};
use std::hint::black_box;

/// Frame interval the pipeline is driven at (ns): the ring's 20 Hz.
const FRAME_NS: u64 = 50_000_000;

/// A perception, model and bearing combination.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Combo {
    /// `perception.mode`.
    pub mode: PerceptionMode,
    /// `collision.model`.
    pub model: ModelKind,
    /// `collision.bearing` (of the per-reading references).
    pub bearing: BearingMode,
}

impl Combo {
    /// The default: the evidence map judged by the exact model.
    pub const MAP: Self = Self {
        mode: PerceptionMode::Map,
        model: ModelKind::Exact,
        bearing: BearingMode::WorstCase,
    };
    /// The reference: exact model, worst-case bearing on a 15-point arc, trimmed.
    pub const EXACT_WORST_CASE: Self = Self {
        mode: PerceptionMode::Readings,
        model: ModelKind::Exact,
        bearing: BearingMode::WorstCase,
    };
    /// The thesis's: its collision area, readings on the beam axis.
    pub const THESIS_AXIS: Self = Self {
        mode: PerceptionMode::Readings,
        model: ModelKind::Thesis,
        bearing: BearingMode::Axis,
    };

    /// `model + bearing`, or `map + model`.
    pub fn name(self) -> &'static str {
        match (self.mode, self.model, self.bearing) {
            (PerceptionMode::Map, ModelKind::Exact, _) => "map + exact",
            (PerceptionMode::Map, ModelKind::Thesis, _) => "map + thesis",
            (_, ModelKind::Exact, BearingMode::WorstCase) => "exact + worst_case",
            (_, ModelKind::Exact, BearingMode::Axis) => "exact + axis",
            (_, ModelKind::Thesis, BearingMode::WorstCase) => "thesis + worst_case",
            (_, ModelKind::Thesis, BearingMode::Axis) => "thesis + axis",
        }
    }
}

/// The daemon's per-frame work on one wire frame, from a default configuration with
/// `combo`'s model and bearing.
pub struct Pipeline {
    decoder: Decoder,
    stage: PerceptionStage,
    bytes: Vec<u8>,
    /// The frame in `bytes`, counted from 1; its sequence number and stamp follow it.
    seq: u32,
    now_ns: u64,
}

/// The wire bytes of a RANGE frame of the cluttered room ([`crate::cluttered_frame`]),
/// all twelve sensors in one group: frame `n` of the stream, its firmware stamp `n`
/// frame intervals after the firmware's start (wrapping as the u32 µs clock does).
pub fn cluttered_wire_frame(n: u32) -> Vec<u8> {
    let stamp_us = n.wrapping_mul((FRAME_NS / 1_000) as u32);
    let mut f = RangeFrame::new(n as u16, stamp_us, 0, GroupCount::One);
    for (i, r) in CLUTTERED_RANGES_M.iter().enumerate() {
        let _ = f.set_reading(i as u8 + 1, range_m_to_pulse_us(*r), true);
    }
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_range_frame(&f, &mut buf).unwrap_or(0);
    buf[..n].to_vec()
}

impl Pipeline {
    /// A pipeline turning at 0.4 m/s and 0.4 rad/s (the general case of both models).
    pub fn new(combo: Combo) -> Self {
        let mut config = Config::default();
        config.perception.mode = combo.mode;
        config.collision.model = combo.model;
        config.collision.bearing = combo.bearing;
        let mut stage = PerceptionStage::new(&config);
        let now_ns = 1_000_000_000;
        stage.twist(Twist::new(0.4, 0.0, 0.4), now_ns);
        Self {
            decoder: Decoder::new(),
            stage,
            bytes: cluttered_wire_frame(1),
            seq: 1,
            now_ns,
        }
    }

    /// Encodes the next frame: the next sequence number, its firmware stamp one frame
    /// interval later, so the map's readings age and decay as in the daemon. Not part
    /// of the per-frame work: the timed loops call it between frames, outside the
    /// timing.
    pub fn advance(&mut self) {
        self.seq = self.seq.wrapping_add(1);
        self.bytes = cluttered_wire_frame(self.seq);
    }

    /// One frame: its bytes decoded, taken and judged 50 ms after the last, as the
    /// daemon's perception thread does it (the early snapshot of its echoes when the
    /// map has free evidence to sweep, then the settled one); returns the settled
    /// snapshot.
    pub fn frame(&mut self) -> Snapshot {
        self.frame_marked(|| {})
    }

    /// [`Self::frame`], calling `handed` where the daemon hands the loop its first
    /// snapshot of the frame: after the early evaluation, or for a frame with nothing
    /// to settle after the only one.
    pub fn frame_marked(&mut self, mut handed: impl FnMut()) -> Snapshot {
        self.now_ns += FRAME_NS;
        let now = self.now_ns;
        let stage = &mut self.stage;
        self.decoder.feed(black_box(&self.bytes), |m| {
            if let Ok(Message::Range(f)) = m {
                stage.frame(&f, now);
            }
        });
        // The twist comes with every frame, so the readings stay on the path.
        stage.twist(Twist::new(0.4, 0.0, 0.4), now);
        let early = black_box(stage.evaluate_early(now)).is_some();
        if early {
            handed();
        }
        let settled = stage.evaluate(now);
        if !early {
            handed();
        }
        settled
    }

    /// The threat of the last frame.
    pub fn threat(&mut self) -> Option<Threat> {
        self.frame().threat
    }

    /// The evidence map as it reads after the last frame, exported as the daemon
    /// publishes it (all unknown unless the combination is the map).
    pub fn export_map(&self) -> Box<ipc_types::map::MapSample> {
        let perception = self.stage.perception();
        let mut out = Box::new(ipc_types::map::MapSample::default());
        perception
            .map()
            .export(self.now_ns, &perception.pose_at(self.now_ns), &mut out);
        out
    }
}

/// How long.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Frames timed per combination.
    pub frames: u64,
    /// Blocks the frames are split into, alternating the combinations.
    pub blocks: u64,
    /// Seconds of untimed frames per combination for the throughput.
    pub throughput_secs: f64,
}

impl Options {
    /// The sizes of a full or a quick run.
    pub fn new(quick: bool) -> Self {
        if quick {
            Self {
                frames: 200_000,
                blocks: 20,
                throughput_secs: 1.0,
            }
        } else {
            Self {
                frames: 2_000_000,
                blocks: 100,
                throughput_secs: 3.0,
            }
        }
    }
}

/// Pause between timed stretches, so a SCHED_FIFO measurement never runs into the
/// kernel's real-time throttling (950 ms of every second by default).
const REST: std::time::Duration = std::time::Duration::from_millis(50);

/// Longest timed stretch before a [`REST`] (ns).
const STRETCH_NS: u64 = 200_000_000;

fn frames_per_second(combo: Combo, secs: f64) -> f64 {
    let mut p = Pipeline::new(combo);
    for _ in 0..1000 {
        black_box(p.frame());
        p.advance();
    }
    let (mut n, mut ran_ns) = (0u64, 0u64);
    while (ran_ns as f64) < secs * 1e9 {
        let start = monotonic_ns();
        loop {
            // The next frame's encoding counts here too.
            for _ in 0..256 {
                black_box(p.frame());
                p.advance();
            }
            n += 256;
            let now = monotonic_ns();
            if now - start >= STRETCH_NS {
                ran_ns += now - start;
                break;
            }
        }
        std::thread::sleep(REST);
    }
    n as f64 / (ran_ns as f64 * 1e-9)
}

/// The share (%) of `h`'s values above `above`.
fn slow_share(h: &hdrhistogram::Histogram<u64>, above: f64) -> f64 {
    if h.is_empty() {
        return 0.0;
    }
    100.0 * (1.0 - h.quantile_below(above as u64))
}

/// Heap operations of `ticks` haptic ticks on realistic snapshots, counted by
/// `heap_ops` (the calling thread's allocations so far).
pub fn tick_heap_ops(ticks: u64, heap_ops: &dyn Fn() -> u64) -> u64 {
    let mut p = Pipeline::new(Combo::EXACT_WORST_CASE);
    let mut tick = HapticTick::new(LoopConfig::from_config(&Config::default()));
    let mut sample = ForceSample::default();
    let mut snap = p.frame();
    snap.link_up = true;
    // Warm up, then count.
    let mut now = snap.evaluated_ns;
    for _ in 0..1000 {
        now += 1_000_000;
        black_box(tick.tick(now, 1e-3, &snap, &mut sample));
    }
    let before = heap_ops();
    for _ in 0..ticks {
        now += 1_000_000;
        black_box(tick.tick(now, 1e-3, &snap, &mut sample));
    }
    heap_ops() - before
}

/// Runs the measurement; `heap_ops` counts the calling thread's heap operations
/// (the runner installs a counting allocator), or `None` to skip that row.
pub fn run(ctx: &Ctx, o: Options, heap_ops: Option<&dyn Fn() -> u64>) -> anyhow::Result<Section> {
    let _ = ctx;
    // The figure is the work per frame, not the neighbours': under SCHED_FIFO the
    // other processes of a shared machine cannot preempt the timed frames (interrupts
    // still can). Both combinations are timed alike either way.
    let fifo = hapticd::rt::set_fifo(FIFO_PRIORITY).is_ok();
    let result = measure(o, heap_ops, fifo);
    if fifo {
        // Back to the normal scheduler for the benchmarks that follow.
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: plain FFI on the calling thread with a valid parameter block.
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
    }
    result
}

/// SCHED_FIFO priority of the timed frames: the lowest, below the haptic loop's.
const FIFO_PRIORITY: u8 = 1;

fn measure(o: Options, heap_ops: Option<&dyn Fn() -> u64>, fifo: bool) -> anyhow::Result<Section> {
    let combos = [Combo::MAP, Combo::EXACT_WORST_CASE, Combo::THESIS_AXIS];
    let mut hists = [stats::histogram(), stats::histogram(), stats::histogram()];
    // Wire bytes → the first snapshot handed to the loop, per combination.
    let mut firsts = [stats::histogram(), stats::histogram(), stats::histogram()];
    let mut pipes = combos.map(Pipeline::new);
    let timer = {
        let mut h = stats::histogram();
        for _ in 0..10_000 {
            let a = monotonic_ns();
            let b = monotonic_ns();
            stats::record(&mut h, b - a);
        }
        Pcts::of(&h)
    };
    let per_block = (o.frames / o.blocks).max(1);
    for block in 0..o.blocks {
        if block % 10 == 0 {
            crate::progress(format!(
                "processing: block {}/{} of {} frames per combination",
                block + 1,
                o.blocks,
                per_block
            ));
        }
        for ((p, h), first) in pipes
            .iter_mut()
            .zip(hists.iter_mut())
            .zip(firsts.iter_mut())
        {
            let mut start = monotonic_ns();
            for _ in 0..per_block {
                let t0 = monotonic_ns();
                let mut handed = t0;
                black_box(p.frame_marked(|| handed = monotonic_ns()));
                let t1 = monotonic_ns();
                stats::record(h, t1 - t0);
                stats::record(first, handed - t0);
                p.advance();
                if t1 - start >= STRETCH_NS {
                    std::thread::sleep(REST);
                    start = monotonic_ns();
                }
            }
            std::thread::sleep(REST);
        }
    }
    crate::progress("processing: frames per second on one core");
    let fps = combos.map(|c| frames_per_second(c, o.throughput_secs));
    let [m, a, b] = hists.each_ref().map(Pcts::of);
    let [fm, fa, fb] = fps;
    // A combination's p50 and p99 per frame, in µs.
    let p50_p99 = |combo: Combo, p: &Pcts| {
        format!(
            "{}: p50 {:.2} µs, p99 {:.2} µs",
            combo.name(),
            p.p50 / 1e3,
            p.p99 / 1e3
        )
    };
    let mut section = Section {
        title: "Processing per frame".into(),
        ..Section::default()
    };
    section.rows.push(Row::new(
        "the evidence map, one 12-reading frame, wire bytes → threat, p99",
        p50_p99(combos[0], &m),
        p50_p99(combos[1], &a),
        format!("p99 {}", times(ratio(m.p99, a.p99))),
        "map + exact p99 ≤ 250 µs",
        m.p99 <= 250_000.0,
        format!(
            "p50 {:.1} µs, p90 {:.1} µs; {:.2} % of the frames took more than 1.5 × p50 (load \
             average {})",
            m.p50 / 1e3,
            hists[0].value_at_quantile(0.9) as f64 / 1e3,
            slow_share(&hists[0], m.p50 * 1.5),
            crate::machine::loadavg()
        ),
    ));
    let [fm_first, fa_first] = [&firsts[0], &firsts[1]].map(Pcts::of);
    section.rows.push(Row::info(
        "the evidence map, wire bytes → the first snapshot handed to the loop (the frame's \
         echoes; its free sweeps follow), p99",
        p50_p99(combos[0], &fm_first),
        p50_p99(combos[1], &fa_first),
        format!("p99 {}", times(ratio(fm_first.p99, fa_first.p99))),
    ));
    section.rows.push(Row::new(
        "processing of one 12-reading frame, wire bytes → threat, p99",
        p50_p99(combos[1], &a),
        p50_p99(combos[2], &b),
        format!("p99 {}", times(ratio(a.p99, b.p99))),
        "exact + worst_case p99 ≤ 20 µs",
        a.p99 <= 20_000.0,
        format!(
            "every frame is the same frame, so the spread is the machine's, not a slow path: p50 \
             {:.1} µs, p90 {:.1} µs, and {:.2} % of the frames took more than 1.5 × p50, slowed at \
             irregular moments by 5 to 200 µs by interrupts, inter-processor calls, the hypervisor \
             and the other processes of this shared 2-vCPU VM (load average {}); at this much work \
             per frame more than 1 % of the frames are hit, so p99 lands among the hit ones",
            a.p50 / 1e3,
            hists[1].value_at_quantile(0.9) as f64 / 1e3,
            slow_share(&hists[1], a.p50 * 1.5),
            crate::machine::loadavg()
        ),
    ));
    section.rows.push(Row::info(
        "frames per second one core sustains",
        format!("{}: {:.0}/s", combos[1].name(), fa),
        format!("{}: {:.0}/s", combos[2].name(), fb),
        times(ratio(fa, fb)),
    ));
    section.rows.push(Row::info(
        "frames per second one core sustains, the evidence map",
        format!("{}: {:.0}/s", combos[0].name(), fm),
        format!("{}: {:.0}/s", combos[1].name(), fa),
        times(ratio(fm, fa)),
    ));
    if let Some(count) = heap_ops {
        let ticks = 100_000;
        let ops = tick_heap_ops(ticks, count);
        section.rows.push(Row::new(
            "haptic tick heap operations in steady state",
            format!("{ops} in {ticks} ticks"),
            "`daemon/tests/tick_alloc.rs` (CI): 0",
            "—",
            "0 (allocates nothing)",
            ops == 0,
            "the tick allocated",
        ));
    }
    section.notes.push(format!(
        "Per frame: the COBS bytes of one RANGE frame with all 12 sensors of a cluttered room \
         (`cluttered_frame`) through `Decoder::feed`, `PerceptionStage::frame`, a twist of \
         (0.4 m/s, 0, 0.4 rad/s) and `PerceptionStage::evaluate` (dead reckoning, every reading in \
         its beam, judged against the swept path, the threat ranked), frames 50 ms apart; with \
         the map, `PerceptionStage::evaluate_early` first, on the frame's echoes before its free \
         sweeps, as the daemon's perception thread does (the snapshot the loop is handed first: \
         its own row, the whole frame's cost is the goal's). The \
         default configuration otherwise: 15 arc points, free-space trim on, pattern C. Timed one \
         frame at a time with CLOCK_MONOTONIC (timer overhead p50 {:.0} ns, included); {} frames \
         per combination in {} alternating blocks, one thread, {}, with a 50 ms rest after \
         every 200 ms so the kernel's real-time throttling never cuts in.",
        timer.p50,
        o.frames,
        o.blocks,
        if fifo {
            "under SCHED_FIFO priority 1 so other processes cannot preempt it (interrupts can)"
        } else {
            "under the normal scheduler (SCHED_FIFO refused), so preemption by other processes is in the tail"
        }
    ));
    section.notes.push(format!(
        "p50/p99/p99.9/max: {} {}; {} {}; {} {} (p90 {:.1} µs and {:.1} µs). Frames over 1.5 × their p50: {:.2} % and {:.2} %. Frames \
         per second: untimed frames for {} s each.",
        combos[0].name(),
        m.us(),
        combos[1].name(),
        a.us(),
        combos[2].name(),
        b.us(),
        hists[1].value_at_quantile(0.9) as f64 / 1e3,
        hists[2].value_at_quantile(0.9) as f64 / 1e3,
        slow_share(&hists[1], a.p50 * 1.5),
        slow_share(&hists[2], b.p50 * 1.5),
        o.throughput_secs
    ));
    section.notes.push(
        "Heap operations: a counting global allocator in the runner counts this thread's \
         allocations, frees and reallocations over 100,000 `HapticTick::tick` calls on a \
         snapshot from the pipeline, after 1,000 warm-up ticks."
            .into(),
    );
    section.notes.push(
        "`cargo bench -p hapticd-bench --bench processing` runs the same per-frame work under \
         criterion (mean and spread, no percentiles); `--bench collision` the models alone."
            .into(),
    );
    Ok(section)
}

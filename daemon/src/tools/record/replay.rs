//! `hapticd replay FILE`: the recorded inputs through the perception stage and the
//! tick, on the recorded clock. The same file always gives the same force samples.
//!
//! A recording cut off in the middle of its last line (the disk filled, the daemon
//! was killed) replays up to its last whole entry; the cut line is left out and
//! counted in [`Recording::cut_off`].

use super::FORMAT_VERSION;
use crate::collision::Twist;
use crate::config::Config;
use crate::haptics::tick::{HapticTick, LoopConfig};
use crate::perception::snapshot::Snapshot;
use crate::perception::stage::PerceptionStage;
use ipc_types::force::ForceSample;
use ipc_types::wire::{Decoder, Message};
use serde_json::Value;
use std::path::Path;

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error("cannot read {0}: {1}")]
    Read(String, std::io::Error),
    /// A line is not what the format says.
    #[error("line {line}: {why}")]
    Format {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// The recorded configuration is invalid.
    #[error("the recorded configuration is invalid: {0}")]
    Config(String),
}

/// A recording, parsed.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The configuration the daemon ran.
    pub config: Config,
    /// The entries, in the order of their time stamps.
    pub entries: Vec<(u64, Item)>,
    /// The 1-based number of a cut-off last line that was left out, if there was one.
    pub cut_off: Option<usize>,
}

/// One replayable entry.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// Wire bytes of a frame that arrived then.
    Frame(Vec<u8>),
    /// A twist received then.
    Twist(Twist),
    /// A twist refused then (`source.twist_limit`).
    TwistRefused,
    /// The link came up or went down.
    Link(bool),
    /// The perception stage evaluated at `now` and handed over then: `early`, before
    /// the map was settled (the frames' echoes alone), or settled.
    Eval {
        /// When the evaluation ran (ns).
        now: u64,
        /// Judged before the map was settled.
        early: bool,
    },
    /// The loop ticked then and published this sample.
    Force(RecordedForce),
}

/// What the recording says the loop published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedForce {
    /// Sample number.
    pub seq: u64,
    /// Magnitude (N).
    pub magnitude: f64,
    /// Flags.
    pub flags: u16,
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    (0..s.len())
        .step_by(2)
        .map(|i| s.get(i..i + 2).and_then(|b| u8::from_str_radix(b, 16).ok()))
        .collect()
}

impl Recording {
    /// Reads a recording.
    pub fn load(path: &Path) -> Result<Self, ReplayError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ReplayError::Read(path.display().to_string(), e))?;
        Self::parse(&text)
    }

    /// Parses a recording's text.
    pub fn parse(text: &str) -> Result<Self, ReplayError> {
        let mut lines = text.lines().enumerate();
        let bad = |line: usize, why: &str| ReplayError::Format {
            line: line + 1,
            why: why.to_owned(),
        };
        let (_, header) = lines.next().ok_or_else(|| bad(0, "empty file"))?;
        let header: Value = serde_json::from_str(header).map_err(|e| bad(0, &e.to_string()))?;
        if header["hapticd_record"].as_u64() != Some(FORMAT_VERSION) {
            return Err(bad(0, "not a hapticd recording of format 1"));
        }
        let config_text = header["config"]
            .as_str()
            .ok_or_else(|| bad(0, "no config"))?;
        let config =
            Config::from_toml_str(config_text).map_err(|e| ReplayError::Config(e.to_string()))?;
        let mut entries = Vec::new();
        let mut cut_off = None;
        // Every whole line ends with a newline; only the last can be without one.
        let last = text.lines().count().saturating_sub(1);
        let unterminated = !text.ends_with('\n');
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let v: Value = match serde_json::from_str(line) {
                Ok(v) => v,
                Err(_) if i == last && unterminated => {
                    cut_off = Some(i + 1);
                    break;
                }
                Err(e) => return Err(bad(i, &e.to_string())),
            };
            let t = v["t"].as_u64().ok_or_else(|| bad(i, "no time stamp"))?;
            let num = |k: &str| v[k].as_f64().ok_or_else(|| bad(i, &format!("no {k}")));
            let item = match v["k"].as_str() {
                Some("frame") => Item::Frame(
                    v["bytes"]
                        .as_str()
                        .and_then(unhex)
                        .ok_or_else(|| bad(i, "bad frame bytes"))?,
                ),
                Some("twist") => Item::Twist(Twist::new(num("vx")?, num("vy")?, num("wz")?)),
                Some("twist_refused") => Item::TwistRefused,
                Some("link") => Item::Link(v["up"].as_bool().ok_or_else(|| bad(i, "no up"))?),
                Some("eval") => Item::Eval {
                    now: v["now"].as_u64().ok_or_else(|| bad(i, "no now"))?,
                    // Absent in recordings from before the early evaluation.
                    early: v["early"].as_bool().unwrap_or(false),
                },
                Some("force") => Item::Force(RecordedForce {
                    seq: v["seq"].as_u64().ok_or_else(|| bad(i, "no seq"))?,
                    magnitude: num("magnitude")?,
                    flags: v["flags"].as_u64().unwrap_or(0) as u16,
                }),
                _ => return Err(bad(i, "unknown kind")),
            };
            entries.push((t, item));
        }
        // Two threads wrote the file; their entries interleave slightly out of order.
        entries.sort_by_key(|(t, _)| *t);
        Ok(Self {
            config,
            entries,
            cut_off,
        })
    }
}

/// One replayed sample beside the one the daemon published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Replayed {
    /// The sample the replay made.
    pub sample: ForceSample,
    /// The sample the recording holds for the same tick.
    pub recorded: RecordedForce,
}

/// Replays a recording. With `pace`, waits between entries as long as the recording
/// did (real time); otherwise runs as fast as it can. Either way the result is the same.
pub fn replay(rec: &Recording, pace: bool) -> Vec<Replayed> {
    let mut stage = PerceptionStage::new(&rec.config);
    let mut tick = HapticTick::new(LoopConfig::from_config(&rec.config));
    let mut decoder = Decoder::new();
    let mut snapshot = Snapshot::default();
    let mut out = Vec::new();
    // The first tick follows one nominal period after the loop started.
    let period_ns = rec.config.rt.period_ns();
    let mut last_tick: Option<u64> = None;
    let start_wall = std::time::Instant::now();
    let start_t = rec.entries.first().map_or(0, |(t, _)| *t);
    for (t, item) in &rec.entries {
        if pace {
            let due = std::time::Duration::from_nanos(t - start_t);
            if let Some(wait) = due.checked_sub(start_wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        match item {
            Item::Frame(bytes) => decoder.feed(bytes, |m| {
                if let Ok(Message::Range(frame)) = m {
                    stage.frame(&frame, *t);
                }
            }),
            Item::Twist(twist) => stage.twist(*twist, *t),
            Item::TwistRefused => stage.twist_refused(),
            Item::Link(up) => stage.link(*up),
            Item::Eval { now, early: false } => snapshot = stage.evaluate(*now),
            Item::Eval { now, early: true } => {
                if let Some(early) = stage.evaluate_early(*now) {
                    snapshot = early;
                }
            }
            Item::Force(recorded) => {
                let dt = last_tick.map_or(period_ns, |p| t - p) as f64 * 1e-9;
                last_tick = Some(*t);
                let mut sample = ForceSample::default();
                tick.tick(*t, dt, &snapshot, &mut sample);
                out.push(Replayed {
                    sample,
                    recorded: *recorded,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{Item, Recording};
    use crate::tools::record::{Entry, entry_json};

    #[test]
    fn an_early_evaluation_is_recorded_as_such_and_an_old_one_reads_settled() {
        let line = |entry: Entry| entry_json(&entry).to_string();
        let text = [
            serde_json::json!({"hapticd_record": 1, "config": ""}).to_string(),
            line(Entry::Eval {
                at_ns: 10,
                now_ns: 9,
                early: true,
            }),
            line(Entry::Eval {
                at_ns: 20,
                now_ns: 19,
                early: false,
            }),
            // As recordings from before the early evaluation hold it.
            r#"{"t":30,"k":"eval","now":29}"#.to_owned(),
        ]
        .join("\n")
            + "\n";
        let rec = Recording::parse(&text).unwrap();
        let evals: Vec<&Item> = rec.entries.iter().map(|(_, i)| i).collect();
        assert_eq!(
            evals,
            [
                &Item::Eval {
                    now: 9,
                    early: true
                },
                &Item::Eval {
                    now: 19,
                    early: false
                },
                &Item::Eval {
                    now: 29,
                    early: false
                },
            ]
        );
    }
}

//! The interrupts that reach one CPU, from `/proc/interrupts`: how many of each kind
//! arrived while a loop ran there (issue 11's question whether hapticd draws more of
//! them to the loop's CPU than cyclictest does).
//!
//! Each line of `/proc/interrupts` is a label (an IRQ number or a name such as `LOC`),
//! one count per online CPU, and a description. A run's interrupts are the difference
//! of two readings; the kinds are named by their description (`Local timer
//! interrupts`, `Function call interrupts`, a device's name).

use std::collections::BTreeMap;

/// Counts of interrupts by kind on one CPU: kind → count.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counts(pub BTreeMap<String, u64>);

impl Counts {
    /// What `/proc/interrupts` says now for `cpu`; empty if it cannot be read.
    pub fn now(cpu: usize) -> Self {
        std::fs::read_to_string("/proc/interrupts")
            .map(|t| parse(&t, cpu))
            .unwrap_or_default()
    }

    /// The counts since `earlier`, kind by kind (a kind that went back, as a CPU that
    /// went offline and came back, counts 0).
    pub fn since(&self, earlier: &Counts) -> Counts {
        Counts(
            self.0
                .iter()
                .map(|(k, n)| (k.clone(), n.saturating_sub(*earlier.0.get(k).unwrap_or(&0))))
                .collect(),
        )
    }

    /// Adds `other` kind by kind.
    pub fn add(&mut self, other: &Counts) {
        for (k, n) in &other.0 {
            *self.0.entry(k.clone()).or_insert(0) += n;
        }
    }

    /// The count of `kind`, 0 if absent.
    pub fn get(&self, kind: &str) -> u64 {
        self.0.get(kind).copied().unwrap_or(0)
    }
}

/// Parses `/proc/interrupts` text for the column of `cpu`. A line whose columns stop
/// short of it (the kernel leaves out the CPUs beyond the last with a count on some
/// architecture-specific lines) counts 0; a line without a description takes its
/// label as its kind.
pub fn parse(text: &str, cpu: usize) -> Counts {
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Counts::default();
    };
    let cpus = header.split_whitespace().count();
    let Some(column) = header
        .split_whitespace()
        .position(|c| c == format!("CPU{cpu}"))
    else {
        return Counts::default();
    };
    let mut out = BTreeMap::new();
    for line in lines {
        let Some((label, rest)) = line.split_once(':') else {
            continue;
        };
        let label = label.trim();
        let mut fields = rest.split_whitespace();
        let mut counts = Vec::with_capacity(cpus);
        let mut description: Vec<&str> = Vec::new();
        for f in fields.by_ref() {
            match f.parse::<u64>() {
                Ok(n) if counts.len() < cpus && description.is_empty() => counts.push(n),
                _ => {
                    description.push(f);
                    break;
                }
            }
        }
        description.extend(fields);
        let Some(&n) = counts.get(column) else {
            continue;
        };
        // Device lines describe the chip, the pin and the device: the device is last.
        let kind = if label.chars().all(|c| c.is_ascii_digit()) {
            description
                .last()
                .map_or(label.to_owned(), |d| format!("IRQ {label} {d}"))
        } else if description.is_empty() {
            label.to_owned()
        } else {
            description.join(" ")
        };
        *out.entry(kind).or_insert(0) += n;
    }
    Counts(out)
}

/// `kind x | y` for every kind that came at least `min_per_s` a second on either side
/// (`a` over `a_secs`, `b` over `b_secs`), most frequent first, as per-second rates.
pub fn compare(a: &Counts, a_secs: f64, b: &Counts, b_secs: f64, min_per_s: f64) -> String {
    let rate = |c: &Counts, k: &str, secs: f64| {
        if secs > 0.0 {
            c.get(k) as f64 / secs
        } else {
            0.0
        }
    };
    let mut kinds: Vec<(&String, f64, f64)> =
        a.0.keys()
            .chain(b.0.keys())
            .map(|k| (k, rate(a, k, a_secs), rate(b, k, b_secs)))
            .filter(|(_, x, y)| x.max(*y) >= min_per_s)
            .collect();
    kinds.sort_by(|p, q| q.1.max(q.2).total_cmp(&p.1.max(p.2)).then(p.0.cmp(q.0)));
    kinds.dedup_by(|p, q| p.0 == q.0);
    kinds
        .iter()
        .map(|(k, x, y)| format!("{k} {x:.1} | {y:.1}"))
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lines as this machine's kernel writes them (two CPUs).
    const SAMPLE: &str = "            CPU0       CPU1       \n\
  26:          0          2  IO-APIC                  4-edge      ttyS0\n\
  36:          0    1349628  PCI-MSIX-0000:00:02.0    1-edge      virtio1-req.0\n\
 NMI:          0          0  Non-maskable interrupts\n\
 LOC:   16689558   18013599  Local timer interrupts\n\
 CAL:    3817179    3819075  Function call interrupts\n\
 ERR:          0\n\
 MIS:          0\n";

    #[test]
    fn each_kind_is_read_from_the_cpus_column_and_named_by_its_description() {
        let c = parse(SAMPLE, 1);
        assert_eq!(c.get("Local timer interrupts"), 18_013_599);
        assert_eq!(c.get("Function call interrupts"), 3_819_075);
        assert_eq!(c.get("IRQ 36 virtio1-req.0"), 1_349_628);
        assert_eq!(c.get("IRQ 26 ttyS0"), 2);
        assert_eq!(c.get("Non-maskable interrupts"), 0);
        // A line with one count only (for all CPUs together) has no column 1.
        assert!(!c.0.contains_key("ERR"));
        let c0 = parse(SAMPLE, 0);
        assert_eq!(c0.get("Local timer interrupts"), 16_689_558);
        assert_eq!(c0.get("ERR"), 0);
        assert!(c0.0.contains_key("ERR"));
        // A CPU the header does not name: nothing.
        assert_eq!(parse(SAMPLE, 2), Counts::default());
        assert_eq!(parse("", 0), Counts::default());
    }

    #[test]
    fn a_run_counts_the_difference_and_runs_add_up() {
        let before = parse(SAMPLE, 1);
        let later = SAMPLE
            .replace("18013599", "18023599")
            .replace("3819075", "3819080");
        let run = parse(&later, 1).since(&before);
        assert_eq!(run.get("Local timer interrupts"), 10_000);
        assert_eq!(run.get("Function call interrupts"), 5);
        assert_eq!(run.get("IRQ 26 ttyS0"), 0);
        // Counts that went back count nothing.
        assert_eq!(
            before
                .since(&parse(&later, 1))
                .get("Local timer interrupts"),
            0
        );
        let mut total = run.clone();
        total.add(&run);
        assert_eq!(total.get("Local timer interrupts"), 20_000);
        assert_eq!(
            compare(&run, 10.0, &total, 10.0, 0.1),
            "Local timer interrupts 1000.0 | 2000.0; Function call interrupts 0.5 | 1.0"
        );
    }
}

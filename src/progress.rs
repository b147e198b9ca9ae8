//! Run progress for people: an indicatif bar on a terminal, plain log lines otherwise,
//! nothing with --quiet or --json. Both are [`EventSink`]s fed by the engine's run events.

use crate::Global;
use engine::base::events::{EventKind, EventSink, NullSink, RunEvent};
use std::io::IsTerminal;

/// The sink that fits the global flags and stderr.
pub fn progress_sink(g: &Global) -> Box<dyn EventSink> {
    if g.quiet || g.json {
        Box::new(NullSink)
    } else if std::io::stderr().is_terminal() {
        Box::new(BarSink::new())
    } else {
        Box::new(LineSink::default())
    }
}

/// One line per executed, failed or skipped plain stage; for a matrix stage the first few
/// executed items and then one summary line when its last instance is done (a sweep of a
/// thousand items should not print a thousand lines).
#[derive(Default)]
pub struct LineSink {
    /// Per stage: (planned, done, executed, cached, item lines printed).
    stages: std::collections::BTreeMap<String, [usize; 5]>,
}

const ITEM_LINES: usize = 3;

impl EventSink for LineSink {
    fn event(&mut self, e: &RunEvent) {
        let is_item = e.instance.contains('[');
        let c = self.stages.entry(e.stage.clone()).or_default();
        match e.kind {
            EventKind::Planned => c[0] += 1,
            EventKind::Started => {}
            EventKind::Cached => {
                c[1] += 1;
                c[3] += 1;
                if !is_item {
                    eprintln!("cached   {}", e.instance);
                }
            }
            EventKind::Finished => {
                c[1] += 1;
                c[2] += 1;
                if !is_item || c[4] < ITEM_LINES {
                    c[4] += usize::from(is_item);
                    eprintln!(
                        "ran      {} ({:.1} ms)",
                        e.instance,
                        e.duration_ms.unwrap_or(0.0)
                    );
                }
            }
            EventKind::Failed => {
                c[1] += 1;
                // A matrix stage's failures are shown like its executions: the first few,
                // then the summary line (a cluster job that died fails all of its items).
                if !is_item || c[4] < ITEM_LINES {
                    c[4] += usize::from(is_item);
                    eprintln!(
                        "FAILED   {}: {}",
                        e.instance,
                        e.message.as_deref().unwrap_or("")
                    );
                }
            }
            EventKind::Skipped => {
                c[1] += 1;
                if !is_item {
                    eprintln!(
                        "skipped  {}: {}",
                        e.instance,
                        e.message.as_deref().unwrap_or("")
                    );
                }
            }
        }
        if is_item
            && c[1] == c[0]
            && e.kind != EventKind::Planned
            && (c[2] > ITEM_LINES || c[1] > c[2] + c[3])
        {
            eprintln!(
                "done     {} ×{}: {} ran, {} cached, {} failed or skipped",
                e.stage,
                c[0],
                c[2],
                c[3],
                c[0] - c[2] - c[3]
            );
        }
    }
}

/// A progress bar over all planned instances.
pub struct BarSink {
    bar: indicatif::ProgressBar,
}

impl BarSink {
    fn new() -> Self {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {elapsed} {wide_msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        BarSink { bar }
    }
}

impl EventSink for BarSink {
    fn event(&mut self, e: &RunEvent) {
        match e.kind {
            EventKind::Planned => self.bar.inc_length(1),
            EventKind::Started => self.bar.set_message(e.instance.clone()),
            EventKind::Cached => self.bar.inc(1),
            EventKind::Finished => self.bar.inc(1),
            EventKind::Failed => {
                self.bar.inc(1);
                self.bar.println(format!(
                    "FAILED {}: {}",
                    e.instance,
                    e.message.as_deref().unwrap_or("")
                ));
            }
            EventKind::Skipped => self.bar.inc(1),
        }
    }
}

impl Drop for BarSink {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

/// Transfer progress for `push` and `pull`: a bar (entries, bytes, rate) on a terminal,
/// a plain line per phase and every few seconds otherwise, nothing with --quiet or --json.
pub fn transfer_progress(
    g: &Global,
    verb: &'static str,
) -> Box<dyn engine::ops::transfer::Progress> {
    if g.quiet || g.json {
        Box::new(engine::ops::transfer::NoProgress)
    } else if std::io::stderr().is_terminal() {
        Box::new(TransferBar::new(verb))
    } else {
        Box::new(TransferLines::new(verb))
    }
}

/// `12.3 MiB`.
pub fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut x = b as f64;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < UNITS.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{x:.1} {}", UNITS[u])
    }
}

/// Bytes moved so far in a phase and since when.
struct Tally {
    phase: String,
    total: u64,
    done: u64,
    bytes: u64,
    start: std::time::Instant,
    last_line: std::time::Instant,
}

impl Tally {
    fn new() -> Self {
        let now = std::time::Instant::now();
        Tally {
            phase: String::new(),
            total: 0,
            done: 0,
            bytes: 0,
            start: now,
            last_line: now,
        }
    }
    fn rate(&self) -> String {
        let s = self.start.elapsed().as_secs_f64().max(1e-3);
        format!("{}/s", human_bytes((self.bytes as f64 / s) as u64))
    }
}

struct TransferBar {
    verb: &'static str,
    bar: indicatif::ProgressBar,
    tally: std::sync::Mutex<Tally>,
}

impl TransferBar {
    fn new(verb: &'static str) -> Self {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{prefix} {bar:30} {pos}/{len} {wide_msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        TransferBar {
            verb,
            bar,
            tally: std::sync::Mutex::new(Tally::new()),
        }
    }
}

impl engine::ops::transfer::Progress for TransferBar {
    fn begin(&self, phase: &str, total: u64) {
        let mut t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        *t = Tally::new();
        t.phase = phase.to_string();
        t.total = total;
        self.bar.reset();
        self.bar.set_length(total);
        self.bar.set_prefix(format!("{} {phase}", self.verb));
    }
    fn advance(&self, n: u64, bytes: u64) {
        let mut t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        t.done += n;
        t.bytes += bytes;
        self.bar.inc(n);
        self.bar
            .set_message(format!("{}, {}", human_bytes(t.bytes), t.rate()));
    }
    fn end(&self) {
        let t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        if t.total > 0 || t.done > 0 {
            self.bar.println(format!(
                "{} {}: {} checked, {} moved ({})",
                self.verb,
                t.phase,
                t.done,
                human_bytes(t.bytes),
                t.rate()
            ));
        }
        self.bar.set_length(0);
    }
}

impl Drop for TransferBar {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

struct TransferLines {
    verb: &'static str,
    tally: std::sync::Mutex<Tally>,
}

impl TransferLines {
    fn new(verb: &'static str) -> Self {
        TransferLines {
            verb,
            tally: std::sync::Mutex::new(Tally::new()),
        }
    }
}

/// A plain progress line at most this often.
const LINE_EVERY: std::time::Duration = std::time::Duration::from_secs(2);

impl engine::ops::transfer::Progress for TransferLines {
    fn begin(&self, phase: &str, total: u64) {
        let mut t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        *t = Tally::new();
        t.phase = phase.to_string();
        t.total = total;
    }
    fn advance(&self, n: u64, bytes: u64) {
        let mut t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        t.done += n;
        t.bytes += bytes;
        if t.last_line.elapsed() >= LINE_EVERY && t.done < t.total {
            t.last_line = std::time::Instant::now();
            eprintln!(
                "{} {}: {}/{}, {}, {}",
                self.verb,
                t.phase,
                t.done,
                t.total,
                human_bytes(t.bytes),
                t.rate()
            );
        }
    }
    fn end(&self) {
        let t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        if t.total > 0 {
            eprintln!(
                "{} {}: {}/{} checked, {} moved ({})",
                self.verb,
                t.phase,
                t.done,
                t.total,
                human_bytes(t.bytes),
                t.rate()
            );
        }
    }
}

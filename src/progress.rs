//! Run progress for people: an indicatif bar on a terminal, plain log lines otherwise,
//! nothing with --quiet or --json. Both are [`EventSink`]s fed by the engine's run events.

use crate::Global;
use engine::events::{EventKind, EventSink, NullSink, RunEvent};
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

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
        Box::new(LineSink)
    }
}

/// One line per executed, failed or skipped instance, and per cached plain stage.
pub struct LineSink;

impl EventSink for LineSink {
    fn event(&mut self, e: &RunEvent) {
        let is_item = e.instance.contains('[');
        match e.kind {
            EventKind::Planned | EventKind::Started => {}
            EventKind::Cached if is_item => {}
            EventKind::Cached => eprintln!("cached   {}", e.instance),
            EventKind::Finished => eprintln!(
                "ran      {} ({:.1} ms)",
                e.instance,
                e.duration_ms.unwrap_or(0.0)
            ),
            EventKind::Failed => eprintln!(
                "FAILED   {}: {}",
                e.instance,
                e.message.as_deref().unwrap_or("")
            ),
            EventKind::Skipped => eprintln!(
                "skipped  {}: {}",
                e.instance,
                e.message.as_deref().unwrap_or("")
            ),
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

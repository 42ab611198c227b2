//! The command line's renderer of library progress ([`swrc::progress`]): an indicatif bar
//! on a terminal; with stderr not a terminal, silence, or for tasks that ask for it a plain
//! line every 5% of the plan or every minute, whichever comes first, and their notes.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use swrc::progress::{Observer, Task, TaskSpec};

/// Installs the renderer for this process.
pub fn install() {
    swrc::progress::set_observer(Some(std::sync::Arc::new(Renderer)));
}

struct Renderer;

/// Longest wait between two plain lines of a task that is still running.
const LINE_INTERVAL: Duration = Duration::from_secs(60);
/// Plain lines per plan: one every 5%.
const LINE_BUCKETS: u64 = 20;

impl Observer for Renderer {
    fn start(&self, spec: &TaskSpec) -> Box<dyn Task> {
        let stderr_terminal = std::io::stderr().is_terminal();
        let terminal =
            stderr_terminal && (!spec.quiet_when_piped || std::io::stdout().is_terminal());
        // Plain lines are for logs: a terminal whose bar is suppressed stays quiet.
        let lines = !stderr_terminal && spec.lines_without_terminal;
        let bar = terminal.then(|| {
            let bar = ProgressBar::new(spec.total);
            let (count, msg) = if spec.as_percent {
                ("{percent}% of the", " {msg}")
            } else {
                ("{pos}/{len}", "")
            };
            let template = format!(
                "{} {{elapsed_precise}} [{{bar:40}}] {count} {}, ETA {{eta_precise}}{msg}",
                spec.label, spec.unit
            );
            if let Ok(style) = ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar
        });
        let started = Instant::now();
        Box::new(Line {
            spec: spec.clone(),
            bar,
            lines,
            progress: Mutex::new(Printed {
                total: spec.total,
                bucket: 0,
                at: started,
            }),
            started,
        })
    }

    fn notice(&self, line: &str) {
        eprintln!("{line}");
    }
}

struct Line {
    spec: TaskSpec,
    bar: Option<ProgressBar>,
    /// Plain lines instead of the bar (stderr is not a terminal and the task asks for them).
    lines: bool,
    progress: Mutex<Printed>,
    started: Instant,
}

/// The plan's total, and when the last plain line was printed.
struct Printed {
    total: u64,
    /// The twentieth of the plan reached at the last line.
    bucket: u64,
    /// The time of the last line (the start before the first).
    at: Instant,
}

/// One plain progress line: label, done/total and unit, percent, elapsed, rate, ETA; the
/// rate counts the items done since the task started (`done - before`).
fn progress_line(spec: &TaskSpec, done: u64, total: u64, elapsed: f64) -> String {
    let (label, unit) = (&spec.label, &spec.unit);
    let frac = done as f64 / total.max(1) as f64;
    let rate = if elapsed > 0.0 {
        done.saturating_sub(spec.done_before) as f64 / elapsed
    } else {
        0.0
    };
    let eta = if rate > 0.0 {
        format!("{:.0} s", total.saturating_sub(done) as f64 / rate)
    } else {
        "unknown".to_string()
    };
    format!(
        "{label}: {done}/{total} {unit} ({:.0}%), {elapsed:.0} s elapsed, {rate:.3} {unit}/s, ETA {eta}",
        100.0 * frac
    )
}

impl Task for Line {
    fn set_position(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        if !self.lines {
            return;
        }
        let Ok(mut printed) = self.progress.lock() else {
            return;
        };
        // Integer twentieths: every 5% exactly, whatever the rounding of the fractions.
        let bucket = done.saturating_mul(LINE_BUCKETS) / printed.total.max(1);
        let now = Instant::now();
        if bucket > printed.bucket || now.duration_since(printed.at) >= LINE_INTERVAL {
            printed.bucket = bucket;
            printed.at = now;
            let elapsed = now.duration_since(self.started).as_secs_f64();
            eprintln!(
                "{}",
                progress_line(&self.spec, done, printed.total, elapsed)
            );
        }
    }

    fn set_total(&self, total: u64) {
        if let Ok(mut p) = self.progress.lock() {
            p.total = total;
        }
        if let Some(bar) = &self.bar {
            bar.set_length(total);
        }
    }

    fn note(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None if self.lines => eprintln!("{line}"),
            None => {}
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_progress_line_has_count_percent_elapsed_rate_and_eta() {
        let mut spec = TaskSpec::new("llg", "input steps", 200);
        assert_eq!(
            progress_line(&spec, 50, 200, 10.0),
            "llg: 50/200 input steps (25%), 10 s elapsed, 5.000 input steps/s, ETA 30 s"
        );
        assert_eq!(
            progress_line(&spec, 0, 0, 0.0),
            "llg: 0/0 input steps (0%), 0 s elapsed, 0.000 input steps/s, ETA unknown"
        );
        // Resumed at 100: the rate counts what this process did.
        spec.done_before = 100;
        assert_eq!(
            progress_line(&spec, 150, 200, 25.0),
            "llg: 150/200 input steps (75%), 25 s elapsed, 2.000 input steps/s, ETA 25 s"
        );
    }
}

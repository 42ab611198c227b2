//! The command line's renderer of library progress ([`swrc::progress`]): an indicatif bar
//! on a terminal; without one, silence, or for tasks that ask for it a line every 5% of
//! the plan and their notes.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Instant;
use swrc::progress::{Observer, Task, TaskSpec};

/// Installs the renderer for this process.
pub fn install() {
    swrc::progress::set_observer(Some(std::sync::Arc::new(Renderer)));
}

struct Renderer;

impl Observer for Renderer {
    fn start(&self, spec: &TaskSpec) -> Box<dyn Task> {
        let terminal = std::io::stderr().is_terminal()
            && (!spec.quiet_when_piped || std::io::stdout().is_terminal());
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
        Box::new(Line {
            spec: spec.clone(),
            bar,
            progress: Mutex::new((spec.total, 0.0)),
            started: Instant::now(),
        })
    }

    fn notice(&self, line: &str) {
        eprintln!("{line}");
    }
}

struct Line {
    spec: TaskSpec,
    bar: Option<ProgressBar>,
    /// The plan's total, and the fraction done when the last line was printed.
    progress: Mutex<(u64, f64)>,
    started: Instant,
}

impl Task for Line {
    fn set_position(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        if !self.spec.lines_without_terminal {
            return;
        }
        let Ok(mut progress) = self.progress.lock() else {
            return;
        };
        let (total, last) = &mut *progress;
        let frac = done as f64 / (*total).max(1) as f64;
        if frac - *last >= 0.05 {
            *last = frac;
            let el = self.started.elapsed().as_secs_f64();
            let eta = if frac > 0.0 { el / frac - el } else { 0.0 };
            eprintln!(
                "{}: {:.0}% of the {}, {el:.0} s elapsed, ETA {eta:.0} s",
                self.spec.label,
                100.0 * frac,
                self.spec.unit
            );
        }
    }

    fn set_total(&self, total: u64) {
        if let Ok(mut p) = self.progress.lock() {
            p.0 = total;
        }
        if let Some(bar) = &self.bar {
            bar.set_length(total);
        }
    }

    fn note(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None if self.spec.lines_without_terminal => eprintln!("{line}"),
            None => {}
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

//! Progress of a long command on stderr: a bar on a terminal, text lines in a log, JSON for a
//! program, or nothing. Every command that can run longer than a second (`sweep`, `mc`,
//! `tune-pwm`) reports through this.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use clap::ValueEnum;
use pdl_core::batch::Progress;
use serde_json::json;

/// How progress is shown on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProgressMode {
    /// A bar when stderr is a terminal, else nothing (default).
    Auto,
    /// A bar on a terminal; where stderr is not one (a log file, CI), one text line
    /// `progress: done/total …` at most every second instead.
    Bar,
    /// One JSON object per chunk: `{"done":…,"total":…,"failed":…,"elapsed_s":…}`.
    Json,
    /// Nothing.
    Off,
}

/// Reports a command's progress as `mode` says.
pub enum Reporter {
    Bar(indicatif::ProgressBar),
    Lines { last: std::cell::Cell<Option<Instant>> },
    Json,
    Off,
}

impl Reporter {
    /// A reporter of `total` units (`what`: `runs`), `start` of them done already.
    pub fn new(mode: ProgressMode, total: u64, start: u64, what: &str) -> Reporter {
        let terminal = std::io::stderr().is_terminal();
        match mode {
            ProgressMode::Auto | ProgressMode::Bar if terminal => {
                let bar = indicatif::ProgressBar::new(total);
                bar.set_style(
                    indicatif::ProgressStyle::with_template(&format!(
                        "{{bar:40}} {{pos}}/{{len}} {what}  {{per_sec}}  eta {{eta}}  {{msg}}"
                    ))
                    .expect("a valid template"),
                );
                bar.set_position(start);
                Reporter::Bar(bar)
            }
            ProgressMode::Bar => Reporter::Lines {
                last: std::cell::Cell::new(None),
            },
            ProgressMode::Json => Reporter::Json,
            ProgressMode::Auto | ProgressMode::Off => Reporter::Off,
        }
    }

    /// Show `p`.
    pub fn update(&self, p: &Progress) {
        match self {
            Reporter::Bar(bar) => {
                bar.set_position(p.done);
                if p.failed > 0 {
                    bar.set_message(format!("{} failed", p.failed));
                }
            }
            Reporter::Lines { last } => {
                let due = last.get().is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
                if due || p.done == p.total {
                    last.set(Some(Instant::now()));
                    let share = 100.0 * p.done as f64 / (p.total.max(1)) as f64;
                    let eta = if p.done > 0 {
                        p.elapsed_s * (p.total - p.done) as f64 / p.done as f64
                    } else {
                        f64::NAN
                    };
                    errln!(
                        "progress: {}/{} ({share:.1} %), {} failed, {:.1} s, eta {eta:.0} s",
                        p.done,
                        p.total,
                        p.failed,
                        p.elapsed_s
                    );
                }
            }
            Reporter::Json => errln!(
                "{}",
                json!({"done": p.done, "total": p.total, "failed": p.failed, "elapsed_s": p.elapsed_s})
            ),
            Reporter::Off => {}
        }
    }

    /// Clear the bar at the end.
    pub fn finish(&self) {
        if let Reporter::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}

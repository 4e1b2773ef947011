//! Progress bars for multi-frame work, silent under `--quiet`.

use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::context::Context;

/// A progress bar with a label, a count, a rate and an ETA, drawn on stderr.
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar for `len` items (frames, cells, ...) named by `unit`.
    pub fn new(ctx: &Context, label: &str, len: u64, unit: &str) -> Progress {
        let bar = if ctx.quiet {
            ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden())
        } else {
            ProgressBar::new(len)
        };
        let template = format!(
            "{{prefix:>12.bold}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{per_sec}}, eta {{eta}}) {{msg}}"
        );
        if let Ok(style) = ProgressStyle::with_template(&template) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(label.to_string());
        bar.enable_steady_tick(Duration::from_millis(200));
        Progress { bar }
    }

    /// Marks `n` more items done.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
    }

    /// Sets the message shown after the counts.
    pub fn message(&self, msg: impl Into<String>) {
        self.bar.set_message(msg.into());
    }

    /// Ends the bar, leaving it on screen.
    pub fn finish(&self) {
        self.bar.finish();
    }
}

/// One bar per pipeline stage (created on the stage's first event), with rate and ETA.
pub struct StageBars {
    multi: indicatif::MultiProgress,
    bars: Vec<(tessera_pipeline::Stage, ProgressBar)>,
    quiet: bool,
}

impl StageBars {
    /// Bars on stderr, or none under `--quiet`.
    pub fn new(ctx: &Context) -> StageBars {
        let multi = if ctx.quiet {
            indicatif::MultiProgress::with_draw_target(ProgressDrawTarget::hidden())
        } else {
            indicatif::MultiProgress::new()
        };
        StageBars { multi, bars: Vec::new(), quiet: ctx.quiet }
    }

    /// Shows one event of the pipeline.
    pub fn show(&mut self, p: &tessera_pipeline::Progress) {
        if self.quiet {
            return;
        }
        let bar = match self.bars.iter().find(|(s, _)| *s == p.stage) {
            Some((_, b)) => b.clone(),
            None => {
                let b = self.multi.add(ProgressBar::new(p.total.max(1)));
                let unit = match p.stage {
                    tessera_pipeline::Stage::Simulate => "steps",
                    tessera_pipeline::Stage::Export => "formats",
                    _ => "frames",
                };
                let template = format!(
                    "{{prefix:>10.bold}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{per_sec}}, eta {{eta}}) {{msg}}"
                );
                if let Ok(style) = ProgressStyle::with_template(&template) {
                    b.set_style(style.progress_chars("=> "));
                }
                b.set_prefix(p.stage.name());
                b.enable_steady_tick(Duration::from_millis(200));
                self.bars.push((p.stage, b.clone()));
                b
            }
        };
        bar.set_length(p.total.max(1));
        bar.set_position(p.done);
        bar.set_message(p.message.clone());
        if let Some(r) = &p.finished {
            bar.finish_with_message(format!(
                "{} in {:.1} s: {}",
                r.status.name(),
                r.seconds,
                r.detail
            ));
        }
    }
}

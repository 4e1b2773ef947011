//! Frame times of the window, measured as a user sees them: the interval between successive
//! frames (what sets the frame rate), the app's own work in each frame (panels, simulation
//! polling, the render call), and what is left of the interval outside it (egui's painting,
//! the copy to the window and its presentation, and any wait for the display).
//!
//! `tessera view --measure SECONDS` records them once the scene plays and writes
//! [`WindowTimes::report`].

use std::time::Instant;

/// Frame times recorded over a measurement window, milliseconds.
#[derive(Debug, Clone, Default)]
pub struct WindowTimes {
    since: Option<Instant>,
    /// Interval from the previous frame's start to this one's.
    pub period_ms: Vec<f32>,
    /// The app's own work in the frame.
    pub app_ms: Vec<f32>,
    /// Of which the render call (encoding and upload of the 3D view).
    pub render_ms: Vec<f32>,
}

/// Median, 90th percentile and largest of `v` (the nearest rank; zeros when empty).
fn spread(v: &[f32]) -> [f32; 3] {
    if v.is_empty() {
        return [0.0; 3];
    }
    let mut s = v.to_vec();
    s.sort_by(f32::total_cmp);
    let at = |q: f32| s[((s.len() - 1) as f32 * q).round() as usize];
    [at(0.5), at(0.9), s[s.len() - 1]]
}

impl WindowTimes {
    /// Records one frame at `now`: `period_ms` since the previous frame, the app's own
    /// `app_ms` and `render_ms`. The first call starts the window.
    pub fn record(&mut self, now: Instant, period_ms: f32, app_ms: f32, render_ms: f32) {
        if self.since.is_none() {
            self.since = Some(now);
            return;
        }
        self.period_ms.push(period_ms);
        self.app_ms.push(app_ms);
        self.render_ms.push(render_ms);
    }

    /// Seconds since the first recorded frame (0 before it).
    pub fn elapsed(&self, now: Instant) -> f64 {
        self.since.map_or(0.0, |s| now.duration_since(s).as_secs_f64())
    }

    /// The report: frames per second over the window, and median / p90 / max of each time.
    pub fn report(&self, seconds: f64, width: u32, height: u32, bodies: usize) -> String {
        let frames = self.period_ms.len();
        let total: f64 = self.period_ms.iter().map(|&p| f64::from(p)).sum();
        let fps = if total > 0.0 { frames as f64 * 1e3 / total } else { 0.0 };
        let outside: Vec<f32> =
            self.period_ms.iter().zip(&self.app_ms).map(|(p, a)| (p - a).max(0.0)).collect();
        let line = |name: &str, v: &[f32]| {
            let [m, p90, max] = spread(v);
            format!("  {name:<44} {m:>8.2} {p90:>8.2} {max:>8.2}\n")
        };
        let mut s = format!(
            "window {width}x{height} px, {bodies} bodies: {frames} frames in {seconds:.1} s, \
             {fps:.1} frames per second\n  {:<44} {:>8} {:>8} {:>8}\n",
            "milliseconds", "median", "p90", "max"
        );
        s += &line("frame interval", &self.period_ms);
        s += &line("the app's work (panels, sim, render call)", &self.app_ms);
        s += &line("  of which the render call", &self.render_ms);
        s += &line("outside the app (egui paint, copy, present)", &outside);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_gives_the_rate_and_the_split() {
        let mut t = WindowTimes::default();
        let now = Instant::now();
        t.record(now, 0.0, 0.0, 0.0); // starts the window
        for _ in 0..10 {
            t.record(now, 50.0, 20.0, 5.0);
        }
        assert_eq!(t.period_ms.len(), 10);
        let r = t.report(0.5, 1280, 720, 5000);
        assert!(r.contains("10 frames in 0.5 s, 20.0 frames per second"), "{r}");
        let outside = r.lines().find(|l| l.contains("outside the app")).unwrap();
        let figures: Vec<&str> = outside.split_whitespace().rev().take(3).collect();
        assert_eq!(figures, ["30.00"; 3], "{r}");
        assert_eq!(spread(&[3.0, 1.0, 2.0]), [2.0, 3.0, 3.0]);
    }
}

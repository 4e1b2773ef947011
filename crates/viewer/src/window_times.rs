//! Frame times of the window, measured as a user sees them: the interval between successive
//! frames (what sets the frame rate), the app's own work in each frame (panels, simulation
//! polling, the render call), and what is left of the interval outside it (egui's painting,
//! the copy to the window and its presentation, and any wait for the display).
//!
//! `tessera view --measure SECONDS` records them once the scene plays and writes
//! [`WindowTimes::report`], with each thread's CPU over the window (lavapipe's rasteriser
//! threads, the thread that records and submits, the simulation worker): whether the window
//! is bound by the cores or by waiting.

use std::time::Instant;

/// CPU seconds of each thread of this process, summed by thread name (`comm`), on Linux
/// (empty elsewhere): which threads (lavapipe's, the simulation worker's, rayon's) take the
/// cores.
pub fn thread_cpu_seconds() -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = Vec::new();
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return out };
    for task in tasks.filter_map(Result::ok) {
        let dir = task.path();
        let name = std::fs::read_to_string(dir.join("comm")).unwrap_or_default().trim().to_owned();
        let Ok(stat) = std::fs::read_to_string(dir.join("stat")) else { continue };
        let Some(rest) = stat.rsplit_once(')').map(|r| r.1) else { continue };
        let f: Vec<&str> = rest.split_whitespace().collect();
        let ticks = f.get(11).and_then(|t| t.parse::<f64>().ok()).unwrap_or(0.0)
            + f.get(12).and_then(|t| t.parse::<f64>().ok()).unwrap_or(0.0);
        match out.iter_mut().find(|(n, _)| *n == name) {
            Some(e) => e.1 += ticks / 100.0,
            None => out.push((name, ticks / 100.0)),
        }
    }
    out
}

/// Frame times recorded over a measurement window, milliseconds.
#[derive(Debug, Clone, Default)]
pub struct WindowTimes {
    since: Option<Instant>,
    /// Each thread's CPU seconds when the window started (see [`thread_cpu_seconds`]).
    cpu_at_start: Vec<(String, f64)>,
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
            self.cpu_at_start = thread_cpu_seconds();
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
        s += &cpu_line(&self.cpu_at_start, &thread_cpu_seconds(), seconds);
        s
    }
}

/// "CPU by thread": each thread's share of one core between `start` and `end` (as
/// [`thread_cpu_seconds`] gives them) over `seconds`, busiest first, and the total.
fn cpu_line(start: &[(String, f64)], end: &[(String, f64)], seconds: f64) -> String {
    let mut used: Vec<(&str, f64)> = end
        .iter()
        .map(|(name, t)| {
            let before = start.iter().find(|(n, _)| n == name).map_or(0.0, |e| e.1);
            (name.as_str(), t - before)
        })
        .filter(|(_, t)| *t > 0.0)
        .collect();
    if used.is_empty() {
        return String::new();
    }
    used.sort_by(|a, b| b.1.total_cmp(&a.1));
    let share = |t: f64| 100.0 * t / seconds.max(1e-9);
    let total: f64 = used.iter().map(|u| u.1).sum();
    let each: Vec<String> = used.iter().map(|(n, t)| format!("{n} {:.0}%", share(*t))).collect();
    format!(
        "  CPU by thread (of one core): {}; total {:.0}% of {} cores\n",
        each.join(", "),
        share(total),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    )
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

    #[test]
    fn the_cpu_line_gives_each_threads_share_busiest_first() {
        let start = [("llvmpipe-0".to_owned(), 1.0), ("tessera".to_owned(), 2.0)];
        let end = [
            ("llvmpipe-0".to_owned(), 5.0),
            ("tessera".to_owned(), 4.0),
            ("idle".to_owned(), 0.0),
            ("new".to_owned(), 1.0),
        ];
        let line = cpu_line(&start, &end, 8.0);
        assert!(line.contains("llvmpipe-0 50%, tessera 25%, new 12%; total 88% of"), "{line}");
        assert!(!line.contains("idle"), "{line}");
        assert_eq!(cpu_line(&[], &[], 1.0), "");
        // This process's own threads are found (on Linux), the test thread among them.
        if cfg!(target_os = "linux") {
            assert!(thread_cpu_seconds().iter().all(|(_, t)| *t >= 0.0));
            assert!(!thread_cpu_seconds().is_empty());
        }
    }
}

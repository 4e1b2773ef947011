//! The machine the figures come from: the process's CPU time (which other processes on a
//! shared machine disturb much less than wall time) and the core count every table prints.

/// CPU time of this process (user + system, all threads), seconds, from `/proc/self/stat`
/// (its 14th and 15th fields, in the kernel's USER_HZ ticks of 1/100 s); `None` where there
/// is no such file (not Linux).
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    parse_cpu_seconds(&stat)
}

/// CPU time of this process's live threads, seconds, to the nanosecond: the sum of the first
/// field of every `/proc/self/task/*/schedstat` (Linux; `None` elsewhere). Finer than
/// [`process_cpu_seconds`] (whose ticks are 10 ms), for timing single evaluations, but it
/// misses threads that have exited.
pub fn live_threads_cpu_seconds() -> Option<f64> {
    let tasks = std::fs::read_dir("/proc/self/task").ok()?;
    let mut ns = 0u64;
    for task in tasks.flatten() {
        if let Ok(s) = std::fs::read_to_string(task.path().join("schedstat")) {
            ns += s.split_whitespace().next().and_then(|x| x.parse::<u64>().ok()).unwrap_or(0);
        }
    }
    Some(ns as f64 * 1e-9)
}

/// [`process_cpu_seconds`] as the clock the simulation and effects workloads take
/// (`cpu_clock` in their settings), or `None` where this system does not give it.
pub fn cpu_clock() -> Option<fn() -> f64> {
    process_cpu_seconds().map(|_| (|| process_cpu_seconds().unwrap_or(0.0)) as fn() -> f64)
}

/// The cores this process may use (`nproc`), 1 when the system does not say.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The line every table starts with: rayon's thread count and the core count.
pub fn machine_line() -> String {
    format!(
        "rayon threads {}, nproc {} (wall times; other processes on a shared machine count)",
        rayon::current_num_threads(),
        cores()
    )
}

/// utime + stime of a `/proc/PID/stat` line, seconds.
fn parse_cpu_seconds(stat: &str) -> Option<f64> {
    // The command name may hold spaces and parentheses: the fields after it start after the
    // last ')'; utime and stime are then the 12th and 13th.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_lines_give_utime_plus_stime() {
        let line = "1234 (a (weird) name) R 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0 4 0 100";
        assert_eq!(parse_cpu_seconds(line), Some(3.0));
        assert_eq!(parse_cpu_seconds("garbage"), None);
        assert_eq!(parse_cpu_seconds("1 (x) R 1 2"), None);
        if std::path::Path::new("/proc/self/stat").exists() {
            assert!(process_cpu_seconds().is_some_and(|s| s >= 0.0));
        }
        assert!(cores() >= 1);
    }
}

//! How long reading a BIF file takes in-process: `Network::from_path` (the file read and
//! parsed, the network checked) on each file named, `--repeats` times each, printing the
//! best and the median CPU time of the thread (Linux `/proc/thread-self/schedstat`, in
//! nanoseconds; wall time where that file is missing). On a shared machine wall time is
//! mostly waiting for a core, so CPU time is the figure to compare with another reader
//! timed the same way (`bayesnet/bench/vs_pyagrum.py --loaders` does so, with pyAgrum's
//! `loadBN` under `time.process_time`, interleaved).
//!
//! Run: `cargo bench -p bayesnet --bench bif_load -- [--repeats 20] FILE.bif ...`.

use std::time::Instant;

use bayesnet::Network;

/// Seconds of CPU time this thread has run, if the kernel says.
fn thread_cpu() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

/// Seconds of CPU time (or, without it, wall time) that `f` takes.
fn timed(f: impl FnOnce()) -> f64 {
    let (wall, cpu) = (Instant::now(), thread_cpu());
    f();
    match (cpu, thread_cpu()) {
        (Some(a), Some(b)) => b - a,
        _ => wall.elapsed().as_secs_f64(),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut repeats = 20usize;
    let mut files = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--repeats" => {
                repeats = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .expect("--repeats takes a number");
            }
            // cargo bench passes --bench to every bench binary.
            "--bench" => {}
            file => files.push(file.to_string()),
        }
    }
    for file in &files {
        let mut times = Vec::with_capacity(repeats);
        let mut vars = 0;
        for _ in 0..repeats.max(1) {
            times.push(timed(|| {
                let net = Network::from_path(file).unwrap_or_else(|e| panic!("{file}: {e}"));
                vars = net.n_vars();
            }));
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{file}: {vars} variables, best {:.2} ms, median {:.2} ms of CPU in {} reads",
            times[0] * 1e3,
            times[times.len() / 2] * 1e3,
            times.len()
        );
    }
}

//! Resident memory over a one-hour accelerated run: an hour of simulated traffic (the long
//! traffic scene's settings, 20 vehicles per minute) through the pipeline, printing the
//! process's resident set every five simulated minutes. Run with
//! `cargo run --release -p trajx-benches --example memory_hour`.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

fn rss_kib() -> u64 {
    // /proc/self/statm: size resident ... in pages
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    pages * 4
}

fn main() {
    let (mut pipeline, raw) = trajx_benches::scene_with("scenarios/traffic_long.toml", 0.15, |s| {
        s.duration_secs = 3600.0;
    })
    .unwrap();
    let t0 = raw[0].t();
    let (mut next_report, mut trajectories) = (0.0, 0usize);
    println!("simulated_min,rss_kib,live_tracks,trajectories");
    let records = raw.len();
    for r in raw {
        let t = r.t().secs_since(t0);
        trajectories += pipeline
            .push(r)
            .iter()
            .filter(|o| matches!(o, trajx_pipeline::Output::Trajectory(_)))
            .count();
        if t >= next_report {
            println!(
                "{:.0},{},{},{trajectories}",
                t / 60.0,
                rss_kib(),
                pipeline.live_tracks()
            );
            next_report += 300.0;
        }
    }
    trajectories += pipeline.finish().len();
    println!(
        "end,{},{},{trajectories} ({records} records)",
        rss_kib(),
        pipeline.live_tracks()
    );
}

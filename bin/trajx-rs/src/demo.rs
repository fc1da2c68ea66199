//! `trajx-rs demo`: `trajx_daemon::demo` (the simulator's scene through the daemon on loopback,
//! measured against the simulator's ground truth), printed.

use anyhow::Result;
use trajx_daemon::demo::{DemoOptions, demo as run_demo};

/// Runs the demo and prints what it measured.
pub async fn demo(opts: &DemoOptions) -> Result<()> {
    let s = trajx_daemon::demo::load_scenario(&opts.scenario)?;
    let how = if opts.offline {
        "offline".to_owned()
    } else {
        format!("streamed at {}x real time", opts.speed)
    };
    println!(
        "trajx-rs demo: scenario `{}` ({:.0} s simulated, seed {}), {how}",
        s.name, s.duration_secs, s.seed
    );
    let stop = tokio_util::sync::CancellationToken::new();
    trajx_daemon::shutdown::cancel_on_signals(stop.clone());
    let d = run_demo(opts, stop).await?;
    println!();
    if let Some((streamed, run)) = &d.live {
        println!(
            "streamed {:.0} simulated seconds in {:.1} s: {} radar datagrams (ARS548), {} camera frames",
            streamed.sim_secs, streamed.wall_secs, streamed.radar_datagrams, streamed.camera_frames
        );
        let malformed: u64 = run.malformed.values().sum();
        let received: u64 = run.received.values().sum();
        println!(
            "daemon: {received} datagrams received, {} trajectories, {} late, {} malformed, {} channel drops, {} log drops; \
         latency datagram -> track p50 {:.2} ms, p99 {:.2} ms (includes the {} s ordering window)",
            run.stats.trajectories,
            run.stats.reorder.late,
            malformed,
            run.channel_drops,
            run.log_drops,
            run.latency_p50_secs * 1e3,
            run.latency_p99_secs * 1e3,
            d.config.pipeline.reorder_window_secs
        );
    }
    println!("vehicles in view ({}): {}", d.zone, d.vehicles_in_view);
    println!();
    println!(
        "| tracks | trajectories | MOTA | IDF1 | ID switches | fragmentations | mostly tracked |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (mode, n, m) in &d.mot {
        println!(
            "| {} | {n} | {:.3} | {:.3} | {} | {} | {}/{} |",
            mode.title(),
            m.mota,
            m.idf1,
            m.num_switches,
            m.num_fragmentations,
            m.mostly_tracked,
            m.num_unique_objects
        );
    }
    if let Some(r) = &d.report {
        println!();
        println!(
            "Accuracy of the test vehicle against its dGPS over {} ({} runs):",
            d.zone, d.runs
        );
        println!("{}", r.to_markdown());
    }
    let files: Vec<String> = d.files.iter().map(|p| p.display().to_string()).collect();
    println!("recording: {}", files.join(", "));
    println!("config:    {}", opts.out.join("site.toml").display());
    if d.report.is_some() {
        let dgps: Vec<String> = d
            .dgps_paths
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        let [fwd, left] = d.antenna_m;
        println!("table:     {}", opts.out.join("table1.md").display());
        println!(
            "de-bias:   {}",
            opts.out.join("debias_fused.json").display()
        );
        println!("plots:     {}", opts.out.display());
        println!(
            "again:     trajx-rs eval table --recording {} --dgps {} --pose {} --antenna {fwd} {left} --out {}",
            files.join(" "),
            dgps.join(" "),
            opts.out.join("setup_pose.json").display(),
            opts.out.join("eval").display()
        );
    }
    Ok(())
}

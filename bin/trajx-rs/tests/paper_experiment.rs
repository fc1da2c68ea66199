//! The simulator's reproduction of the paper's experiment (10 dGPS runs: 7 highway entries,
//! 3 straight drives) through the whole pipeline, offline: the three-column Table I, the plots
//! and a de-bias profile; applying the profile to the same runs drives the mean bias to zero.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod support;

use std::process::Command;

use trajx_eval::eval::{EvalReport, Mode, Quantity};

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn report(path: &std::path::Path) -> EvalReport {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn table_one_plots_and_debiasing_on_the_simulated_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let scenario = trajx_core::support::fixture("scenarios/paper_experiment.toml");
    let o = Command::new(exe())
        .args(["--log", "error", "demo", "--offline", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = report(&out.join("eval_report.json"));
    for mode in [Mode::Camera, Mode::Radar, Mode::Fused] {
        for q in [
            Quantity::X,
            Quantity::Y,
            Quantity::Vx,
            Quantity::Vy,
            Quantity::Heading,
        ] {
            let c = r
                .cell(mode, q)
                .unwrap_or_else(|| panic!("no {mode:?} {q:?} cell"));
            assert!(c.mean_bias.is_finite() && c.mean_std.is_finite() && c.mean_std > 0.0);
        }
    }
    // fusion is at least as precise laterally as the camera and longitudinally as the radar,
    // within a margin for the ten-run sample (paper V, Table I)
    let std = |m, q| r.cell(m, q).unwrap().mean_std;
    assert!(std(Mode::Fused, Quantity::Y) <= std(Mode::Camera, Quantity::Y) * 1.2);
    assert!(std(Mode::Fused, Quantity::X) <= std(Mode::Radar, Quantity::X) * 1.2);
    assert!(out.join("debias_fused.json").exists());
    let plots = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "png")
        })
        .count();
    assert!(plots >= 2, "{plots} PNG plots");

    // the same runs again through `eval table`, with and without the fused de-bias profile
    let mcap: Vec<_> = std::fs::read_dir(out.join("mcap"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let dgps = support::files_with_extension(&out, "nmea");
    // the clock offset belongs to the recording: estimate it once, then hold it
    let clock = r.clock_offset_secs.to_string();
    let eval = |debias: Option<&std::path::Path>, name: &str| {
        let target = dir.path().join(name);
        let mut c = Command::new(exe());
        c.args(["--log", "error", "eval", "table", "--recording"])
            .args(&mcap)
            .arg("--dgps")
            .args(&dgps);
        c.arg("--pose")
            .arg(out.join("setup_pose.json"))
            .args(["--antenna", "-2.3", "0"])
            .args(["--clock-offset-secs", &clock]);
        if let Some(d) = debias {
            c.arg("--debias").arg(d);
        }
        let o = c.arg("--out").arg(&target).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        report(&target.join("eval_report.json"))
    };
    let before = eval(None, "before");
    let after = eval(Some(&out.join("debias_fused.json")), "after");
    for q in [Quantity::X, Quantity::Y] {
        let b = before.cell(Mode::Fused, q).unwrap().mean_bias;
        let a = after.cell(Mode::Fused, q).unwrap().mean_bias;
        assert!(
            a.abs() <= b.abs() * 0.5 + 0.01,
            "{q:?}: bias {b} -> {a} after de-biasing"
        );
    }
}

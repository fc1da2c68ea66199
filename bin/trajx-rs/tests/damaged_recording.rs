//! Damaged recordings through the tools (issue 22, finding 1): `replay` and `export` read on
//! past a lying length and a flipped bit (they aborted with "memory allocation of
//! 4611686018427387921 bytes failed"), and `recover` writes a finished file from a damaged,
//! truncated one that the PyPI `mcap` reader opens. `eval table` reads through the same
//! `replay::read_recording`.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn run(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(exe());
    c.args(["--log", "warn"]).args(args);
    for p in paths {
        c.arg(p);
    }
    let o = c.output().unwrap();
    assert!(
        o.status.signal().is_none(),
        "trajx-rs {args:?} killed by signal {:?}: {}",
        o.status.signal(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout.clone()).unwrap()
}

/// `(offset, record length)` of every chunk.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        match bytes[at] {
            0x06 => out.push((at, 9 + len)),
            0x0F => break,
            _ => {}
        }
        at += 9 + len;
    }
    out
}

fn recording(dir: &Path) -> PathBuf {
    let scenario = trajx_core::support::workspace_root().join("fixtures/scenarios/merge_xodr.toml");
    ok(&run(
        &["sim", "record", "--track", "--scenario"],
        &[&scenario, Path::new("--out"), dir],
    ));
    let name = trajx_sim::Scenario::load(&scenario).unwrap().name;
    dir.join(format!("{name}.mcap"))
}

#[test]
fn replay_export_and_recover_read_on_past_damage() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = recording(dir.path());
    let bytes = std::fs::read(&mcap).unwrap();
    let ch = chunks(&bytes);
    assert!(ch.len() >= 4, "{} chunks", ch.len());
    let mut bad = bytes.clone();
    let (a, _) = ch[1];
    bad[a + 1..a + 9].copy_from_slice(&4_611_686_018_427_387_921u64.to_le_bytes());
    let (b, blen) = ch[ch.len() / 2];
    bad[b + blen - 30] ^= 0x04;
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bad).unwrap();

    let rep = dir.path().join("replay");
    let o = run(&["replay", "--out"], &[&rep, &damaged]);
    ok(&o);
    let exp = dir.path().join("export");
    // export reads the trajectories past the damage; it may refuse for reasons of its own
    // (highD lane markings), clearly, but never dies of a signal (asserted by `run`)
    let o = run(&["export", "--out"], &[&exp, &damaged]);
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("error: "), "{err}");
        assert!(!err.contains("damaged.mcap:"), "{err}");
    }

    // crashed as well: cut in the middle of a late chunk
    let (c, clen) = ch[ch.len() - 2];
    let crashed = dir.path().join("crashed.mcap");
    std::fs::write(&crashed, &bad[..c + clen / 2]).unwrap();
    let recovered = dir.path().join("recovered.mcap");
    let text = ok(&run(&["recover"], &[&crashed, &recovered]));
    assert!(text.contains("lost 3 chunks"), "{text}");
    assert!(text.contains("input ends early"), "{text}");
    let kept: u64 = text.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(kept > 0, "{text}");
    // the output is never replaced
    let again = run(&["recover"], &[&crashed, &recovered]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("recovered.mcap"));

    let counts: Vec<u64> = trajx_core::support::run_test_python(
        "import sys\nfrom mcap.reader import make_reader\n\
         r = make_reader(open(sys.argv[1], 'rb'))\n\
         s = r.get_summary()\n\
         print(sum(1 for _ in r.iter_messages()), sum(s.statistics.channel_message_counts.values()))",
        [&recovered],
    )
    .expect("the PyPI mcap reader reads the recovered file")
    .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(counts, vec![kept, kept]);
    // and the recovered file replays
    let rep2 = dir.path().join("replay2");
    ok(&run(&["replay", "--out"], &[&rep2, &recovered]));
}

//! Damaged files (issue 22, finding 1): a lying length, flipped bits in the header, one flipped
//! bit in the middle, arbitrary mutations. Reading never trusts a length (no huge allocation,
//! no abort), a damaged chunk is skipped and counted, and the chunks after it are still read;
//! `recover` writes a finished file that the PyPI `mcap` reader opens.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::path::Path;

use proptest::prelude::*;
use trajx_core::support::test_python;
use trajx_log::{LogReader, LoggedMessage, RawStream, recover};

/// A finished recording of 90 messages in many small chunks, its bytes and its reading.
fn full_log(dir: &Path) -> (Vec<u8>, LogReader) {
    let path = &common::small_chunk_log(dir);
    let bytes = std::fs::read(path).unwrap();
    std::fs::remove_file(path).unwrap();
    let full = {
        let p = dir.join("full.mcap");
        std::fs::write(&p, &bytes).unwrap();
        LogReader::open(&p).unwrap()
    };
    assert!(full.recovery().complete);
    assert_eq!(full.messages().len(), 90);
    (bytes, full)
}

/// `(offset, record length)` of every chunk record, walking the intact file.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            out.push((at, 9 + len));
        }
        if op == 0x0F {
            break;
        }
        at += 9 + len;
    }
    out
}

/// `got` is `full` with one contiguous run (possibly empty) left out.
fn is_full_minus_one_run(got: &[LoggedMessage], full: &[LoggedMessage]) -> bool {
    let head = got.iter().zip(full).take_while(|(a, b)| a == b).count();
    let tail = got
        .iter()
        .rev()
        .zip(full.iter().rev())
        .take_while(|(a, b)| a == b)
        .count();
    head + tail >= got.len() && got.len() <= full.len()
}

fn read(dir: &Path, bytes: &[u8]) -> LogReader {
    let p = dir.join("damaged.mcap");
    std::fs::write(&p, bytes).unwrap();
    let r = LogReader::open(&p).unwrap();
    // the streaming reader skips the same damage
    let streamed = RawStream::open(&p).unwrap().filter(Result::is_ok).count();
    assert_eq!(streamed, r.raw_measurements().filter(Result::is_ok).count());
    r
}

#[test]
fn a_lying_chunk_length_skips_that_chunk_and_reads_the_later_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    let ch = chunks(&bytes);
    assert!(ch.len() >= 4, "{} chunks", ch.len());
    let (at, _) = ch[1];
    let mut bad = bytes.clone();
    // the length of the issue's report: "memory allocation of 4611686018427387921 bytes failed"
    bad[at + 1..at + 9].copy_from_slice(&4_611_686_018_427_387_921u64.to_le_bytes());
    let r = read(dir.path(), &bad);
    let rec = r.recovery();
    assert!(!rec.complete);
    assert_eq!(rec.damage.chunks_skipped, 1, "{rec:?}");
    assert!(
        rec.stopped_by
            .as_deref()
            .unwrap()
            .contains("4611686018427387921"),
        "{rec:?}"
    );
    assert!(is_full_minus_one_run(r.messages(), full.messages()));
    assert!(r.messages().len() < 90);
    // the last chunk's messages are read
    assert_eq!(r.messages().last(), full.messages().last());
}

#[test]
fn eight_flipped_bits_in_the_header_lose_no_message() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    let first_chunk = chunks(&bytes)[0].0;
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(16));
    runner
        .run(
            &proptest::collection::vec(0..first_chunk.min(64) * 8, 8),
            |bits| {
                let mut bad = bytes.clone();
                for b in &bits {
                    bad[b / 8] ^= 1 << (b % 8);
                }
                let r = read(dir.path(), &bad);
                prop_assert!(r.messages() == full.messages(), "{:?}", r.recovery());
                Ok(())
            },
        )
        .unwrap();
}

/// The cases a longer run of the test above found (3,000 cases at a time): a header whose
/// length lies and whose fields are broken (the reader went on after the lie and lost the first
/// chunk), a header opcode flipped into a message's (a garbage message was read) and into a
/// footer's (reading stopped there: every message lost).
#[test]
fn header_opcodes_and_lengths_flipped_lose_no_message() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    for bits in [&[78, 137, 138, 141][..], &[152, 77, 66, 136], &[65, 64]] {
        let mut bad = bytes.clone();
        for b in bits {
            bad[b / 8] ^= 1 << (b % 8);
        }
        let r = read(dir.path(), &bad);
        assert!(
            r.messages() == full.messages(),
            "{bits:?}: {:?}",
            r.recovery()
        );
    }
}

#[test]
fn one_flipped_bit_mid_file_loses_at_most_its_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    let ch = chunks(&bytes);
    let (last_chunk, _) = *ch.last().unwrap();
    let (first, _) = ch[0];
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(24));
    runner
        .run(&(first * 8..last_chunk * 8), |bit| {
            let mut bad = bytes.clone();
            bad[bit / 8] ^= 1 << (bit % 8);
            let r = read(dir.path(), &bad);
            let rec = r.recovery();
            prop_assert!(rec.damage.chunks_skipped <= 1, "{:?}", rec);
            prop_assert!(
                is_full_minus_one_run(r.messages(), full.messages()),
                "bit {}: {:?}",
                bit,
                rec
            );
            // the bit lies before the last chunk, so the last chunk is read
            prop_assert_eq!(r.messages().last(), full.messages().last());
            Ok(())
        })
        .unwrap();
    // a bit in a chunk's compressed data: that chunk is skipped and counted, not the rest
    let (at, len) = ch[ch.len() / 2];
    let mut bad = bytes.clone();
    bad[at + len - 20] ^= 0x10;
    let r = read(dir.path(), &bad);
    assert_eq!(r.recovery().damage.chunks_skipped, 1);
    assert!(!r.recovery().complete);
    assert!(r.messages().len() < 90 && r.messages().len() > 45);
}

#[test]
fn arbitrary_mutations_never_panic_and_yield_only_real_messages() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    let n = bytes.len();
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(32));
    runner
        .run(
            &(
                proptest::collection::vec((0..n, any::<u8>()), 0..16),
                0..=n,
                proptest::collection::vec(any::<u8>(), 0..64),
            ),
            |(writes, cut, junk)| {
                let mut bad = bytes.clone();
                for (i, v) in writes {
                    bad[i] = v;
                }
                bad.truncate(cut);
                bad.extend_from_slice(&junk);
                let r = read(dir.path(), &bad);
                for m in r.messages() {
                    prop_assert!(full.messages().contains(m));
                }
                Ok(())
            },
        )
        .unwrap();
    // pure noise, and noise after a valid start
    for noise in [
        vec![0xFFu8; 4096],
        bytes[..100].iter().copied().chain([0x06; 4000]).collect(),
    ] {
        let r = read(dir.path(), &noise);
        assert!(r.messages().is_empty());
        assert!(!r.recovery().complete);
    }
}

#[test]
fn recover_writes_a_finished_file_that_the_pypi_mcap_reader_opens() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    let ch = chunks(&bytes);
    // a flipped bit in one chunk and a writer killed in the middle of a later one
    let (at, len) = ch[1];
    let (cut_at, cut_len) = ch[ch.len() - 2];
    let mut bad = bytes[..cut_at + cut_len / 2].to_vec();
    bad[at + len - 20] ^= 0x01;
    let input = dir.path().join("crashed.mcap");
    std::fs::write(&input, &bad).unwrap();
    let output = dir.path().join("recovered.mcap");
    let s = recover(&input, &output).unwrap();
    assert!(!s.input_complete);
    assert_eq!(s.damage.chunks_skipped, 2, "{s:?}");
    assert!(s.truncated.is_some());
    let damaged = LogReader::open(&input).unwrap();
    assert_eq!(s.messages_kept, damaged.messages().len() as u64);
    assert!(s.messages_kept > 0 && s.messages_kept < 90);
    // the output is complete, holds what was kept, with the site metadata and attachments
    let out = LogReader::open(&output).unwrap();
    assert!(out.recovery().complete, "{:?}", out.recovery());
    assert!(out.messages() == damaged.messages());
    assert_eq!(out.metadata(), full.metadata());
    assert!(out.site().is_some());
    // never replaces a file
    let again = recover(&input, &output).unwrap_err();
    assert!(again.to_string().contains("recovered.mcap"), "{again}");

    let python = test_python().expect("the test Python (make setup) is required");
    let script = r#"
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    summary = r.get_summary()
    assert summary is not None, "no summary"
    n_indexed = sum(summary.statistics.channel_message_counts.values())
    n = sum(1 for _ in r.iter_messages())
    print(n, n_indexed, len(summary.chunk_indexes))
"#;
    let o = std::process::Command::new(python)
        .arg("-c")
        .arg(script)
        .arg(&output)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let v: Vec<u64> = text
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(v[0], s.messages_kept);
    assert_eq!(v[1], s.messages_kept);
    assert!(v[2] >= 1);
}

//! The writer back-pressures its producer (issue 22's soak): a full queue hands the record
//! back ([`LogSender::try_send_or_return`]) and [`LogSender::send_waiting`] waits a bounded
//! time for room, so a writer slower than its producer loses nothing; a stalled disk costs one
//! wait, after which records are dropped and counted at once until the writer takes one again.

use std::time::Duration;

use trajx_core::Timestamp;
use trajx_log::{
    Diagnostics, DiskStallSwitch, LogConfig, LogReader, LogRecord, LogSender, LogWriter, Refused,
    SendFailure,
};

fn record(k: i64) -> LogRecord {
    LogRecord::Diagnostics(Diagnostics {
        t: Timestamp::from_nanos(1_000_000_000 + k),
        ..Diagnostics::default()
    })
}

/// Queues `r`, waiting up to `max_wait` when the queue is full.
fn send(tx: &LogSender, r: LogRecord, max_wait: Duration) -> Result<(), SendFailure> {
    match tx.try_send_or_return(r, None) {
        Ok(()) => Ok(()),
        Err(Refused::Full(back)) => tx.send_waiting(back, max_wait),
        Err(Refused::WriterGone) => Err(SendFailure::WriterGone),
    }
}

#[test]
fn a_slow_writer_holds_its_producer_and_a_stalled_one_costs_a_single_wait() {
    let dir = tempfile::tempdir().unwrap();
    let disk = DiskStallSwitch::new();
    let mut cfg = LogConfig::new(dir.path());
    cfg.queue_capacity = 4;
    cfg.foxglove = false;
    cfg.storage = std::sync::Arc::new(disk.clone());
    disk.set_stalled(true);
    let writer = LogWriter::spawn(cfg).unwrap();
    let tx = writer.sender();

    // the stalled writer holds its first record; the queue fills and hands records back
    let mut k = 0;
    let back = loop {
        match tx.try_send_or_return(record(k), None) {
            Ok(()) => k += 1,
            Err(Refused::Full(back)) => break back,
            Err(Refused::WriterGone) => panic!("the writer stopped"),
        }
    };
    let queued = k;
    assert_eq!(queued, 4, "the capacity, the writer's batch included");
    assert_eq!((tx.backlog(), tx.backlog_peak()), (4, 4));
    assert_eq!(tx.dropped(), 0, "a record handed back is not dropped");
    // the disk stays stalled: the wait ends without room, the record is dropped and counted
    assert_eq!(
        tx.send_waiting(back, Duration::from_millis(20)),
        Err(SendFailure::QueueFull)
    );
    assert!(tx.writer_stalled());
    assert_eq!((tx.waits(), tx.wait_timeouts(), tx.dropped()), (1, 1, 1));
    // and while it stays stalled, later records are dropped without another wait
    for j in 0..100 {
        assert_eq!(
            send(&tx, record(1000 + j), Duration::from_millis(20)),
            Err(SendFailure::QueueFull)
        );
    }
    assert_eq!((tx.waits(), tx.wait_timeouts(), tx.dropped()), (1, 1, 101));

    // released, the writer takes the queue; a producer faster than the writer now waits
    // instead of dropping (the wait is long enough for any machine: no record is lost)
    disk.set_stalled(false);
    writer.flush().unwrap();
    let n = 5000;
    for j in 0..n {
        send(&tx, record(10_000 + j), Duration::from_secs(600)).unwrap();
    }
    assert!(!tx.writer_stalled());
    assert_eq!(
        tx.dropped(),
        101,
        "nothing dropped once the writer takes records"
    );
    assert!(disk.blocked() > 0);
    let s = writer.finish().unwrap();
    assert_eq!(s.dropped_queue_full, 101);
    let written = u64::try_from(queued + n).unwrap();
    assert_eq!(s.messages(), written);
    let log = LogReader::open(&s.files[0].path).unwrap();
    assert_eq!(
        log.topic(trajx_log::topics::DIAGNOSTICS).count(),
        usize::try_from(written).unwrap()
    );
}

//! Benchmark support for trajx-rs: [`ThreadCpu`], a criterion measurement of the CPU time of the
//! benchmarking thread.
//!
//! On a machine whose cores are shared with other jobs, wall time includes the time the thread
//! waited for a core; the thread's CPU time is what "per frame on one core" means. The crate
//! benches report both: a wall-time group and a `*_cpu` group measured with this.
//!
//! ```no_run
//! use criterion::Criterion;
//! use trajx_benchutil::ThreadCpu;
//!
//! let mut c = Criterion::default().with_measurement(ThreadCpu);
//! c.bench_function("sum", |b| b.iter(|| (0..1000u64).sum::<u64>()));
//! ```

use std::time::Duration;

use criterion::Throughput;
use criterion::measurement::{Measurement, ValueFormatter};

/// This thread's CPU time, in nanoseconds.
#[derive(Debug, Clone, Copy, Default)]
pub struct ThreadCpu;

struct NsFormatter;

impl ValueFormatter for NsFormatter {
    fn scale_values(&self, typical_ns: f64, values: &mut [f64]) -> &'static str {
        let (div, unit) = if typical_ns < 1e3 {
            (1.0, "ns")
        } else if typical_ns < 1e6 {
            (1e3, "us")
        } else if typical_ns < 1e9 {
            (1e6, "ms")
        } else {
            (1e9, "s")
        };
        for v in values {
            *v /= div;
        }
        unit
    }

    fn scale_throughputs(
        &self,
        typical_ns: f64,
        throughput: &Throughput,
        values: &mut [f64],
    ) -> &'static str {
        let n = match throughput {
            Throughput::Elements(n) | Throughput::Bytes(n) | Throughput::BytesDecimal(n) => *n,
        };
        let per_s = |ns: f64| n as f64 * 1e9 / ns;
        let typical = per_s(typical_ns);
        let (div, unit) = if typical < 1e3 {
            (1.0, "elem/s (CPU)")
        } else if typical < 1e6 {
            (1e3, "Kelem/s (CPU)")
        } else {
            (1e6, "Melem/s (CPU)")
        };
        for v in values {
            *v = per_s(*v) / div;
        }
        unit
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for ThreadCpu {
    type Intermediate = cpu_time::ThreadTime;
    /// A `Duration`, as criterion's `WallTime`, so that `iter_custom` closures can be generic
    /// over both clocks.
    type Value = Duration;

    fn start(&self) -> Self::Intermediate {
        cpu_time::ThreadTime::now()
    }

    fn end(&self, i: Self::Intermediate) -> Self::Value {
        i.elapsed()
    }

    fn add(&self, v1: &Duration, v2: &Duration) -> Duration {
        *v1 + *v2
    }

    fn zero(&self) -> Duration {
        Duration::ZERO
    }

    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        &NsFormatter
    }
}

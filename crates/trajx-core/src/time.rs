use serde::{Deserialize, Serialize};

/// A point in time: nanoseconds since the Unix epoch, UTC.
///
/// Every measurement carries its own timestamp; there is no global time step. Differences are
/// taken with [`Timestamp::secs_since`] (f64 seconds) or [`Timestamp::nanos_since`] (exact).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct Timestamp(i64);

impl Timestamp {
    /// The Unix epoch.
    pub const EPOCH: Self = Self(0);

    /// From nanoseconds since the epoch.
    #[must_use]
    pub const fn from_nanos(ns: i64) -> Self {
        Self(ns)
    }

    /// The system clock now (UTC). A clock before the epoch reads as the epoch; one beyond
    /// the year 2262 saturates.
    #[must_use]
    pub fn now() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
    }

    /// Nanoseconds since the epoch.
    #[must_use]
    pub const fn as_nanos(self) -> i64 {
        self.0
    }

    /// From (possibly fractional) seconds since the epoch, rounded to the nearest nanosecond.
    /// Saturates at the i64 range; NaN maps to the epoch.
    #[must_use]
    pub fn from_secs_f64(secs: f64) -> Self {
        // `as` saturates and maps NaN to 0, which is the documented behaviour.
        Self((secs * 1e9).round() as i64)
    }

    /// Seconds since the epoch as f64 (sub-microsecond precision is lost far from the epoch;
    /// use [`Timestamp::secs_since`] for differences).
    #[must_use]
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `self - earlier` in nanoseconds (saturating).
    #[must_use]
    pub const fn nanos_since(self, earlier: Self) -> i64 {
        self.0.saturating_sub(earlier.0)
    }

    /// `self - earlier` in seconds, exact to the nanosecond for spans under ~100 days.
    #[must_use]
    pub fn secs_since(self, earlier: Self) -> f64 {
        self.nanos_since(earlier) as f64 * 1e-9
    }

    /// This time shifted by `dt_secs` seconds (may be negative), saturating.
    #[must_use]
    pub fn add_secs(self, dt_secs: f64) -> Self {
        Self(self.0.saturating_add((dt_secs * 1e9).round() as i64))
    }

    /// This time shifted by `dt_ns` nanoseconds, saturating.
    #[must_use]
    pub const fn add_nanos(self, dt_ns: i64) -> Self {
        Self(self.0.saturating_add(dt_ns))
    }
}

impl std::fmt::Display for Timestamp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let secs = self.0.div_euclid(1_000_000_000);
        let nanos = self.0.rem_euclid(1_000_000_000);
        write!(f, "{secs}.{nanos:09}s")
    }
}

/// The longest span [`secs_duration`] returns: about 116 days, far beyond any configured
/// duration (they are at most a day) yet small enough to add to any `Instant` without overflow.
pub const MAX_DURATION_SECS: f64 = 1e7;

/// `secs` seconds as a [`std::time::Duration`] for timers and pacing, never panicking on
/// outside input (unlike `Duration::from_secs_f64`, which the workspace's `clippy.toml`
/// disallows): negative and NaN give zero, spans beyond [`MAX_DURATION_SECS`] are capped there.
#[must_use]
pub fn secs_duration(secs: f64) -> std::time::Duration {
    let secs = if secs.is_nan() {
        0.0
    } else {
        secs.clamp(0.0, MAX_DURATION_SECS)
    };
    std::time::Duration::try_from_secs_f64(secs).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn display_is_seconds_and_nanos() {
        assert_eq!(
            Timestamp::from_nanos(1_500_000_001).to_string(),
            "1.500000001s"
        );
        assert_eq!(Timestamp::from_nanos(-1).to_string(), "-1.999999999s");
    }

    #[test]
    fn nan_and_overflow_saturate() {
        assert_eq!(Timestamp::from_secs_f64(f64::NAN), Timestamp::EPOCH);
        assert_eq!(Timestamp::from_secs_f64(1e300).as_nanos(), i64::MAX);
        assert_eq!(
            Timestamp::from_nanos(i64::MAX).add_nanos(5).as_nanos(),
            i64::MAX
        );
    }

    proptest! {
        #[test]
        fn add_then_since_is_identity(t in -1_000_000_000_000_000_000i64..1_000_000_000_000_000_000, dt in -1_000_000_000_000i64..1_000_000_000_000) {
            let a = Timestamp::from_nanos(t);
            prop_assert_eq!(a.add_nanos(dt).nanos_since(a), dt);
        }
    }

    #[test]
    fn secs_duration_never_panics_and_saturates() {
        use std::time::Duration;
        assert_eq!(secs_duration(1.5), Duration::from_millis(1500));
        assert_eq!(secs_duration(-1.0), Duration::ZERO);
        assert_eq!(secs_duration(f64::NAN), Duration::ZERO);
        assert_eq!(secs_duration(f64::INFINITY).as_secs(), 10_000_000);
        assert_eq!(secs_duration(1e300).as_secs(), 10_000_000);
        let _ = std::time::Instant::now() + secs_duration(1e300);
    }
}

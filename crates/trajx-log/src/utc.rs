//! UTC calendar arithmetic for file names and recording metadata (no time-zone database: all
//! times are UTC).

use std::time::{SystemTime, UNIX_EPOCH};

use trajx_core::Timestamp;

/// A UTC calendar time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtcTime {
    /// Year.
    pub year: i64,
    /// Month, 1-12.
    pub month: u32,
    /// Day of the month, 1-31.
    pub day: u32,
    /// Hour, 0-23.
    pub hour: u32,
    /// Minute, 0-59.
    pub minute: u32,
    /// Second, 0-59.
    pub second: u32,
    /// ISO weekday, 1 = Monday ... 7 = Sunday.
    pub weekday: u32,
}

use trajx_core::civil::civil_from_days;

impl UtcTime {
    /// The calendar time of `t` (truncated to the second).
    #[must_use]
    pub fn from_timestamp(t: Timestamp) -> Self {
        let secs = t.as_nanos().div_euclid(1_000_000_000);
        let days = secs.div_euclid(86_400);
        let sod = u32::try_from(secs.rem_euclid(86_400)).unwrap_or(0);
        let (year, month, day) = civil_from_days(days);
        // 1970-01-01 was a Thursday (ISO 4).
        let weekday = u32::try_from((days + 3).rem_euclid(7)).unwrap_or(0) + 1;
        Self {
            year,
            month,
            day,
            hour: sod / 3600,
            minute: sod / 60 % 60,
            second: sod % 60,
            weekday,
        }
    }
}

/// `YYYYMMDDTHHMMSSZ` of a wall-clock time.
#[must_use]
pub fn compact_stamp(at: SystemTime) -> String {
    let ns = match at.duration_since(UNIX_EPOCH) {
        Ok(d) => i64::try_from(d.as_nanos()).unwrap_or(i64::MAX),
        Err(e) => -i64::try_from(e.duration().as_nanos()).unwrap_or(i64::MAX),
    };
    let u = UtcTime::from_timestamp(Timestamp::from_nanos(ns));
    format!(
        "{:04}{:02}{:02}T{:02}{:02}{:02}Z",
        u.year, u.month, u.day, u.hour, u.minute, u.second
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates() {
        // 2026-12-13T17:54:36Z is a Sunday.
        let u = UtcTime::from_timestamp(Timestamp::from_nanos(1_797_184_476_000_000_000));
        assert_eq!(
            (
                u.year, u.month, u.day, u.hour, u.minute, u.second, u.weekday
            ),
            (2026, 12, 13, 17, 54, 36, 7)
        );
        let e = UtcTime::from_timestamp(Timestamp::EPOCH);
        assert_eq!((e.year, e.month, e.day, e.weekday), (1970, 1, 1, 4));
        // 2000-02-29, a leap day (Tuesday).
        let l = UtcTime::from_timestamp(Timestamp::from_nanos(951_782_400_000_000_000));
        assert_eq!((l.year, l.month, l.day, l.weekday), (2000, 2, 29, 2));
        assert_eq!(
            compact_stamp(UNIX_EPOCH + std::time::Duration::from_secs(86_399)),
            "19700101T235959Z"
        );
    }
}

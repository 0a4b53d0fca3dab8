//! The stations' log lines, as `tracing` writes them without colours:
//!
//! ```text
//! 2026-12-12T06:59:24.135124Z  INFO teleop_station::master::control_loop: status session=1 link_up=true force_n=0.043 …
//! ```
//!
//! A line is a UTC timestamp, a level, a target, a message and `key=value` fields. Both
//! stations run on this machine, so their timestamps share one clock.

/// One parsed log line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLine<'a> {
    /// Seconds since 1970-01-01 UTC.
    pub time_s: f64,
    /// The text after the target (`status session=1 …`).
    pub body: &'a str,
}

impl<'a> LogLine<'a> {
    /// Parses `line`; `None` when it does not start with a timestamp and a target.
    pub fn parse(line: &'a str) -> Option<LogLine<'a>> {
        let (stamp, rest) = line.split_once(char::is_whitespace)?;
        let time_s = parse_utc(stamp)?;
        // Level, then `target: body`.
        let rest = rest.trim_start();
        let (_level, rest) = rest.split_once(char::is_whitespace)?;
        let (_target, body) = rest.trim_start().split_once(": ")?;
        Some(LogLine { time_s, body })
    }

    /// Whether the message is `message` (the text before the fields).
    pub fn is(&self, message: &str) -> bool {
        self.body
            .strip_prefix(message)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with(' '))
    }

    /// The value of field `key`, if present.
    pub fn field(&self, key: &str) -> Option<&'a str> {
        field(self.body, key)
    }

    /// Field `key` as a finite number.
    pub fn number(&self, key: &str) -> Option<f64> {
        self.field(key)?
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
    }
}

/// The value of `key=` among the whitespace-separated words of `text`.
pub fn field<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.split_whitespace()
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

/// `YYYY-MM-DDTHH:MM:SS[.frac]Z` to seconds since the Unix epoch.
pub fn parse_utc(s: &str) -> Option<f64> {
    let s = s.strip_suffix('Z')?;
    let (date, time) = s.split_once('T')?;
    let mut d = date.splitn(3, '-');
    let year: i64 = d.next()?.parse().ok()?;
    let month: u32 = d.next()?.parse().ok()?;
    let day: u32 = d.next()?.parse().ok()?;
    let mut t = time.splitn(3, ':');
    let hour: u32 = t.next()?.parse().ok()?;
    let minute: u32 = t.next()?.parse().ok()?;
    let second: f64 = t.next()?.parse().ok()?;
    if !(1..=12).contains(&month)
        || !(1..=31).contains(&day)
        || hour > 23
        || minute > 59
        || !(0.0..61.0).contains(&second)
    {
        return None;
    }
    let days = days_from_civil(year, month, day);
    Some(days as f64 * 86_400.0 + f64::from(hour * 3600 + minute * 60) + second)
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
pub fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_status_line_parses() {
        let l = LogLine::parse(
            "2026-12-12T06:59:24.135124Z  INFO teleop_station::master::control_loop: status session=1 link_up=true mode=hc force_n=0.043 x_mm=2.15",
        )
        .unwrap();
        assert!(l.is("status"));
        assert!(!l.is("stat"));
        assert_eq!(l.field("mode"), Some("hc"));
        assert_eq!(l.number("force_n"), Some(0.043));
        assert_eq!(l.number("link_up"), None);
        let midnight = days_from_civil(2026, 12, 12) as f64 * 86_400.0;
        assert!((l.time_s - midnight - (6.0 * 3600.0 + 59.0 * 60.0 + 24.135124)).abs() < 1e-6);
    }

    #[test]
    fn civil_days_match_known_dates() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(days_from_civil(2026, 12, 12), 20_799);
    }

    #[test]
    fn other_lines_are_not_log_lines() {
        assert_eq!(LogLine::parse("listening on 127.0.0.1:4433"), None);
        assert_eq!(LogLine::parse("{"), None);
        assert_eq!(parse_utc("2026-13-01T00:00:00Z"), None);
    }
}

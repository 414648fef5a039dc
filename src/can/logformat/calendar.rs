//! The wall-clock dates in ASC headers (`Begin Triggerblock Tue Dec 15
//! 14:36:38.123 2026`) to and from Unix time, with the proleptic Gregorian
//! day count of H. Hinnant's `days_from_civil` / `civil_from_days`.
//!
//! ASC dates carry no time zone. We read and write them as UTC; a file
//! written in another zone comes out shifted by that zone's offset (python-can
//! uses the local zone of the machine at hand, which is UTC on servers).

use crate::can::frame::Timestamp;

const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];
/// German spellings CANoe writes in a German locale (python-can reads them too).
const GERMAN_MONTHS: [(&str, u32); 4] = [("mär", 3), ("mai", 5), ("okt", 10), ("dez", 12)];
const WEEKDAYS: [&str; 7] = ["Thu", "Fri", "Sat", "Sun", "Mon", "Tue", "Wed"];

/// Days since 1970-01-01 of a proleptic Gregorian date.
pub fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// (year, month, day) of a day count since 1970-01-01.
pub fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// `Dec 15 14:36:38.123 2026` (the weekday already removed), optionally with
/// `am`/`pm` before the year and without the milliseconds: Unix time.
pub fn parse_asc_date(text: &str) -> Option<Timestamp> {
    let fields: Vec<&str> = text.split_ascii_whitespace().collect();
    let (month, day, clock, meridiem, year) = match fields.as_slice() {
        [m, d, c, y] => (*m, *d, *c, None, *y),
        [m, d, c, p, y] => (*m, *d, *c, Some(*p), *y),
        _ => return None,
    };
    let month = month_number(month)?;
    let day: u32 = day.parse().ok().filter(|d| (1..=31).contains(d))?;
    let year: i64 = year.parse().ok().filter(|y| (1970..=9999).contains(y))?;
    let (hms, millis) = match clock.split_once('.') {
        Some((hms, frac)) => (hms, parse_millis(frac)?),
        None => (clock, 0),
    };
    let mut parts = hms.split(':').map(|p| p.parse::<u32>().ok());
    let (Some(Some(mut hour)), Some(Some(minute)), Some(Some(second)), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return None;
    };
    if minute > 59 || second > 60 {
        return None;
    }
    match meridiem.map(str::to_ascii_lowercase).as_deref() {
        None => {}
        Some("am") if (1..=12).contains(&hour) => hour %= 12,
        Some("pm") if (1..=12).contains(&hour) => hour = hour % 12 + 12,
        Some(_) => return None,
    }
    if hour > 23 {
        return None;
    }
    let days = days_from_civil(year, month, day);
    let secs = days * 86_400 + i64::from(hour * 3600 + minute * 60 + second);
    Some(Timestamp::new(secs, millis * 1_000_000))
}

/// The milliseconds of a date: CANoe writes three digits; python-can writes
/// the millisecond count without zero padding (`10.8` for 10.008 s, its
/// `ASCWriter` formats `%S.{msec}`), so one or two digits are a count of
/// milliseconds too. More than three digits are a fraction of a second.
fn parse_millis(frac: &str) -> Option<u32> {
    if frac.is_empty() || frac.len() > 9 || !frac.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    if frac.len() <= 3 {
        return frac.parse().ok();
    }
    frac.get(..3)?.parse().ok()
}

fn month_number(name: &str) -> Option<u32> {
    let lower = name.to_lowercase();
    MONTHS
        .iter()
        .position(|m| m.eq_ignore_ascii_case(&lower))
        .map(|i| i as u32 + 1)
        .or_else(|| {
            GERMAN_MONTHS
                .iter()
                .find(|(m, _)| *m == lower)
                .map(|&(_, n)| n)
        })
}

/// `Tue Dec 15 14:36:38.123 2026`: the ASC header date of a Unix time (UTC,
/// milliseconds truncated as python-can and CANoe write them).
pub fn format_asc_date(time: Timestamp) -> String {
    let days = time.secs.div_euclid(86_400);
    let second_of_day = time.secs.rem_euclid(86_400);
    let (year, month, day) = civil_from_days(days);
    let weekday = WEEKDAYS[days.rem_euclid(7) as usize];
    format!(
        "{weekday} {} {day:02} {:02}:{:02}:{:02}.{:03} {year}",
        MONTHS[(month - 1) as usize],
        second_of_day / 3600,
        second_of_day / 60 % 60,
        second_of_day % 60,
        time.nanos / 1_000_000
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn day_counts_match_known_dates() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        // 2023-11-14T22:13:20Z is Unix time 1_700_000_000.
        assert_eq!(days_from_civil(2023, 11, 14), 1_700_000_000 / 86_400);
        assert_eq!(civil_from_days(19_675), (2023, 11, 14));
        for days in [-1000, 0, 59, 60, 11_016, 20_000, 2_932_896] {
            let (y, m, d) = civil_from_days(days);
            assert_eq!(days_from_civil(y, m, d), days);
        }
    }

    #[test]
    fn asc_dates_round_trip_to_the_millisecond() {
        let t = Timestamp::new(1_700_004_250, 8_813_000);
        let text = format_asc_date(t);
        assert_eq!(text, "Tue Nov 14 23:24:10.008 2023");
        let (_weekday, rest) = text.split_once(' ').unwrap();
        assert_eq!(
            parse_asc_date(rest),
            Some(Timestamp::new(1_700_004_250, 8_000_000))
        );
    }

    #[test]
    fn python_can_unpadded_milliseconds_are_milliseconds() {
        let python_can = parse_asc_date("Nov 14 23:24:10.8 2023").unwrap();
        assert_eq!(python_can, Timestamp::new(1_700_004_250, 8_000_000));
        let canoe = parse_asc_date("Nov 14 23:24:10.008 2023").unwrap();
        assert_eq!(python_can, canoe);
    }

    #[test]
    fn twelve_hour_clock_and_german_months_are_read() {
        let pm = parse_asc_date("Okt 02 01:02:03.500 pm 2024").unwrap();
        let h24 = parse_asc_date("Oct 02 13:02:03.500 2024").unwrap();
        assert_eq!(pm, h24);
        assert_eq!(
            parse_asc_date("Oct 02 12:00:00 am 2024").unwrap().secs % 86_400,
            0
        );
        assert_eq!(parse_asc_date("Foo 02 13:02:03 2024"), None);
        assert_eq!(parse_asc_date("Oct 02 25:02:03 2024"), None);
        assert_eq!(parse_asc_date("Oct 02 13:02 2024"), None);
    }
}

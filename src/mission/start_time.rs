//! The mission's `start_time`: an RFC 3339 date-time (jiff's parser), kept in UTC.

/// Latest start accepted (9000-01-01T00:00:00Z, in Unix seconds): mission times added to it stay
/// printable as RFC 3339.
const LATEST_UNIX_S: i64 = 221_845_392_000;

/// The instant of an RFC 3339 date-time with a UTC offset, written back in UTC with `Z`; the
/// reason it is not one otherwise.
pub fn parse(text: &str) -> Result<String, String> {
    let shown: String = text.chars().take(64).collect();
    let t: jiff::Timestamp = text.parse().map_err(|e| {
        format!(
            "{shown:?} is not an RFC 3339 date-time with an offset (e.g. 2026-12-24T08:00:00Z): {e}"
        )
    })?;
    if !(0..LATEST_UNIX_S).contains(&t.as_second()) {
        return Err(format!(
            "{shown:?} must lie from 1970-01-01T00:00:00Z to before 9000-01-01T00:00:00Z"
        ));
    }
    Ok(t.to_string())
}

#[cfg(test)]
mod tests {
    use super::parse;

    #[test]
    fn rfc3339_times_are_kept_in_utc_and_others_refused() {
        assert_eq!(
            parse("2026-12-24T08:00:00Z").unwrap(),
            "2026-12-24T08:00:00Z"
        );
        assert_eq!(
            parse("2026-12-24T09:30:00.25+01:00").unwrap(),
            "2026-12-24T08:30:00.25Z"
        );
        for bad in [
            "",
            "tomorrow",
            "2026-12-24",
            "2026-12-24T08:00:00",
            "2026-13-01T00:00:00Z",
        ] {
            assert!(parse(bad).is_err(), "{bad:?} was accepted");
        }
        assert!(parse("1969-12-31T23:59:59Z").is_err());
        let latest: jiff::Timestamp = "9000-01-01T00:00:00Z".parse().unwrap();
        assert_eq!(latest.as_second(), super::LATEST_UNIX_S);
        assert!(parse("9000-01-01T00:00:00Z").is_err());
        assert!(parse("8999-12-31T23:59:59Z").is_ok());
    }
}

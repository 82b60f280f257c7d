//! clap value parsers shared by every binary: numbers and seconds whose refusal is one line
//! that names the flag (`--failure-timeout must be a positive number of seconds, found 0`),
//! exit 2 like every other argument mistake (see [`super::parse_args`]).

use std::ffi::OsStr;
use std::time::Duration;

use clap::builder::TypedValueParser;
use clap::error::ErrorKind;

/// A number of seconds as a [`Duration`]: above zero, or also zero when
/// [`Seconds::NON_NEGATIVE`]. A value too large for a `Duration` (over 584 billion years)
/// is refused too, rather than panicking.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seconds {
    zero_ok: bool,
}

impl Seconds {
    pub const POSITIVE: Seconds = Seconds { zero_ok: false };
    pub const NON_NEGATIVE: Seconds = Seconds { zero_ok: true };
}

impl TypedValueParser for Seconds {
    type Value = Duration;

    fn parse_ref(
        &self,
        _cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<Duration, clap::Error> {
        let number = parse_number(arg, value)?;
        let allowed = number > 0.0 || (self.zero_ok && number == 0.0);
        match Duration::try_from_secs_f64(number) {
            Ok(duration) if allowed => Ok(duration),
            _ => Err(refusal(
                arg,
                value,
                if self.zero_ok {
                    "a non-negative number of seconds"
                } else {
                    "a positive number of seconds"
                },
            )),
        }
    }
}

/// A finite number above zero (a speed factor).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Positive;

impl TypedValueParser for Positive {
    type Value = f64;

    fn parse_ref(
        &self,
        _cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<f64, clap::Error> {
        match parse_number(arg, value)? {
            number if number > 0.0 => Ok(number),
            _ => Err(refusal(arg, value, "a positive number")),
        }
    }
}

/// A finite number, or the refusal that names the flag.
fn parse_number(arg: Option<&clap::Arg>, value: &OsStr) -> Result<f64, clap::Error> {
    value
        .to_str()
        .and_then(|text| text.trim().parse::<f64>().ok())
        .filter(|number| number.is_finite())
        .ok_or_else(|| refusal(arg, value, "a number"))
}

fn refusal(arg: Option<&clap::Arg>, value: &OsStr, what: &str) -> clap::Error {
    let flag = arg
        .and_then(|a| a.get_long())
        .map_or_else(|| "the value".to_string(), |long| format!("--{long}"));
    clap::Error::raw(
        ErrorKind::ValueValidation,
        format!("{flag} must be {what}, found {}\n", value.to_string_lossy()),
    )
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser, Debug)]
    #[command(name = "demo")]
    struct Demo {
        #[arg(long, value_parser = Seconds::POSITIVE, allow_negative_numbers = true)]
        timeout: Option<Duration>,
        #[arg(long, value_parser = Seconds::NON_NEGATIVE, allow_negative_numbers = true)]
        wait: Option<Duration>,
        #[arg(long, value_parser = Positive, allow_negative_numbers = true)]
        speed: Option<f64>,
    }

    fn line_for(args: &[&str]) -> String {
        let e = Demo::try_parse_from(args).unwrap_err();
        super::super::argument_error_line("demo", &e.render().to_string())
    }

    #[test]
    fn seconds_and_speeds_out_of_range_are_one_line_naming_the_flag() {
        let ok = Demo::try_parse_from(["demo", "--timeout", "2.5", "--wait", "0"]).unwrap();
        assert_eq!(ok.timeout, Some(Duration::from_millis(2500)));
        assert_eq!(ok.wait, Some(Duration::ZERO));
        assert_eq!(
            line_for(&["demo", "--timeout", "0"]),
            "demo: --timeout must be a positive number of seconds, found 0 (see demo --help)"
        );
        assert_eq!(
            line_for(&["demo", "--wait", "-1"]),
            "demo: --wait must be a non-negative number of seconds, found -1 (see demo --help)"
        );
        assert!(line_for(&["demo", "--timeout", "1e300"])
            .starts_with("demo: --timeout must be a positive number of seconds, found 1e300"));
        assert!(
            line_for(&["demo", "--timeout", "NaN"]).starts_with("demo: --timeout must be a number")
        );
        assert!(line_for(&["demo", "--speed", "abc"]).starts_with("demo: --speed must be a number"));
        assert!(line_for(&["demo", "--speed", "-1"])
            .starts_with("demo: --speed must be a positive number, found -1"));
        let ok = Demo::try_parse_from(["demo", "--speed", "5"]).unwrap();
        assert_eq!(ok.speed, Some(5.0));
    }
}

//! Range checks of command-line flags in the flag's own name and units, run before any
//! work: `--rolling-shutter-ms must be >= 0 ms, got -5 ms` rather than a library's
//! `readout_s ... got -0.005`.

use thiserror::Error;

/// A flag value outside its documented range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{flag} must be {expected}, got {got}")]
pub struct FlagError {
    /// The flag as the user typed it, e.g. `--rolling-shutter-ms`.
    pub flag: String,
    /// The range in words and units, e.g. `>= 0 ms`.
    pub expected: String,
    /// The value given, with its unit.
    pub got: String,
}

/// A flag and the unit its values are in (`""` for a count or a plain number).
#[derive(Debug, Clone, Copy)]
pub struct Flag<'a> {
    name: &'a str,
    unit: &'a str,
}

/// The flag `name` (with its dashes) whose values are in `unit`.
pub fn flag<'a>(name: &'a str, unit: &'a str) -> Flag<'a> {
    Flag { name, unit }
}

/// `v` as a user would write it: `1e300` rather than its 301 digits.
fn number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

impl Flag<'_> {
    fn with_unit(&self, v: impl std::fmt::Display) -> String {
        if self.unit.is_empty() {
            v.to_string()
        } else {
            format!("{v} {}", self.unit)
        }
    }

    fn fail<T>(&self, expected: String, got: impl std::fmt::Display) -> Result<T, FlagError> {
        Err(FlagError {
            flag: self.name.to_string(),
            expected,
            got: self.with_unit(got),
        })
    }

    /// `v`, which must be finite and `>= min`.
    pub fn at_least(&self, v: f64, min: f64) -> Result<f64, FlagError> {
        if v.is_finite() && v >= min {
            Ok(v)
        } else {
            self.fail(format!(">= {}", self.with_unit(number(min))), number(v))
        }
    }

    /// `v`, which must be finite and `> min`.
    pub fn above(&self, v: f64, min: f64) -> Result<f64, FlagError> {
        if v.is_finite() && v > min {
            Ok(v)
        } else {
            self.fail(format!("> {}", self.with_unit(number(min))), number(v))
        }
    }

    /// `v` when `ok` (and finite), else the error that it must be `{words} lo and hi`.
    fn range(&self, v: f64, ok: bool, words: &str, lo: f64, hi: f64) -> Result<f64, FlagError> {
        if v.is_finite() && ok {
            return Ok(v);
        }
        let (lo, hi) = (self.with_unit(number(lo)), self.with_unit(number(hi)));
        self.fail(format!("{words} {lo} and {hi}"), number(v))
    }

    /// `v`, which must lie in `lo..=hi`.
    pub fn within(&self, v: f64, lo: f64, hi: f64) -> Result<f64, FlagError> {
        self.range(v, (lo..=hi).contains(&v), "between", lo, hi)
    }

    /// `v`, which must lie strictly between `lo` and `hi`.
    pub fn between(&self, v: f64, lo: f64, hi: f64) -> Result<f64, FlagError> {
        self.range(v, v > lo && v < hi, "strictly between", lo, hi)
    }

    /// `v`, which must be above 0 and at most `hi` (a rate, a focal length, a duration).
    pub fn positive_up_to(&self, v: f64, hi: f64) -> Result<f64, FlagError> {
        self.above(v, 0.0)?;
        self.within(v, 0.0, hi)
    }

    /// A count `n`, which must lie in `lo..=hi`.
    pub fn count(&self, n: usize, lo: usize, hi: usize) -> Result<usize, FlagError> {
        if (lo..=hi).contains(&n) {
            Ok(n)
        } else if hi == usize::MAX {
            self.fail(format!("at least {}", self.with_unit(lo)), n)
        } else {
            self.fail(
                format!("{} to {}", self.with_unit(lo), self.with_unit(hi)),
                n,
            )
        }
    }
}

/// Parses `--rect x,y,w,h` (whole pixels, `w, h > 0`): clap's value parser for every
/// binary that takes a rectangle.
pub fn parse_rect(s: &str) -> Result<lk_tracker::Rect, String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|p| p.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}` is not x,y,w,h in whole, non-negative pixels"))?;
    match *v.as_slice() {
        [x, y, w, h] if w > 0 && h > 0 => Ok(lk_tracker::Rect::new(x, y, w, h)),
        [_, _, _, _] => Err(format!("`{s}`: the width and height must be positive")),
        _ => Err(format!("`{s}` is not x,y,w,h (4 integers)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_flag_and_its_units() {
        let e = flag("--rolling-shutter-ms", "ms")
            .at_least(-5.0, 0.0)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "--rolling-shutter-ms must be >= 0 ms, got -5 ms"
        );
        let e = flag("--trials", "").count(0, 1, usize::MAX).unwrap_err();
        assert_eq!(e.to_string(), "--trials must be at least 1, got 0");
        let e = flag("--huber", "").within(5.0, 0.0, 1.0).unwrap_err();
        assert_eq!(e.to_string(), "--huber must be between 0 and 1, got 5");
        let e = flag("--fps", "Hz").within(1e300, 0.0, 1000.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--fps must be between 0 Hz and 1000 Hz, got 1e300 Hz"
        );
    }

    #[test]
    fn rectangles_parse_and_empty_or_short_ones_are_refused() {
        let r = parse_rect("1, 2,30,40").unwrap();
        assert_eq!((r.x, r.y, r.width, r.height), (1, 2, 30, 40));
        assert!(parse_rect("1,2,0,4").unwrap_err().contains("positive"));
        assert!(parse_rect("1,2,3").unwrap_err().contains("4 integers"));
        assert!(parse_rect("-1,2,3,4").unwrap_err().contains("non-negative"));
    }

    #[test]
    fn non_finite_values_are_refused_and_bounds_are_inclusive_as_named() {
        let f = flag("--fps", "Hz");
        assert!(f.above(f64::NAN, 0.0).is_err());
        assert!(f.above(f64::INFINITY, 0.0).is_err());
        assert!(f.above(0.0, 0.0).is_err());
        assert_eq!(f.at_least(0.0, 0.0), Ok(0.0));
        assert_eq!(f.within(1000.0, 0.0, 1000.0), Ok(1000.0));
        assert!(f.between(1000.0, 0.0, 1000.0).is_err());
        assert_eq!(flag("--sequences", "").count(10, 1, 10), Ok(10));
        assert_eq!(
            flag("--sequences", "")
                .count(11, 1, 10)
                .unwrap_err()
                .to_string(),
            "--sequences must be 1 to 10, got 11"
        );
    }
}

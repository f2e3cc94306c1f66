//! The measurement log (t, u, phi) of the oscillation phase, and its CSV form.
//!
//! CSV: header `t_s,u,phi`, one row per control step, `u` the leg command (embodied
//! units), `phi` the line's normalized image row (y down: positive below the optical
//! axis), empty between camera frames. Time 0 is 4 s before the oscillation starts, so
//! the identification's loss interval `[4 s, T]` sees no initial actuator state.

use std::fmt::Write as _;

use crate::error::{Error, Result};

/// Control steps and camera frames of one measurement. Row `k` is time `k dt_s`; in the
/// CSV form it is line `k + 2` (after the header), which is the line errors name.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct MeasurementLog {
    /// Control step (s).
    pub dt_s: f64,
    /// Leg command per step (embodied units), held over the step.
    pub u: Vec<f64>,
    /// The line's normalized image row at the steps with a camera frame.
    pub phi: Vec<Option<f64>>,
}

/// Relative tolerance on the uniformity of the time column.
const GRID_TOLERANCE: f64 = 1e-3;

fn parse_number(field: &str, what: &str, line: usize) -> Result<f64> {
    let v: f64 = field
        .trim()
        .parse()
        .map_err(|_| Error::log(line, format!("{what} `{}` is not a number", field.trim())))?;
    if !v.is_finite() {
        return Err(Error::log(
            line,
            format!("{what} `{}` is not finite", field.trim()),
        ));
    }
    Ok(v)
}

impl MeasurementLog {
    /// Number of control steps.
    pub fn len(&self) -> usize {
        self.u.len()
    }

    /// `true` when the log has no steps.
    pub fn is_empty(&self) -> bool {
        self.u.is_empty()
    }

    /// Duration `(len - 1) dt` (s).
    pub fn duration_s(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.dt_s
    }

    /// Peak-to-peak `phi` over the frames at or after `from_s`: the oscillation's extent
    /// in units of `d`, so times `d_embodied` it is the push displacement `d_m` (3.25).
    /// `None` without frames there.
    pub fn phi_peak_to_peak(&self, from_s: f64) -> Option<f64> {
        let k0 = (from_s / self.dt_s).ceil().max(0.0) as usize;
        let (lo, hi) = self
            .phi
            .iter()
            .skip(k0)
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            });
        (hi >= lo).then_some(hi - lo)
    }

    /// Checks the invariants a parsed or recorded log must hold.
    ///
    /// # Errors
    /// [`Error::InvalidLog`] naming the CSV line of the first bad row.
    pub fn validate(&self) -> Result<()> {
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(Error::log(
                0,
                format!("control step dt_s = {} must be positive", self.dt_s),
            ));
        }
        if self.u.len() != self.phi.len() {
            return Err(Error::log(
                0,
                format!(
                    "{} commands but {} phi entries",
                    self.u.len(),
                    self.phi.len()
                ),
            ));
        }
        for (k, (u, p)) in self.u.iter().zip(&self.phi).enumerate() {
            if !u.is_finite() || p.is_some_and(|p| !p.is_finite()) {
                return Err(Error::log(k + 2, "non-finite value"));
            }
        }
        Ok(())
    }

    /// Parses the CSV form (see the module docs).
    ///
    /// # Errors
    /// [`Error::InvalidLog`] naming the line: a missing or different header, a field that
    /// is not a number, a wrong field count, time that does not increase or is not on a
    /// uniform grid, fewer than two rows.
    pub fn from_csv(text: &str) -> Result<Self> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((hi, header)) = lines.next() else {
            return Err(Error::log(1, "empty file; expected the header `t_s,u,phi`"));
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != ["t_s", "u", "phi"] {
            return Err(Error::log(
                hi + 1,
                format!("expected the header `t_s,u,phi`, found `{}`", header.trim()),
            ));
        }
        let (mut t, mut u, mut phi) = (Vec::new(), Vec::new(), Vec::new());
        let mut last_line = hi + 1;
        for (i, line) in lines {
            let n = i + 1;
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 3 {
                return Err(Error::log(
                    n,
                    format!("expected 3 fields `t_s,u,phi`, found {}", f.len()),
                ));
            }
            let ts = parse_number(f[0], "t_s", n)?;
            if let Some(&prev) = t.last() {
                if ts <= prev {
                    return Err(Error::log(
                        n,
                        format!("time {ts} s does not increase (previous row {prev} s)"),
                    ));
                }
            }
            t.push(ts);
            u.push(parse_number(f[1], "u", n)?);
            phi.push(if f[2].trim().is_empty() {
                None
            } else {
                Some(parse_number(f[2], "phi", n)?)
            });
            last_line = n;
        }
        if t.len() < 2 {
            return Err(Error::log(last_line, "need at least two rows of data"));
        }
        let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
        for (k, &tk) in t.iter().enumerate() {
            let expect = t[0] + k as f64 * dt;
            if (tk - expect).abs() > GRID_TOLERANCE * dt {
                return Err(Error::log(
                    k + 2,
                    format!(
                        "time {tk} s is off the uniform control grid of {dt} s (expected {expect} s); write one row per control step"
                    ),
                ));
            }
        }
        Ok(Self { dt_s: dt, u, phi })
    }

    /// Reads and parses a CSV file.
    ///
    /// # Errors
    /// As [`MeasurementLog::from_csv`], and [`Error::InvalidLog`] (line 0) when the file
    /// cannot be read.
    pub fn read_csv(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::log(0, format!("cannot read {}: {e}", path.display())))?;
        Self::from_csv(&text)
    }

    /// The CSV form (time to the microsecond, values with 12 significant digits).
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.len() * 32 + 16);
        s.push_str("t_s,u,phi\n");
        for (k, (u, p)) in self.u.iter().zip(&self.phi).enumerate() {
            let t = k as f64 * self.dt_s;
            // Writing into a String cannot fail.
            let _ = match p {
                Some(p) => writeln!(s, "{t:.6},{u:.12e},{p:.12e}"),
                None => writeln!(s, "{t:.6},{u:.12e},"),
            };
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> String {
        "t_s,u,phi\n0.000,1.0,0.1\n0.001,2.0,\n0.002,3.0,0.2\n".to_string()
    }

    #[test]
    fn round_trip_keeps_every_value() {
        let log = MeasurementLog::from_csv(&good()).unwrap();
        assert!((log.dt_s - 1e-3).abs() < 1e-12);
        assert_eq!(log.u, vec![1.0, 2.0, 3.0]);
        assert_eq!(log.phi, vec![Some(0.1), None, Some(0.2)]);
        let again = MeasurementLog::from_csv(&log.to_csv()).unwrap();
        assert_eq!(again.u, log.u);
        assert_eq!(again.phi, log.phi);
    }

    fn line_of(text: &str) -> usize {
        match MeasurementLog::from_csv(text) {
            Err(Error::InvalidLog { line, .. }) => line,
            other => panic!("expected InvalidLog, got {other:?}"),
        }
    }

    #[test]
    fn malformed_csv_names_the_line() {
        assert_eq!(line_of("0.000,1.0,0.1\n0.001,2.0,\n"), 1, "missing header");
        assert_eq!(
            line_of("t_s,u,phi\n0.000,1.0,0.1\n0.001,abc,\n"),
            3,
            "text in a number"
        );
        assert_eq!(
            line_of("t_s,u,phi\n0.000,1.0,0.1\n0.001,2.0,\n0.001,2.0,\n"),
            4,
            "time repeats"
        );
        assert_eq!(
            line_of("t_s,u,phi\n0.000,1.0,0.1\n0.002,2.0,\n0.001,2.0,\n"),
            4,
            "time goes back"
        );
        assert_eq!(line_of("t_s,u,phi\n0.000,1.0\n"), 2, "missing field");
        assert_eq!(
            line_of("t_s,u,phi\n0.000,1,0.1\n0.001,1,\n0.002,1,\n0.0035,1,\n0.004,1,\n"),
            5,
            "off grid"
        );
    }
}

//! TUM trajectory files, the format `evo` reads: one pose per line,
//! `t tx ty tz qx qy qz qw` (time in seconds, position, orientation quaternion with `w`
//! last), separated by spaces; `#` starts a comment line.
//!
//! Times are written as exact decimals of the nanosecond stamp and parsed back exactly,
//! and coordinates with the shortest representation that round-trips, so
//! [`write_tum`] followed by [`read_tum`] returns the same stamps and positions bit for
//! bit (orientations within the rounding of re-normalizing the quaternion).

use std::fmt::Write as _;
use std::path::Path;

use embodied_core::so3::{quat_from_xyzw, quat_to_xyzw};
use nalgebra::Vector3;

use crate::msg::Pose;
use crate::{Error, Result};

/// Formats a nanosecond stamp as exact decimal seconds (`-1.500000000`).
pub fn format_seconds(stamp_ns: i64) -> String {
    let sign = if stamp_ns < 0 { "-" } else { "" };
    let abs = stamp_ns.unsigned_abs();
    format!("{sign}{}.{:09}", abs / 1_000_000_000, abs % 1_000_000_000)
}

/// Parses decimal seconds into nanoseconds: exactly for plain decimals (up to 9
/// fractional digits; further digits are rounded), through `f64` for exponent notation.
pub fn parse_seconds(s: &str) -> Option<i64> {
    let s = s.trim();
    let (neg, body) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let plain = !body.is_empty() && body.bytes().all(|b| b.is_ascii_digit() || b == b'.');
    if !plain {
        let v: f64 = s.parse().ok()?;
        let ns = (v * 1e9).round();
        return (ns.is_finite() && ns.abs() < 9.2e18).then_some(ns as i64);
    }
    let (int, frac) = body.split_once('.').unwrap_or((body, ""));
    if frac.contains('.') || (int.is_empty() && frac.is_empty()) {
        return None;
    }
    let int: i64 = if int.is_empty() { 0 } else { int.parse().ok()? };
    let mut frac_ns: i64 = 0;
    for (i, b) in frac.bytes().take(9).enumerate() {
        frac_ns += i64::from(b - b'0') * 10i64.pow(8 - i as u32);
    }
    if frac.as_bytes().get(9).is_some_and(|&b| b >= b'5') {
        frac_ns += 1;
    }
    let ns = int.checked_mul(1_000_000_000)?.checked_add(frac_ns)?;
    Some(if neg { -ns } else { ns })
}

/// Parses TUM text; `path` is only used in error messages. Poses get `frame_id`.
///
/// # Errors
/// [`Error::Parse`] with the line number for a line that is not 8 numbers or whose
/// quaternion is zero or non-finite.
pub fn parse_tum(text: &str, path: &Path, frame_id: &str) -> Result<Vec<Pose>> {
    let mut poses = Vec::new();
    for (line_no, line) in crate::text::data_lines(text) {
        let fields: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|f| !f.is_empty())
            .collect();
        if fields.len() != 8 {
            return Err(Error::parse(
                path,
                line_no,
                format!(
                    "expected 8 fields `t tx ty tz qx qy qz qw`, found {}",
                    fields.len()
                ),
            ));
        }
        let stamp_ns = parse_seconds(fields[0]).ok_or_else(|| {
            Error::parse(
                path,
                line_no,
                format!("time `{}` is not a number of seconds", fields[0]),
            )
        })?;
        let mut v = [0.0f64; 7];
        for (slot, f) in v.iter_mut().zip(&fields[1..]) {
            *slot = f
                .parse()
                .map_err(|_| Error::parse(path, line_no, format!("`{f}` is not a number")))?;
        }
        let orientation = quat_from_xyzw([v[3], v[4], v[5], v[6]])
            .map_err(|e| Error::parse(path, line_no, format!("quaternion: {e}")))?;
        poses.push(Pose {
            stamp_ns,
            frame_id: frame_id.to_string(),
            position: Vector3::new(v[0], v[1], v[2]),
            orientation,
        });
    }
    Ok(poses)
}

/// Reads a TUM trajectory file (poses get `frame_id` `world`).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, otherwise as [`parse_tum`].
pub fn read_tum(path: impl AsRef<Path>) -> Result<Vec<Pose>> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_tum(&text, path, "world")
}

/// Formats poses as TUM text (no header line, which `evo` does not need).
pub fn format_tum(poses: &[Pose]) -> String {
    let mut out = String::new();
    for p in poses {
        let [qx, qy, qz, qw] = quat_to_xyzw(&p.orientation);
        let _ = writeln!(
            out,
            "{} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            format_seconds(p.stamp_ns),
            p.position.x,
            p.position.y,
            p.position.z,
            qx,
            qy,
            qz,
            qw
        );
    }
    out
}

/// Writes poses to a TUM trajectory file.
///
/// # Errors
/// [`Error::Io`] when the file cannot be written.
pub fn write_tum(path: impl AsRef<Path>, poses: &[Pose]) -> Result<()> {
    let path = path.as_ref();
    std::fs::write(path, format_tum(poses)).map_err(|e| Error::io(path, e))
}

/// Orientations `R_0j` (quaternions `[w, x, y, z]`) as poses at the origin, frame `j`
/// stamped `round(j * 1e9 / fps_hz)` ns, with `frame_id`.
///
/// # Errors
/// [`Error::InvalidArgument`] for a rate that is not positive and finite, or an
/// orientation that is not a finite non-zero quaternion (naming its index).
pub fn orientation_poses(
    orientations: &[[f64; 4]],
    fps_hz: f64,
    frame_id: &str,
) -> Result<Vec<Pose>> {
    crate::video::check_fps(fps_hz)?;
    orientations
        .iter()
        .enumerate()
        .map(|(j, q)| {
            let orientation = embodied_core::so3::quat_from_wxyz(*q)
                .map_err(|e| Error::invalid("orientations", format!("orientation {j}: {e}")))?;
            Ok(Pose {
                stamp_ns: (j as f64 * 1e9 / fps_hz).round() as i64,
                frame_id: frame_id.to_string(),
                position: Vector3::zeros(),
                orientation,
            })
        })
        .collect()
}

/// Writes orientations `R_0j` (`[w, x, y, z]`, frame `j` at `j / fps_hz`, position 0) as
/// a TUM trajectory, the form `evo` compares orientation estimates in.
///
/// # Errors
/// As [`orientation_poses`], and [`Error::Io`] when the file cannot be written.
pub fn write_orientations_tum(
    path: impl AsRef<Path>,
    orientations: &[[f64; 4]],
    fps_hz: f64,
) -> Result<()> {
    write_tum(path, &orientation_poses(orientations, fps_hz, "camera0")?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn seconds_format_and_parse_exactly() {
        for ns in [
            0,
            1,
            -1,
            999_999_999,
            -1_500_000_000,
            1_403_636_579_763_555_584,
        ] {
            assert_eq!(parse_seconds(&format_seconds(ns)), Some(ns), "{ns}");
        }
        assert_eq!(format_seconds(-1_500_000_000), "-1.500000000");
        assert_eq!(parse_seconds("1.5"), Some(1_500_000_000));
        assert_eq!(parse_seconds("1e-3"), Some(1_000_000));
        assert_eq!(parse_seconds("0.0000000015"), Some(2));
        assert_eq!(parse_seconds("abc"), None);
        assert_eq!(parse_seconds("1.2.3"), None);
        assert_eq!(parse_seconds("."), None);
    }

    #[test]
    fn tum_round_trip_is_bit_exact() {
        let poses: Vec<Pose> = (0..5)
            .map(|i| Pose {
                stamp_ns: 1_000_000_007 * i - 3,
                frame_id: "world".into(),
                position: Vector3::new(0.1 * i as f64, -1.0 / 3.0, 1e-17),
                orientation: UnitQuaternion::from_euler_angles(0.1 * i as f64, 0.2, -0.3),
            })
            .collect();
        let back = parse_tum(&format_tum(&poses), Path::new("mem"), "world").unwrap();
        assert_eq!(back.len(), poses.len());
        for (a, b) in poses.iter().zip(&back) {
            assert_eq!(a.stamp_ns, b.stamp_ns);
            assert_eq!(a.position, b.position);
            assert!(a.orientation.angle_to(&b.orientation) < 1e-15);
        }
    }

    #[test]
    fn orientations_read_back_at_their_frame_times() {
        let fps = 30.0;
        let truth: Vec<UnitQuaternion<f64>> = (0..4)
            .map(|j| UnitQuaternion::from_euler_angles(0.0, 0.05 * j as f64, 0.0))
            .collect();
        let wxyz: Vec<[f64; 4]> = truth.iter().map(embodied_core::so3::quat_to_wxyz).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("o.txt");
        write_orientations_tum(&path, &wxyz, fps).unwrap();
        let back = read_tum(&path).unwrap();
        assert_eq!(back.len(), 4);
        for (j, (p, q)) in back.iter().zip(&truth).enumerate() {
            // Frame j at j / fps: 0, 33 333 333, 66 666 667, 100 000 000 ns.
            assert_eq!(p.stamp_ns, (j as f64 * 1e9 / fps).round() as i64);
            assert_eq!(p.position, Vector3::zeros());
            assert!(p.orientation.angle_to(q) < 1e-12);
        }
        assert_eq!(back[2].stamp_ns, 66_666_667);
    }

    #[test]
    fn bad_orientations_and_rates_are_named() {
        let e = orientation_poses(&[[1.0, 0.0, 0.0, 0.0], [0.0; 4]], 30.0, "c").unwrap_err();
        assert!(e.to_string().contains("orientation 1"), "{e}");
        let e = orientation_poses(&[[1.0, 0.0, 0.0, 0.0]], 0.0, "c").unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument { name: "fps_hz", .. }),
            "{e}"
        );
    }

    #[test]
    fn bad_lines_report_their_number() {
        let e = parse_tum("# c\n0 1 2 3 0 0 0 1\n1 2 3\n", Path::new("t.txt"), "w").unwrap_err();
        assert!(matches!(e, Error::Parse { line: 3, .. }), "{e}");
        let e = parse_tum("0 1 2 3 0 0 0 0\n", Path::new("t.txt"), "w").unwrap_err();
        assert!(matches!(e, Error::Parse { line: 1, .. }), "{e}");
    }
}

//! Gyroflow `.gcsv` gyro logs: angular velocities that Gyroflow loads next to a video to
//! stabilize it, here made from a sequence of estimated camera orientations.
//!
//! Gyroflow's reference frame, with the lens pointing forward, has x up, y left and z
//! backwards (Gyroflow's documentation, "IMU orientation"), and letter `i` of the
//! `orientation` string names the written axis that becomes Gyroflow's axis `i`, lower
//! case negated (telemetry-parser's `Vector3::orient`; its CAMM reader, whose rates are in
//! the same x-right/y-down/z-forward camera frame, uses this string too). So up = -y,
//! left = -x, back = -z: [`GCSV_ORIENTATION`] = `yxz`.

use std::fmt::Write as _;
use std::path::Path;

use embodied_core::so3;

use crate::{Error, Result};

/// The `.gcsv` orientation string for rates written in the camera frame (x right, y down,
/// z forward).
pub const GCSV_ORIENTATION: &str = "yxz";

/// What a `.gcsv` log says besides its rates.
#[derive(Debug, Clone, PartialEq)]
pub struct GcsvHeader<'a> {
    /// The video the log belongs to (`videofilename`).
    pub video_name: &'a str,
    /// The camera's rolling-shutter readout time, first row to last, top to bottom (s);
    /// written as `frame_readout_time` (ms) when positive, which Gyroflow uses for its
    /// rolling-shutter correction.
    pub readout_s: Option<f64>,
}

/// Formats the `.gcsv` log of the angular velocities between consecutive orientations
/// `R_0j` (`[w, x, y, z]`): `omega_j = log(R_{0,j-1}^T R_{0,j}) fps_hz` (rad/s, camera
/// frame of frame `j - 1`), stamped at the midpoint `(j - 1/2) / fps_hz`.
///
/// # Errors
/// [`Error::InvalidArgument`] for a rate that is not positive and finite, or an
/// orientation that is not a finite non-zero quaternion (naming its index).
pub fn format_gcsv(
    orientations: &[[f64; 4]],
    fps_hz: f64,
    header: &GcsvHeader<'_>,
) -> Result<String> {
    crate::video::check_fps(fps_hz)?;
    let quat = |j: usize, q: [f64; 4]| {
        so3::quat_from_wxyz(q)
            .map_err(|e| Error::invalid("orientations", format!("orientation {j}: {e}")))
    };
    let mut out = String::new();
    // Writing to a String cannot fail; the results of writeln! are discarded.
    let _ = writeln!(out, "GYROFLOW IMU LOG");
    let _ = writeln!(out, "version,1.3");
    let _ = writeln!(out, "id,embodied_amc_stabilize");
    let _ = writeln!(out, "orientation,{GCSV_ORIENTATION}");
    let _ = writeln!(
        out,
        "note,angular velocity estimated from the images by amc-stabilize (camera frame: x right y down z forward)"
    );
    let _ = writeln!(out, "vendor,embodied");
    let _ = writeln!(out, "videofilename,{}", header.video_name);
    if let Some(readout) = header.readout_s.filter(|r| r.is_finite() && *r > 0.0) {
        let _ = writeln!(out, "frame_readout_time,{:.3}", readout * 1000.0);
        let _ = writeln!(out, "frame_readout_direction,0");
    }
    let _ = writeln!(out, "tscale,0.001");
    let _ = writeln!(out, "gscale,1.0");
    let _ = writeln!(out, "t,gx,gy,gz");
    for (j, w) in orientations.windows(2).enumerate() {
        let q0 = quat(j, w[0])?;
        let q1 = quat(j + 1, w[1])?;
        let omega = so3::log_quat(&(q0.inverse() * q1)) * fps_hz;
        let t_ms = (j as f64 + 0.5) / fps_hz * 1000.0;
        let _ = writeln!(
            out,
            "{t_ms:.3},{:.6},{:.6},{:.6}",
            omega.x, omega.y, omega.z
        );
    }
    Ok(out)
}

/// Writes the `.gcsv` log of [`format_gcsv`] to `path`.
///
/// # Errors
/// As [`format_gcsv`], and [`Error::Io`] when the file cannot be written.
pub fn write_gcsv(
    path: impl AsRef<Path>,
    orientations: &[[f64; 4]],
    fps_hz: f64,
    header: &GcsvHeader<'_>,
) -> Result<()> {
    let path = path.as_ref();
    let text = format_gcsv(orientations, fps_hz, header)?;
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn rows(text: &str) -> Vec<[f64; 4]> {
        let body = text.split("\nt,gx,gy,gz\n").nth(1).unwrap();
        body.lines()
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                [v[0], v[1], v[2], v[3]]
            })
            .collect()
    }

    #[test]
    fn a_constant_turn_gives_its_rate_at_the_frame_midpoints() {
        // A camera turning at omega (camera frame, rad/s): R_0j = exp(omega j / fps).
        let omega = Vector3::new(0.3, -1.2, 0.05);
        let fps = 50.0;
        let q: Vec<[f64; 4]> = (0..6)
            .map(|j| so3::quat_to_wxyz(&so3::exp_quat(&(omega * (j as f64 / fps)))))
            .collect();
        let header = GcsvHeader {
            video_name: "v.mp4",
            readout_s: None,
        };
        let text = format_gcsv(&q, fps, &header).unwrap();
        assert!(text.contains("\norientation,yxz\n"));
        assert!(text.contains("\nvideofilename,v.mp4\n"));
        assert!(!text.contains("frame_readout_time"));
        let r = rows(&text);
        assert_eq!(r.len(), 5);
        for (j, row) in r.iter().enumerate() {
            assert!((row[0] - (j as f64 + 0.5) * 20.0).abs() < 1e-9, "{row:?}");
            for k in 0..3 {
                assert!((row[k + 1] - omega[k]).abs() < 2e-6, "{row:?}");
            }
        }
    }

    #[test]
    fn readout_time_is_written_in_milliseconds() {
        let q = [so3::quat_to_wxyz(&UnitQuaternion::identity()); 2];
        let header = GcsvHeader {
            video_name: "v",
            readout_s: Some(0.0125),
        };
        let text = format_gcsv(&q, 30.0, &header).unwrap();
        assert!(text.contains("\nframe_readout_time,12.500\nframe_readout_direction,0\n"));
        let global = GcsvHeader {
            readout_s: Some(0.0),
            ..header
        };
        assert!(!format_gcsv(&q, 30.0, &global).unwrap().contains("readout"));
    }

    #[test]
    fn bad_input_is_named() {
        let header = GcsvHeader {
            video_name: "v",
            readout_s: None,
        };
        let q = [[1.0, 0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0, 0.0]];
        let e = format_gcsv(&q, 30.0, &header).unwrap_err();
        assert!(e.to_string().contains("orientation 1"), "{e}");
        let e = format_gcsv(&q[..1], -1.0, &header).unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument { name: "fps_hz", .. }),
            "{e}"
        );
        let dir = tempfile::tempdir().unwrap();
        let e = write_gcsv(dir.path().join("no/such/dir.gcsv"), &q[..1], 30.0, &header);
        assert!(matches!(e, Err(Error::Io { .. })));
    }

    /// The `.gcsv` log as Gyroflow reads it. Gyroflow's reference frame, for a camera whose
    /// lens points forward, has x up, y left and z backwards (Gyroflow's documentation, "IMU
    /// orientation"), and it reads the file's `orientation` string as telemetry-parser's
    /// `Vector3::orient` does: letter `i` names the written axis that becomes Gyroflow's axis
    /// `i`, a lower-case letter negated. Three known turns of our camera (x right, y down,
    /// z forward) must come out about the right Gyroflow axes with the right signs.
    #[test]
    fn gcsv_rates_reach_gyroflow_about_its_own_axes() {
        let fps = 50.0;
        let rate = 0.5; // rad/s
        // Gyroflow's axes in our camera coordinates.
        let gyroflow_axes = [
            Vector3::new(0.0, -1.0, 0.0), // x: up
            Vector3::new(-1.0, 0.0, 0.0), // y: left
            Vector3::new(0.0, 0.0, -1.0), // z: backwards
        ];
        // Panning right (about +y, down), tilting up (about +x, right), rolling clockwise as
        // the camera sees it (about +z, forward).
        for (name, axis) in [
            ("pan right", Vector3::y()),
            ("tilt up", Vector3::x()),
            ("roll", Vector3::z()),
        ] {
            let orientations: Vec<[f64; 4]> = (0..6)
                .map(|j| {
                    let q = UnitQuaternion::from_scaled_axis(axis * (rate * j as f64 / fps));
                    [q.w, q.i, q.j, q.k]
                })
                .collect();
            let header = GcsvHeader {
                video_name: "turn.mp4",
                readout_s: None,
            };
            let text = format_gcsv(&orientations, fps, &header).unwrap();
            let orientation = text
                .lines()
                .find_map(|l| l.strip_prefix("orientation,"))
                .unwrap()
                .as_bytes()
                .to_vec();
            assert_eq!(orientation.len(), 3, "{text}");
            let rows: Vec<[f64; 3]> = text
                .lines()
                .skip_while(|l| *l != "t,gx,gy,gz")
                .skip(1)
                .map(|l| {
                    let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                    [v[1], v[2], v[3]]
                })
                .collect();
            assert_eq!(rows.len(), 5);
            let truth = axis * rate;
            for written in rows {
                let read = |letter: u8| -> f64 {
                    let k = (letter.to_ascii_lowercase() - b'x') as usize;
                    let sign = if letter.is_ascii_uppercase() {
                        1.0
                    } else {
                        -1.0
                    };
                    sign * written[k]
                };
                for (i, gyroflow_axis) in gyroflow_axes.iter().enumerate() {
                    let expected = truth.dot(gyroflow_axis);
                    let got = read(orientation[i]);
                    assert!(
                        (got - expected).abs() < 1e-6,
                        "{name}: Gyroflow axis {i} reads {got}, the turn is {expected} rad/s"
                    );
                }
            }
        }
    }
}

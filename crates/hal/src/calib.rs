//! Camera intrinsics from calibration files: ROS `camera_info` YAML (what
//! `camera_calibration` writes and `camera_info_manager` loads), OpenCV FileStorage YAML
//! (`%YAML:1.0` with `!!opencv-matrix` maps) and EuRoC `sensor.yaml`.
//!
//! Files are read into a [`Calibration`] that keeps everything they say, including
//! distortion that `embodied-core` has no model for; [`Calibration::camera`] then turns it
//! into an [`embodied_core::camera::Camera`]: a pinhole when there is no distortion (or
//! all its coefficients are zero), a Kannala–Brandt fisheye for `equidistant`, a
//! radial-tangential [`RadTan`] for `plumb_bob` / `radial-tangential` (4 or 5
//! coefficients, or OpenCV's longer forms whose extra coefficients are zero), and
//! [`Error::UnsupportedDistortion`] when `rational_polynomial` (k4..k6), thin-prism or
//! tilt coefficients are non-zero.

use std::path::Path;

use embodied_core::camera::{Camera, CameraModel, KannalaBrandt, Pinhole, RadTan, UndistortMap};
use nalgebra::{Matrix3, Matrix4, Rotation3};
use yaml_rust2::{Yaml, YamlLoader};

use crate::{Error, Result};

/// A lens distortion model, as named in calibration files.
#[derive(Debug, Clone, PartialEq)]
pub enum Distortion {
    /// No distortion (a rectified or ideal camera).
    None,
    /// `plumb_bob` / `radtan` / `radial-tangential` / `rational_polynomial` / OpenCV's
    /// standard model: `[k1, k2, p1, p2, k3, ...]` as written (OpenCV writes 4, 5, 8, 12
    /// or 14: `k4, k5, k6` rational, `s1..s4` thin prism, `tau_x, tau_y` tilt).
    PlumbBob(Vec<f64>),
    /// `equidistant` (Kannala–Brandt, OpenCV fisheye): `[k1, k2, k3, k4]`.
    Equidistant([f64; 4]),
}

/// Intrinsics and image size as a calibration file gives them.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Focal length x (pixels).
    pub fx: f64,
    /// Focal length y (pixels).
    pub fy: f64,
    /// Principal point x (pixels).
    pub cx: f64,
    /// Principal point y (pixels).
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
    /// The camera's name, when the file gives one.
    pub name: Option<String>,
    /// `body_from_camera` (EuRoC `T_BS`), when the file gives it.
    pub body_from_camera: Option<Matrix4<f64>>,
}

impl Calibration {
    /// The `embodied-core` camera of this calibration.
    ///
    /// `plumb_bob` coefficients `[k1, k2, p1, p2]` (EuRoC, Kalibr) and
    /// `[k1, k2, p1, p2, k3]` give a [`RadTan`]; longer lists (8: rational, 12: thin
    /// prism, 14: tilted) do too when every coefficient after `k3` is zero, since the
    /// model is then the same. All-zero coefficients give a [`Pinhole`].
    ///
    /// # Errors
    /// [`Error::UnsupportedDistortion`] for a non-zero coefficient after `k3` (naming
    /// `rational_polynomial`, or `plumb_bob` with thin-prism / tilt terms) or a
    /// coefficient count other than 0, 4, 5, 8, 12 or 14; [`Error::Image`] (carrying the
    /// core's `InvalidArgument`) for non-positive focal lengths, non-finite values or a
    /// zero image size.
    pub fn camera(&self) -> Result<Camera> {
        let pinhole = || Pinhole::new(self.fx, self.fy, self.cx, self.cy);
        let cam = match &self.distortion {
            Distortion::None => Camera::new(self.width, self.height, pinhole()?)?,
            Distortion::PlumbBob(k) if k.iter().all(|&c| c == 0.0) => {
                Camera::new(self.width, self.height, pinhole()?)?
            }
            Distortion::PlumbBob(k) => {
                let unsupported = |model: &str| Error::UnsupportedDistortion {
                    model: model.to_string(),
                    coefficients: k.clone(),
                };
                let d = match k.as_slice() {
                    [k1, k2, p1, p2] => [*k1, *k2, *p1, *p2, 0.0],
                    [k1, k2, p1, p2, k3, rest @ ..]
                        if matches!(rest.len(), 0 | 3 | 7 | 9)
                            && rest.iter().all(|&c| c == 0.0) =>
                    {
                        [*k1, *k2, *p1, *p2, *k3]
                    }
                    [_, _, _, _, _, rest @ ..] if matches!(rest.len(), 3 | 7 | 9) => {
                        return Err(if rest[3..].iter().any(|&c| c != 0.0) {
                            unsupported("plumb_bob with thin-prism or tilt coefficients")
                        } else {
                            unsupported("rational_polynomial")
                        });
                    }
                    _ => {
                        return Err(unsupported(&format!(
                            "plumb_bob with {} coefficients (expected 4, 5, 8, 12 or 14)",
                            k.len()
                        )));
                    }
                };
                Camera::new(
                    self.width,
                    self.height,
                    RadTan::new(self.fx, self.fy, self.cx, self.cy, d)?,
                )?
            }
            Distortion::Equidistant(k) => Camera::new(
                self.width,
                self.height,
                KannalaBrandt::new(self.fx, self.fy, self.cx, self.cy, *k)?,
            )?,
        };
        Ok(cam)
    }
}

/// Parses YAML text, accepting OpenCV's non-standard `%YAML:1.0` directive.
fn load_yaml(path: &Path, text: &str) -> Result<Yaml> {
    // OpenCV writes `%YAML:1.0` (not valid YAML 1.2): drop that directive line. Its
    // `!!opencv-matrix` tags on maps are ignored by the loader, leaving plain maps.
    let body = match text.trim_start().strip_prefix("%YAML:") {
        Some(rest) => rest.split_once('\n').map_or("", |(_, after)| after),
        None => text,
    };
    let docs = YamlLoader::load_from_str(body).map_err(|e| Error::Yaml {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    docs.into_iter().next().ok_or_else(|| Error::Yaml {
        path: path.to_path_buf(),
        reason: "the file holds no YAML document".to_string(),
    })
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

fn as_f64(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Real(_) => y.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn number_list(path: &Path, key: &str, y: &Yaml) -> Result<Vec<f64>> {
    let Some(items) = y.as_vec() else {
        return Err(Error::parse(
            path,
            0,
            format!("`{key}` must be a list of numbers"),
        ));
    };
    items
        .iter()
        .map(|v| {
            as_f64(v).ok_or_else(|| {
                Error::parse(
                    path,
                    0,
                    format!("`{key}` holds {v:?}, which is not a number"),
                )
            })
        })
        .collect()
}

/// The data of a matrix written as `{rows, cols, data}` (ROS, OpenCV) or a plain list.
fn matrix(path: &Path, doc: &Yaml, key: &str) -> Result<Option<(usize, usize, Vec<f64>)>> {
    let y = &doc[key];
    if y.is_badvalue() || y.is_null() {
        return Ok(None);
    }
    if y.as_vec().is_some() {
        let data = number_list(path, key, y)?;
        return Ok(Some((1, data.len(), data)));
    }
    let data = number_list(path, &format!("{key}.data"), &y["data"])?;
    let dim = |k: &str| y[k].as_i64().and_then(|v| usize::try_from(v).ok());
    let (rows, cols) = match (dim("rows"), dim("cols")) {
        (Some(r), Some(c)) => (r, c),
        _ => (1, data.len()),
    };
    if rows.checked_mul(cols) != Some(data.len()) {
        return Err(Error::parse(
            path,
            0,
            format!(
                "`{key}` says {rows} x {cols} but holds {} numbers",
                data.len()
            ),
        ));
    }
    Ok(Some((rows, cols, data)))
}

fn size(path: &Path, doc: &Yaml, key: &str) -> Result<usize> {
    doc[key]
        .as_i64()
        .and_then(|v| usize::try_from(v).ok())
        .filter(|&v| v > 0)
        .ok_or_else(|| Error::parse(path, 0, format!("`{key}` must be a positive integer")))
}

fn k_from_matrix(path: &Path, key: &str, m: Option<(usize, usize, Vec<f64>)>) -> Result<[f64; 4]> {
    match m {
        Some((3, 3, d)) => {
            // [fx s cx; 0 fy cy; 0 0 1]: anything else is not a camera matrix (a scaled
            // K, a projection matrix pasted in, a typo), and would be read as a wrong one.
            let bottom = [d[3], d[6], d[7], d[8]];
            if bottom != [0.0, 0.0, 0.0, 1.0] {
                return Err(Error::parse(
                    path,
                    0,
                    format!(
                        "`{key}` must be [fx, 0, cx, 0, fy, cy, 0, 0, 1]; its entries 4, 7, 8, 9 are {bottom:?} instead of [0, 0, 0, 1]"
                    ),
                ));
            }
            check_k(path, key, [d[0], d[4], d[2], d[5]])
        }
        Some((r, c, _)) => Err(Error::parse(
            path,
            0,
            format!("`{key}` must be 3 x 3, found {r} x {c}"),
        )),
        None => Err(Error::parse(path, 0, format!("`{key}` is missing"))),
    }
}

/// The largest focal length or principal-point coordinate accepted (pixels): far above
/// any real camera (a 0.01 degree field of view on a 4K sensor), far below where
/// projections lose their precision.
pub const MAX_INTRINSIC_PX: f64 = 1e7;

/// `[fx, fy, cx, cy]` when the focal lengths are positive and all four are finite and
/// within [`MAX_INTRINSIC_PX`].
fn check_k(path: &Path, key: &str, k: [f64; 4]) -> Result<[f64; 4]> {
    let [fx, fy, cx, cy] = k;
    let focal_ok = |f: f64| f.is_finite() && f > 0.0 && f <= MAX_INTRINSIC_PX;
    let centre_ok = |c: f64| c.is_finite() && c.abs() <= MAX_INTRINSIC_PX;
    if focal_ok(fx) && focal_ok(fy) && centre_ok(cx) && centre_ok(cy) {
        return Ok(k);
    }
    Err(Error::parse(
        path,
        0,
        format!(
            "`{key}` gives fx {fx}, fy {fy}, cx {cx}, cy {cy} px: focal lengths must be above 0 \
             and at most {MAX_INTRINSIC_PX:e} px, the principal point finite and within it"
        ),
    ))
}

fn distortion(path: &Path, model: Option<&str>, coefficients: Vec<f64>) -> Result<Distortion> {
    let model = model.map(str::to_ascii_lowercase);
    match model.as_deref() {
        None if coefficients.is_empty() => Ok(Distortion::None),
        None | Some("plumb_bob" | "radtan" | "radial-tangential" | "rational_polynomial") => {
            Ok(Distortion::PlumbBob(coefficients))
        }
        Some("none" | "") => Ok(Distortion::None),
        Some("equidistant" | "fisheye" | "kannala_brandt" | "kannala-brandt" | "kb4") => {
            match coefficients.as_slice() {
                [k1, k2, k3, k4] => Ok(Distortion::Equidistant([*k1, *k2, *k3, *k4])),
                [] => Ok(Distortion::Equidistant([0.0; 4])),
                other => Err(Error::parse(
                    path,
                    0,
                    format!(
                        "the equidistant model takes 4 coefficients k1..k4, found {}",
                        other.len()
                    ),
                )),
            }
        }
        Some(other) => Err(Error::UnsupportedDistortion {
            model: other.to_string(),
            coefficients,
        }),
    }
}

/// Reads a ROS `camera_info` YAML file (`image_width`, `image_height`, `camera_matrix`,
/// `distortion_model` = `plumb_bob` | `equidistant`, `distortion_coefficients`; the
/// rectification and projection matrices are not needed and ignored).
///
/// # Errors
/// [`Error::Io`], [`Error::Yaml`], or [`Error::Parse`] naming the missing or malformed
/// key.
pub fn read_camera_info(path: impl AsRef<Path>) -> Result<Calibration> {
    let path = path.as_ref();
    let doc = load_yaml(path, &read_text(path)?)?;
    calibration_from_doc(path, &doc, &["camera_matrix"], &["distortion_coefficients"])
}

/// Reads an OpenCV FileStorage YAML file of a calibration (`%YAML:1.0`, matrices as
/// `!!opencv-matrix` maps): the size from `image_width`/`image_height`, the intrinsics
/// from `camera_matrix` (or `cameraMatrix`, `K`), the distortion from
/// `distortion_coefficients` (or `distCoeffs`, `D`). OpenCV files do not name the model:
/// it is taken from a `distortion_model` (or `camera_model`) key when there is one, and
/// is OpenCV's standard (plumb_bob) model otherwise; name `equidistant` there for a
/// `cv::fisheye` calibration.
///
/// # Errors
/// As [`read_camera_info`].
pub fn read_opencv_yaml(path: impl AsRef<Path>) -> Result<Calibration> {
    let path = path.as_ref();
    let doc = load_yaml(path, &read_text(path)?)?;
    calibration_from_doc(
        path,
        &doc,
        &["camera_matrix", "cameraMatrix", "K"],
        &["distortion_coefficients", "distCoeffs", "D"],
    )
}

/// Reads any of the three formats, choosing by content: `%YAML:` on the first line means
/// OpenCV, `intrinsics:` with `resolution:` a EuRoC / Kalibr `sensor.yaml`, anything else
/// a ROS `camera_info`.
///
/// # Errors
/// As [`read_camera_info`].
pub fn read_calibration(path: impl AsRef<Path>) -> Result<Calibration> {
    let path = path.as_ref();
    let text = read_text(path)?;
    if text.trim_start().starts_with("%YAML:") {
        read_opencv_yaml(path)
    } else if text.contains("intrinsics:") && text.contains("resolution:") {
        read_euroc_sensor_yaml(path)
    } else {
        read_camera_info(path)
    }
}

fn calibration_from_doc(
    path: &Path,
    doc: &Yaml,
    k_keys: &[&str],
    d_keys: &[&str],
) -> Result<Calibration> {
    if doc.as_hash().is_none() {
        return Err(Error::parse(
            path,
            0,
            "the file is not a map of calibration keys",
        ));
    }
    let width = size(path, doc, "image_width")?;
    let height = size(path, doc, "image_height")?;
    let k_key = k_keys
        .iter()
        .find(|k| !doc[**k].is_badvalue())
        .copied()
        .unwrap_or(k_keys[0]);
    let [fx, fy, cx, cy] = k_from_matrix(path, k_key, matrix(path, doc, k_key)?)?;
    let mut coefficients = Vec::new();
    for key in d_keys {
        if let Some((_, _, d)) = matrix(path, doc, key)? {
            coefficients = d;
            break;
        }
    }
    let model = ["distortion_model", "camera_model"]
        .iter()
        .find_map(|k| doc[*k].as_str());
    Ok(Calibration {
        width,
        height,
        fx,
        fy,
        cx,
        cy,
        distortion: distortion(path, model, coefficients)?,
        name: doc["camera_name"].as_str().map(str::to_string),
        body_from_camera: None,
    })
}

/// Reads a EuRoC / Kalibr `sensor.yaml` of a camera (`resolution: [w, h]`,
/// `intrinsics: [fu, fv, cu, cv]`, `camera_model: pinhole`, `distortion_model:
/// radial-tangential | equidistant`, `distortion_coefficients`, `T_BS`).
///
/// # Errors
/// As [`read_camera_info`].
pub fn read_euroc_sensor_yaml(path: impl AsRef<Path>) -> Result<Calibration> {
    let path = path.as_ref();
    let doc = load_yaml(path, &read_text(path)?)?;
    let resolution = number_list(path, "resolution", &doc["resolution"])?;
    let intrinsics = number_list(path, "intrinsics", &doc["intrinsics"])?;
    let [w, h] = resolution.as_slice() else {
        return Err(Error::parse(
            path,
            0,
            "`resolution` must be [width, height]",
        ));
    };
    let [fx, fy, cx, cy] = intrinsics.as_slice() else {
        return Err(Error::parse(
            path,
            0,
            "`intrinsics` must be [fu, fv, cu, cv]",
        ));
    };
    let to_size = |v: f64| -> Result<usize> {
        if v >= 1.0 && v.fract() == 0.0 && v < 1e9 {
            Ok(v as usize)
        } else {
            Err(Error::parse(
                path,
                0,
                format!("resolution {v} is not a positive integer"),
            ))
        }
    };
    let coefficients = match matrix(path, &doc, "distortion_coefficients")? {
        Some((_, _, d)) => d,
        None => Vec::new(),
    };
    let body_from_camera = match matrix(path, &doc, "T_BS")? {
        Some((4, 4, d)) => Some(Matrix4::from_row_slice(&d)),
        Some((r, c, _)) => {
            return Err(Error::parse(
                path,
                0,
                format!("`T_BS` must be 4 x 4, found {r} x {c}"),
            ));
        }
        None => None,
    };
    let [fx, fy, cx, cy] = check_k(path, "intrinsics", [*fx, *fy, *cx, *cy])?;
    Ok(Calibration {
        width: to_size(*w)?,
        height: to_size(*h)?,
        fx,
        fy,
        cx,
        cy,
        distortion: distortion(path, doc["distortion_model"].as_str(), coefficients)?,
        name: doc["comment"].as_str().map(str::to_string),
        body_from_camera,
    })
}

impl Calibration {
    /// The pinhole of this calibration's focal lengths and principal point, and the map
    /// that undistorts its images onto it (`None` when the camera is a pinhole already):
    /// what a pipeline that works on undistorted pixels needs.
    ///
    /// # Errors
    /// As [`Calibration::camera`], and the core's errors when the undistortion map cannot
    /// be built.
    pub fn undistorted_pinhole(&self) -> Result<(Pinhole, Option<UndistortMap>)> {
        let source = self.camera()?;
        let pinhole = Pinhole::new(self.fx, self.fy, self.cx, self.cy)?;
        match source.model() {
            CameraModel::Pinhole(_) => Ok((pinhole, None)),
            _ => {
                let target = Camera::new(self.width, self.height, pinhole)?;
                let map = UndistortMap::new(&source, &target, None)?;
                Ok((pinhole, Some(map)))
            }
        }
    }

    /// The rotation taking body-frame (IMU) vectors to camera-frame vectors: the inverse
    /// of the rotation of `body_from_camera` (the identity when the file gives none).
    pub fn camera_from_body(&self) -> Rotation3<f64> {
        self.body_from_camera.map_or_else(Rotation3::identity, |t| {
            let r: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into_owned();
            Rotation3::from_matrix(&r).inverse()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calibration(distortion: Distortion) -> Calibration {
        Calibration {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 52.0,
            cx: 31.5,
            cy: 23.5,
            distortion,
            name: None,
            body_from_camera: None,
        }
    }

    #[test]
    fn a_pinhole_needs_no_undistortion() {
        let (p, map) = calibration(Distortion::None).undistorted_pinhole().unwrap();
        assert_eq!((p.fx(), p.fy(), p.cx(), p.cy()), (50.0, 52.0, 31.5, 23.5));
        assert!(map.is_none());
    }

    #[test]
    fn the_undistortion_map_follows_the_radial_model() {
        // k1 only: a target pixel's normalized point (x, y) is seen at
        // (fx x (1 + k1 r^2) + cx, fy y (1 + k1 r^2) + cy) in the distorted image.
        let k1 = -0.1;
        let c = calibration(Distortion::PlumbBob(vec![k1, 0.0, 0.0, 0.0]));
        let (p, map) = c.undistorted_pinhole().unwrap();
        let map = map.unwrap();
        assert_eq!((map.width(), map.height()), (64, 48));
        assert_eq!(p.fx(), 50.0);
        for (u, v) in [(31usize, 23usize), (5, 7), (60, 40)] {
            let x = (u as f64 - c.cx) / c.fx;
            let y = (v as f64 - c.cy) / c.fy;
            let s = 1.0 + k1 * (x * x + y * y);
            let got = map.get(u, v).unwrap();
            assert!(
                (f64::from(got[0]) - (c.fx * x * s + c.cx)).abs() < 1e-3,
                "{got:?}"
            );
            assert!(
                (f64::from(got[1]) - (c.fy * y * s + c.cy)).abs() < 1e-3,
                "{got:?}"
            );
        }
    }

    #[test]
    fn camera_from_body_inverts_the_mounting_rotation() {
        let mut c = calibration(Distortion::None);
        assert_eq!(c.camera_from_body(), Rotation3::identity());
        // The camera turned 90 degrees about the body's z axis: the body's x axis is the
        // camera's -y axis.
        let mut t = Matrix4::identity();
        t.fixed_view_mut::<3, 3>(0, 0).copy_from(
            Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), std::f64::consts::FRAC_PI_2)
                .matrix(),
        );
        t[(0, 3)] = 0.5;
        c.body_from_camera = Some(t);
        let v = c.camera_from_body() * nalgebra::Vector3::x();
        assert!(
            (v - nalgebra::Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12,
            "{v}"
        );
    }

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn camera_info_equidistant_becomes_kannala_brandt() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "cam.yaml",
            "image_width: 640\nimage_height: 480\ncamera_name: fisheye\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [300.0, 0.0, 320.5, 0.0, 301.0, 240.5, 0.0, 0.0, 1.0]\ndistortion_model: equidistant\ndistortion_coefficients:\n  rows: 1\n  cols: 4\n  data: [0.01, -0.002, 0.0003, 0]\n",
        );
        let c = read_camera_info(&p).unwrap();
        assert_eq!(
            (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
            (640, 480, 300.0, 301.0, 320.5, 240.5)
        );
        assert_eq!(
            c.distortion,
            Distortion::Equidistant([0.01, -0.002, 0.0003, 0.0])
        );
        let cam = c.camera().unwrap();
        assert!(matches!(
            cam.model(),
            embodied_core::camera::CameraModel::KannalaBrandt(_)
        ));
        assert_eq!(c.name.as_deref(), Some("fisheye"));
    }

    fn camera_matrix_text(k: &str) -> String {
        format!(
            "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\n"
        )
    }

    #[test]
    fn a_camera_matrix_that_is_not_one_or_out_of_range_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let ok = write(
            dir.path(),
            "ok.yaml",
            &camera_matrix_text("300, 0, 320, 0, 300, 240, 0, 0, 1"),
        );
        assert_eq!(read_calibration(&ok).unwrap().fx, 300.0);
        for (k, phrase) in [
            (
                "300, 0, 320, 0, 300, 240, 0, 0, 5",
                "instead of [0, 0, 0, 1]",
            ),
            ("1e308, 0, 320, 0, 300, 240, 0, 0, 1", "at most 1e7 px"),
            (
                "-300, 0, 320, 0, 300, 240, 0, 0, 1",
                "focal lengths must be above 0",
            ),
            (
                "300, 0, 320, 0, 300, .nan, 0, 0, 1",
                "principal point finite",
            ),
        ] {
            let p = write(dir.path(), "bad.yaml", &camera_matrix_text(k));
            let text = read_calibration(&p).unwrap_err().to_string();
            assert!(text.contains(phrase), "{k}: {text}");
        }
        // A EuRoC sensor.yaml is recognized by its keys, and checked the same way.
        let euroc = write(
            dir.path(),
            "sensor.yaml",
            "resolution: [752, 480]\nintrinsics: [458.654, 457.296, 367.215, 248.375]\ncamera_model: pinhole\n",
        );
        assert_eq!(read_calibration(&euroc).unwrap().width, 752);
        let huge = write(
            dir.path(),
            "sensor.yaml",
            "resolution: [752, 480]\nintrinsics: [1e308, 457.296, 367.215, 248.375]\n",
        );
        assert!(read_calibration(&huge).is_err());
    }

    /// The radial-tangential model of a camera, or a panic naming what it is instead.
    fn radtan(cam: &Camera) -> RadTan {
        match cam.model() {
            embodied_core::camera::CameraModel::RadTan(m) => *m,
            other => panic!("radial-tangential expected, got {other:?}"),
        }
    }

    fn plumb_bob_text(model: &str, d: &str) -> String {
        let n = d.split(',').count();
        format!(
            "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [520.5, 0, 321.25, 0, 518.75, 243.5, 0, 0, 1]\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {n}\n  data: [{d}]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [520.5, 0, 321.25, 0, 0, 518.75, 243.5, 0, 0, 0, 1, 0]\n"
        )
    }

    #[test]
    fn camera_info_plumb_bob_becomes_radtan_and_zero_is_pinhole() {
        let dir = tempfile::tempdir().unwrap();
        let d = "-0.28, 0.074, 0.00019, 1.76e-05, 0.012";
        let p = write(dir.path(), "a.yaml", &plumb_bob_text("plumb_bob", d));
        let c = read_camera_info(&p).unwrap();
        assert_eq!(
            c.distortion,
            Distortion::PlumbBob(vec![-0.28, 0.074, 0.00019, 1.76e-05, 0.012])
        );
        let cam = c.camera().unwrap();
        assert_eq!((cam.width(), cam.height()), (640, 480));
        let m = radtan(&cam);
        assert_eq!(
            (m.fx(), m.fy(), m.cx(), m.cy()),
            (520.5, 518.75, 321.25, 243.5)
        );
        assert_eq!(m.coefficients(), [-0.28, 0.074, 0.00019, 1.76e-05, 0.012]);
        assert_eq!(m.radial_coefficients(), [-0.28, 0.074, 0.012]);
        assert_eq!(m.tangential_coefficients(), [0.00019, 1.76e-05]);
        assert!(cam.model().as_pinhole().is_none());
        // The camera works: a pixel round trip in the image corner.
        let px = nalgebra::Vector2::new(2.0, 3.0);
        let back = cam.project(&cam.unproject(&px).unwrap()).unwrap();
        assert!((back - px).norm() <= 1e-9, "{back:?}");

        let p = write(
            dir.path(),
            "b.yaml",
            &plumb_bob_text("plumb_bob", "0, 0, 0, 0, 0"),
        );
        let cam = read_camera_info(&p).unwrap().camera().unwrap();
        assert!(cam.model().as_pinhole().is_some());
    }

    #[test]
    fn rational_polynomial_is_radtan_only_without_its_denominator() {
        let dir = tempfile::tempdir().unwrap();
        // k4..k6 zero: the same model as plumb_bob.
        let p = write(
            dir.path(),
            "r0.yaml",
            &plumb_bob_text(
                "rational_polynomial",
                "-0.1, 0.01, 0.001, -0.002, 0.0, 0, 0, 0",
            ),
        );
        let cam = read_camera_info(&p).unwrap().camera().unwrap();
        assert_eq!(
            radtan(&cam).coefficients(),
            [-0.1, 0.01, 0.001, -0.002, 0.0]
        );
        // A non-zero k4..k6: a clear error naming the model and keeping the coefficients.
        let p = write(
            dir.path(),
            "r1.yaml",
            &plumb_bob_text(
                "rational_polynomial",
                "-0.1, 0.01, 0.001, -0.002, 0.0, 0.2, 0, 0",
            ),
        );
        let err = read_camera_info(&p).unwrap().camera().unwrap_err();
        assert!(
            matches!(err, Error::UnsupportedDistortion { ref model, ref coefficients }
                if model == "rational_polynomial" && coefficients.len() == 8),
            "{err}"
        );
        assert!(err.to_string().contains("rational_polynomial"), "{err}");
        // Thin-prism terms and odd counts are errors too.
        let p = write(
            dir.path(),
            "r2.yaml",
            &plumb_bob_text("plumb_bob", "-0.1, 0.01, 0, 0, 0, 0, 0, 0, 0.001, 0, 0, 0"),
        );
        let err = read_camera_info(&p).unwrap().camera().unwrap_err();
        assert!(err.to_string().contains("thin-prism"), "{err}");
        let p = write(
            dir.path(),
            "r3.yaml",
            &plumb_bob_text("plumb_bob", "-0.1, 0.01, 0"),
        );
        let err = read_camera_info(&p).unwrap().camera().unwrap_err();
        assert!(err.to_string().contains("3 coefficients"), "{err}");
    }

    #[test]
    fn opencv_filestorage_with_five_coefficients_is_radtan() {
        let dir = tempfile::tempdir().unwrap();
        // What `cv::FileStorage` writes after `calibrateCamera`: no model key.
        let p = write(
            dir.path(),
            "cv5.yml",
            "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 9.1e+02, 0., 6.4e+02, 0., 9.0e+02,\n       3.6e+02, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.12, 0.03, 1.5e-03, -7.0e-04, -0.004 ]\n",
        );
        let c = read_calibration(&p).unwrap();
        assert_eq!(
            c.distortion,
            Distortion::PlumbBob(vec![-0.12, 0.03, 1.5e-03, -7.0e-04, -0.004])
        );
        let m = radtan(&c.camera().unwrap());
        assert_eq!(
            (m.fx(), m.fy(), m.cx(), m.cy()),
            (910.0, 900.0, 640.0, 360.0)
        );
        assert_eq!(m.coefficients(), [-0.12, 0.03, 1.5e-03, -7.0e-04, -0.004]);
    }

    #[test]
    fn euroc_sensor_yaml_radial_tangential_is_radtan_with_k3_zero() {
        let dir = tempfile::tempdir().unwrap();
        // EuRoC MH_01 cam0/sensor.yaml.
        let p = write(
            dir.path(),
            "sensor.yaml",
            "sensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\nT_BS:\n  cols: 4\n  rows: 4\n  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,\n         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,\n        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,\n         0.0, 0.0, 0.0, 1.0]\nrate_hz: 20\nresolution: [752, 480]\ncamera_model: pinhole\nintrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\ndistortion_model: radial-tangential\ndistortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
        );
        let c = read_euroc_sensor_yaml(&p).unwrap();
        assert_eq!(
            c.distortion,
            Distortion::PlumbBob(vec![-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])
        );
        let cam = c.camera().unwrap();
        assert_eq!((cam.width(), cam.height()), (752, 480));
        let m = radtan(&cam);
        assert_eq!(
            (m.fx(), m.fy(), m.cx(), m.cy()),
            (458.654, 457.296, 367.215, 248.375)
        );
        assert_eq!(
            m.coefficients(),
            [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0]
        );
        // This lens does not fold: every pixel of the image unprojects.
        assert_eq!(m.r_max(), f64::INFINITY);
        for px in [[-0.5, -0.5], [751.5, 479.5], [367.215, 248.375]] {
            let px = nalgebra::Vector2::new(px[0], px[1]);
            let back = cam.project(&cam.unproject(&px).unwrap()).unwrap();
            assert!((back - px).norm() <= 1e-9, "{px:?} -> {back:?}");
        }
    }

    #[test]
    fn opencv_filestorage_with_directive_and_tags_parses() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "cv.yml",
            "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 6.5e+02, 0., 6.4e+02, 0., 6.5e+02,\n       3.6e+02, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0.1, 0.01, -0.001, 0.0001 ]\ndistortion_model: equidistant\n",
        );
        let c = read_calibration(&p).unwrap();
        assert_eq!((c.fx, c.cx, c.cy), (650.0, 640.0, 360.0));
        assert_eq!(
            c.distortion,
            Distortion::Equidistant([0.1, 0.01, -0.001, 0.0001])
        );
        assert!(c.camera().is_ok());
    }

    #[test]
    fn missing_keys_and_bad_yaml_name_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "x.yaml", "image_width: 4\n");
        let e = read_camera_info(&p).unwrap_err().to_string();
        assert!(e.contains("image_height"), "{e}");
        let p = write(dir.path(), "y.yaml", "a: [1, 2\n");
        assert!(matches!(read_camera_info(&p), Err(Error::Yaml { .. })));
        let p = write(
            dir.path(),
            "z.yaml",
            "image_width: 4\nimage_height: 3\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 2]\n",
        );
        assert!(
            read_camera_info(&p)
                .unwrap_err()
                .to_string()
                .contains("3 x 3")
        );
    }
}

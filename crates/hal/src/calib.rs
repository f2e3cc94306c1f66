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
mod tests;

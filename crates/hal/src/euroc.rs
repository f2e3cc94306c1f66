//! EuRoC / ASL dataset folders (the EuRoC MAV dataset, and others in its layout):
//!
//! ```text
//! mav0/cam0/data.csv          #timestamp [ns],filename
//! mav0/cam0/data/*.png        the frames
//! mav0/cam0/sensor.yaml       intrinsics (optional)
//! mav0/imu0/data.csv          #timestamp [ns],w_x,w_y,w_z [rad s^-1],a_x,a_y,a_z [m s^-2]
//! mav0/state_groundtruth_estimate0/data.csv
//!                             #timestamp, p_x, p_y, p_z [m], q_w, q_x, q_y, q_z, ...
//! ```
//!
//! [`Euroc::open`] reads the CSV files (every `cam*` folder, the IMU, the ground truth,
//! each optional) and the calibrations; frames are loaded on demand.

use std::path::{Path, PathBuf};

use embodied_core::image::load_gray;
use embodied_core::so3::quat_from_wxyz;
use nalgebra::Vector3;

use crate::calib::{Calibration, read_euroc_sensor_yaml};
use crate::msg::{FrameImage, ImageFrame, ImuSample, Pose};
use crate::{Error, Result};

/// One camera of a EuRoC folder.
#[derive(Debug, Clone, PartialEq)]
pub struct EurocCamera {
    /// The folder name (`cam0`), used as the frames' `camera_id`.
    pub name: String,
    /// Stamp (ns) and image path of every frame, in file order.
    pub frames: Vec<(i64, PathBuf)>,
    /// The intrinsics of `sensor.yaml`, when present.
    pub calibration: Option<Calibration>,
}

impl EurocCamera {
    /// Loads frame `index` as grey levels.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an index past the end, [`Error::Image`] naming the
    /// file when it is missing or not an image.
    pub fn load_gray(&self, index: usize) -> Result<ImageFrame> {
        let (stamp_ns, path) = self.frames.get(index).ok_or_else(|| {
            Error::invalid(
                "index",
                format!(
                    "frame {index} of {} frames of {}",
                    self.frames.len(),
                    self.name
                ),
            )
        })?;
        Ok(ImageFrame {
            stamp_ns: *stamp_ns,
            camera_id: self.name.clone(),
            image: FrameImage::Gray(load_gray(path)?),
        })
    }

    /// Every frame, as grey levels, loaded one at a time.
    pub fn frames_gray(&self) -> impl Iterator<Item = Result<ImageFrame>> + '_ {
        (0..self.frames.len()).map(|i| self.load_gray(i))
    }
}

/// A EuRoC / ASL dataset folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Euroc {
    /// The `mav0` folder.
    pub root: PathBuf,
    /// The cameras (`cam0`, `cam1`, ...), sorted by name.
    pub cameras: Vec<EurocCamera>,
    /// The samples of `imu0` (SI units), empty when there is none.
    pub imu: Vec<ImuSample>,
    /// `state_groundtruth_estimate0` poses (`frame_id` `world`), empty when there is none.
    pub ground_truth: Vec<Pose>,
}

impl Euroc {
    /// Opens a dataset: `path` is the folder that holds `mav0`, or `mav0` itself.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when there is no `mav0` folder (or it holds none of
    /// cameras, IMU, ground truth); [`Error::Io`] / [`Error::Parse`] with file and line
    /// for unreadable CSV or YAML files.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let root = if path.join("mav0").is_dir() {
            path.join("mav0")
        } else if path.file_name().is_some_and(|n| n == "mav0") && path.is_dir() {
            path.to_path_buf()
        } else {
            return Err(Error::invalid(
                "path",
                format!(
                    "{} is not a EuRoC folder: it has no `mav0` folder (give the folder that holds mav0/)",
                    path.display()
                ),
            ));
        };
        let mut cameras = Vec::new();
        let entries = std::fs::read_dir(&root).map_err(|e| Error::io(&root, e))?;
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.path().join("data.csv").is_file())
            .filter_map(|e| e.file_name().to_str().map(str::to_string))
            .filter(|n| n.starts_with("cam"))
            .collect();
        names.sort();
        for name in names {
            let dir = root.join(&name);
            let frames = read_rows(&dir.join("data.csv"), 2, |t, f, _| {
                Ok((t, dir.join("data").join(f[0].trim())))
            })?;
            let yaml = dir.join("sensor.yaml");
            let calibration = if yaml.is_file() {
                Some(read_euroc_sensor_yaml(&yaml)?)
            } else {
                None
            };
            cameras.push(EurocCamera {
                name,
                frames,
                calibration,
            });
        }
        let imu_csv = root.join("imu0").join("data.csv");
        let imu = if imu_csv.is_file() {
            read_rows(&imu_csv, 7, |t, f, line| {
                let v = numbers(&imu_csv, line, &f[..6])?;
                Ok(ImuSample::si(
                    t,
                    Vector3::new(v[0], v[1], v[2]),
                    Vector3::new(v[3], v[4], v[5]),
                ))
            })?
        } else {
            Vec::new()
        };
        let gt_csv = root.join("state_groundtruth_estimate0").join("data.csv");
        let ground_truth = if gt_csv.is_file() {
            read_rows(&gt_csv, 8, |t, f, line| {
                let v = numbers(&gt_csv, line, &f[..7])?;
                let orientation = quat_from_wxyz([v[3], v[4], v[5], v[6]])
                    .map_err(|e| Error::parse(&gt_csv, line, format!("quaternion: {e}")))?;
                Ok(Pose {
                    stamp_ns: t,
                    frame_id: "world".to_string(),
                    position: Vector3::new(v[0], v[1], v[2]),
                    orientation,
                })
            })?
        } else {
            Vec::new()
        };
        if cameras.is_empty() && imu.is_empty() && ground_truth.is_empty() {
            return Err(Error::invalid(
                "path",
                format!(
                    "{} holds no cam*/data.csv, imu0/data.csv or state_groundtruth_estimate0/data.csv",
                    root.display()
                ),
            ));
        }
        Ok(Self {
            root,
            cameras,
            imu,
            ground_truth,
        })
    }

    /// The camera named `name` (`cam0`).
    pub fn camera(&self, name: &str) -> Option<&EurocCamera> {
        self.cameras.iter().find(|c| c.name == name)
    }
}

fn numbers(path: &Path, line: usize, fields: &[&str]) -> Result<Vec<f64>> {
    fields
        .iter()
        .map(|f| {
            f.trim()
                .parse::<f64>()
                .map_err(|_| Error::parse(path, line, format!("`{}` is not a number", f.trim())))
        })
        .collect()
}

/// Reads a EuRoC CSV: `#` lines skipped, the first field an integer stamp (ns), at least
/// `min_fields` fields; `row(stamp, other fields, line)` builds each item.
fn read_rows<T>(
    path: &Path,
    min_fields: usize,
    mut row: impl FnMut(i64, &[&str], usize) -> Result<T>,
) -> Result<Vec<T>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (line_no, line) in crate::text::data_lines(&text) {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() < min_fields {
            return Err(Error::parse(
                path,
                line_no,
                format!(
                    "expected at least {min_fields} comma-separated fields, found {}",
                    fields.len()
                ),
            ));
        }
        let stamp: i64 = fields[0].trim().parse().map_err(|_| {
            Error::parse(
                path,
                line_no,
                format!(
                    "timestamp `{}` is not an integer of nanoseconds",
                    fields[0].trim()
                ),
            )
        })?;
        out.push(row(stamp, &fields[1..], line_no)?);
    }
    Ok(out)
}

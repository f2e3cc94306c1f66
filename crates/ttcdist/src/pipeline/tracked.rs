//! [`Pipeline`]: gyro-compensated affine patch tracking (Fig. 2.2, the warp of (2.3)) in
//! front of the [`Estimator`], with the retry and reset policy that keeps one bad frame
//! from poisoning the next.

use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use lk_tracker::{Affine, PixelSelection, Rect, SolverParams, Status, Tracker, TrackerParams};
use nalgebra::Matrix3;

use super::{Estimate, Estimator, PipelineParams};
use crate::affine_fit::affine_from_3;
use crate::homography::{self, Affine2};
use crate::warp::RotatedAffine;
use crate::{Error, Result};

/// The full pipeline: gyro-compensated affine patch tracking and [`Estimator`].
#[derive(Debug, Clone)]
pub struct Pipeline {
    camera: Pinhole,
    tracker: Tracker<RotatedAffine>,
    estimator: Estimator,
    k: Matrix3<f64>,
    k_inv: Matrix3<f64>,
    /// The last two tracked affines (pixels) with their times, for the constant-velocity
    /// prediction of the next one (equal entries: no velocity known).
    last: [(f64, Affine2); 2],
    /// The rotation homography `H` of the last good frame (with `last[1]`).
    last_h: Matrix3<f64>,
    /// Running mean of the tracker's final loss over accepted frames (0: none yet).
    loss_ema: f64,
    /// Frames rejected in a row for their loss alone (after [`MAX_LOSS_REJECTIONS`] the
    /// next one is accepted, so a lasting change of appearance cannot lock the tracker).
    loss_rejections: usize,
    tracked: usize,
}

/// Consecutive frames rejected for a high loss before one is accepted anyway.
const MAX_LOSS_REJECTIONS: usize = 3;

/// A tracked affine is rejected when its loss exceeds this multiple of the running mean.
const LOSS_RATIO_RETRY: f64 = 3.0;
/// Largest accepted frame-to-frame area change of the patch (ratio of determinants).
const MAX_AREA_RATIO: f64 = 1.5;

/// `det` of an affine's linear part.
fn affine_det(a: &Affine2) -> f64 {
    a[0][0] * a[1][1] - a[0][1] * a[1][0]
}

impl Pipeline {
    /// `camera`: pinhole intrinsics of the (undistorted) images; `patch`: the fixated
    /// planar patch's rectangle in `first_frame` (pixels), taken at `t_s`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for invalid parameters, [`Error::Tracker`] when the
    /// patch is outside the image or lacks texture.
    pub fn new(
        camera: Pinhole,
        first_frame: &GrayImage,
        t_s: f64,
        patch: Rect,
        params: PipelineParams,
    ) -> Result<Self> {
        params.check()?;
        let selection = if params.largest_gradient {
            PixelSelection::LargestGradient(params.patch_pixels)
        } else {
            PixelSelection::Subsample(params.patch_pixels)
        };
        let tracker_params = TrackerParams {
            solver: SolverParams {
                selection,
                max_iterations: params.max_iterations,
                ..SolverParams::default()
            },
            pyramid_levels: params.pyramid_levels,
            reset_every: None,
            finest_selection: None,
        };
        let tracker = Tracker::new(first_frame, patch, (), tracker_params)?;
        if let Some(s) = tracker.solver(0) {
            if !s.template_info().textured {
                return Err(Error::Tracking {
                    t_s,
                    status: Status::InsufficientTexture,
                });
            }
        }
        let c = patch.corners();
        let centre_px = [
            0.25 * (c[0][0] + c[1][0] + c[2][0] + c[3][0]),
            0.25 * (c[0][1] + c[1][1] + c[2][1] + c[3][1]),
        ];
        let centre0 = [
            (centre_px[0] - camera.cx()) / camera.fx(),
            (centre_px[1] - camera.cy()) / camera.fy(),
        ];
        let estimator = Estimator::new(t_s, centre0, params)?;
        Ok(Self {
            camera,
            tracker,
            estimator,
            k: camera.k_matrix(),
            k_inv: camera.k_inv_matrix(),
            last: [(t_s, homography::IDENTITY); 2],
            last_h: Matrix3::identity(),
            loss_ema: 0.0,
            loss_rejections: 0,
            tracked: 0,
        })
    }

    /// The estimator behind the tracker.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// The camera.
    pub fn camera(&self) -> &Pinhole {
        &self.camera
    }

    /// Gyro sample, camera frame (x right, y down, z forward), rad/s. Samples arrive in
    /// time order, interleaved with frames; a frame at `t` uses the samples up to `t`.
    ///
    /// # Errors
    /// As [`Estimator::push_gyro`].
    pub fn push_gyro(&mut self, t_s: f64, gyro_rps: [f64; 3]) -> Result<()> {
        self.estimator.push_gyro(t_s, gyro_rps)
    }

    /// Accelerometer sample (specific force, camera frame, m/s^2, gravity included as an
    /// IMU measures it).
    ///
    /// # Errors
    /// As [`Estimator::push_accel`].
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) -> Result<()> {
        self.estimator.push_accel(t_s, accel_mps2)
    }

    /// Control input (efference copy), same frame as acceleration, embodied units; used
    /// when `params.feedback == EfferenceCopy`.
    ///
    /// # Errors
    /// As [`Estimator::push_control`].
    pub fn push_control(&mut self, t_s: f64, u: [f64; 3]) -> Result<()> {
        self.estimator.push_control(t_s, u)
    }

    /// A new frame: tracks the patch and updates the estimate.
    ///
    /// The tracker is warm-started from the last two affines extrapolated to `t_s` at
    /// constant velocity, composed with the gyro rotation at `t_s`. When that attempt
    /// fails, flips or shrinks/grows the patch implausibly, or ends with a loss well above
    /// the running mean (a false convergence outside the basin of attraction), it is
    /// retried from the "patch still in the image" prediction `H^-1 H_prev A_prev` (a
    /// fixating camera), and the better valid result is kept. A frame whose attempts all
    /// fail, or whose best loss is still above that bound (at most
    /// 3 frames in a row), is not used: the tracker and the prediction are reset to the last good
    /// affine (without velocity), so one bad frame never poisons the next.
    ///
    /// # Errors
    /// [`Error::Tracking`] when the tracker loses the patch (the frame is not used; the
    /// pipeline stays usable), [`Error::TimeOrder`], [`Error::Tracker`].
    pub fn push_frame(&mut self, t_s: f64, image: &GrayImage) -> Result<Estimate> {
        let prev_t = self.last[1].0;
        if t_s <= prev_t {
            return Err(Error::TimeOrder {
                stream: "frame",
                t_s,
                previous_s: prev_t,
            });
        }
        let q = self.estimator.gyro().rotation_at(t_s);
        let r = q.to_rotation_matrix();
        let h = self.k * r.matrix().transpose() * self.k_inv;
        let [(t0, a0), (t1, a1)] = self.last;
        let mut pred = a1;
        if t1 > t0 {
            let w = (t_s - t1) / (t1 - t0);
            for r in 0..2 {
                for c in 0..3 {
                    pred[r][c] = a1[r][c] + w * (a1[r][c] - a0[r][c]);
                }
            }
        }
        let first = self.attempt(h, &pred, image)?;
        let suspicious = match &first {
            Ok((_, loss, _)) => self.loss_ema <= 0.0 || *loss > LOSS_RATIO_RETRY * self.loss_ema,
            Err(_) => true,
        };
        let mut best = first;
        if suspicious {
            if let Some(still) = self.static_prediction(&h) {
                let second = self.attempt(h, &still, image)?;
                best = match (best, second) {
                    (Ok(a), Ok(b)) => Ok(if b.1 < a.1 { b } else { a }),
                    (Ok(a), Err(_)) => Ok(a),
                    (Err(_), Ok(b)) => Ok(b),
                    (Err(e), Err(_)) => Err(e),
                };
            }
        }
        let best = match best {
            Ok((_, loss, _))
                if self.loss_ema > 0.0
                    && loss > LOSS_RATIO_RETRY * self.loss_ema
                    && self.loss_rejections < MAX_LOSS_REJECTIONS =>
            {
                self.loss_rejections += 1;
                Err(Status::Diverged)
            }
            other => other,
        };
        let (rows, loss, status) = match best {
            Ok(v) => v,
            Err(status) => {
                self.reset_to_last_good(h, t1, a1)?;
                return Err(Error::Tracking { t_s, status });
            }
        };
        let a_n = homography::normalize_affine(&self.camera, &rows);
        let est = match self.estimator.push_affine(t_s, &a_n, status) {
            Ok(est) => est,
            Err(e) => {
                self.reset_to_last_good(h, t1, a1)?;
                return Err(e);
            }
        };
        let affine = Affine::from_rows(rows)?;
        self.tracker.set_estimate(RotatedAffine::new(h, affine))?;
        self.last = [self.last[1], (t_s, rows)];
        self.last_h = h;
        self.loss_ema = if self.loss_ema > 0.0 {
            0.9 * self.loss_ema + 0.1 * loss
        } else {
            loss
        };
        self.loss_rejections = 0;
        self.tracked += 1;
        Ok(est)
    }

    /// One tracking attempt from `pred`: the affine rows, final loss and status of a
    /// plausible result, or the reason it was rejected (the tracker's estimate is left
    /// for the caller to set).
    #[allow(clippy::type_complexity)]
    fn attempt(
        &mut self,
        h: Matrix3<f64>,
        pred: &Affine2,
        image: &GrayImage,
    ) -> Result<std::result::Result<(Affine2, f64, Status), Status>> {
        let Ok(affine) = Affine::from_rows(*pred) else {
            return Ok(Err(Status::Diverged));
        };
        self.tracker.set_estimate(RotatedAffine::new(h, affine))?;
        let (w, info) = self.tracker.track(image)?;
        if !info.status.is_usable() {
            return Ok(Err(info.status));
        }
        let rows = w.affine.rows();
        let det = affine_det(&rows);
        let det_prev = affine_det(&self.last[1].1);
        let plausible = det.is_finite()
            && det > 0.0
            && det_prev > 0.0
            && (det / det_prev) < MAX_AREA_RATIO
            && (det_prev / det) < MAX_AREA_RATIO
            && info.loss.is_finite();
        if !plausible {
            return Ok(Err(Status::Diverged));
        }
        Ok(Ok((rows, info.loss, info.status)))
    }

    /// The affine that keeps the patch where it was in the last good image under the new
    /// rotation: the affine fit of `H^-1 H_prev A_prev` at three patch corners.
    fn static_prediction(&self, h: &Matrix3<f64>) -> Option<Affine2> {
        let h_inv = h.try_inverse()?;
        let m = h_inv * self.last_h;
        let a = self.last[1].1;
        let c = self.tracker.rect().corners();
        let src = [c[0], c[1], c[3]];
        let mut dst = [[0.0; 2]; 3];
        for (d, p) in dst.iter_mut().zip(&src) {
            let x = homography::apply(&a, *p);
            let v = m * nalgebra::Vector3::new(x[0], x[1], 1.0);
            if !(v.z.is_finite() && v.z > 0.0) {
                return None;
            }
            *d = [v.x / v.z, v.y / v.z];
        }
        affine_from_3(&src, &dst)
    }

    /// After a rejected frame: the tracker back on the last good affine (under the new
    /// rotation) and no velocity for the next prediction.
    fn reset_to_last_good(&mut self, h: Matrix3<f64>, t1: f64, a1: Affine2) -> Result<()> {
        self.last = [(t1, a1), (t1, a1)];
        let affine = Affine::from_rows(a1).unwrap_or(self.tracker.estimate().affine);
        self.tracker.set_estimate(RotatedAffine::new(h, affine))?;
        Ok(())
    }
}

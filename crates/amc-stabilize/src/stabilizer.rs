//! The streaming stabilizer: Algorithm 1 of chapter 5.
//!
//! Per pushed frame `j`:
//! 1. box-downsample to the processing resolution, grey levels (and, for a distorted
//!    camera, undistortion of the grey image to the pinhole virtual camera of the
//!    processing resolution; the RGB frame is buffered distorted);
//! 2. `R_kj` by inverse-compositional Lucas–Kanade on SO(3) against the template `I_k`,
//!    warm-started from the previous `R_kj` (5.5, 5.6); `R_0j = R_0k R_kj`; the template is
//!    replaced by the current frame every `N_track` frames (`R_0k <- R_0j`);
//! 3. the view: smooth mode `R_view <- R_view exp(alpha(|w|) w)`, `w = log(R_view^T R_0j)`
//!    (5.11); saccade mode: `R_view` fixed;
//! 4. the output: the last `N_avg` frames warped to the current view through the
//!    stabilizing rotations `R^stab_{j,i} = R_view^T R_0i` (5.12, 5.13) and averaged (5.14);
//!    in saccade mode by the recursive update (5.15), and when fewer than
//!    `recenter_valid_fraction` of the output pixels are covered by every averaged frame,
//!    the view jumps to `R_0j` (a saccade) and the frame is re-rendered directly.
//!
//! The output of frame `j` uses frames up to `j` only: the latency is zero frames.

use embodied_core::camera::{Camera, CameraModel, Pinhole, UndistortMap};
use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::so3;
use lk_tracker::{Rect, RollingGeometry, RowTime, Status, TrackerParams};
use nalgebra::Rotation3;

use crate::averaging::{RecursiveAverage, direct_into, direct_into_distorted};
use crate::lens::SourceLens;
use crate::params::{LkWarmStart, Mode, OutputSize, StabilizerParams};
use crate::rotation_tracker::RotationTracker;
use crate::view_filter::ViewFilter;
use crate::warp::{
    PackedFrame, Parallelism, PixelMap, downsample_box_rgb_into, ensure_size,
    source_from_output_matrix,
};
use crate::{Error, Result};

/// One stabilized output frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilizedFrame {
    /// Index of the input frame this output corresponds to (0 = first pushed frame).
    pub index: usize,
    /// The stabilized image (output size; black where no averaged frame covers a pixel).
    pub image: RgbImage,
    /// 1 where every averaged frame covered the pixel, else 0.
    pub valid: Image<u8>,
    /// Fraction of pixels with `valid == 1`.
    pub valid_fraction: f64,
    /// `R_0j`, the estimated camera orientation of frame `j` relative to frame 0 (maps
    /// camera-`j` directions to camera-0 directions; x right, y down, z forward),
    /// quaternion `[w, x, y, z]`.
    pub orientation_wxyz: [f64; 4],
    /// `R^view_{0,j}`, the view the output is rendered from, quaternion `[w, x, y, z]`.
    pub view_wxyz: [f64; 4],
    /// How the rotation solve of this frame ended (`Converged` for frame 0, the first
    /// template). On a failed solve the orientation holds the last usable estimate.
    pub track: Status,
    /// RMS photometric residual of the solve (intensity units; 0 for frame 0).
    pub track_rms: f64,
    /// Gauss–Newton iterations of the solve.
    pub track_iterations: usize,
    /// Whether the view saccaded (jumped to `R_0j`) at this frame (saccade mode).
    pub saccade: bool,
    /// The camera's angular velocity during this frame's readout (rad/s, camera frame),
    /// estimated with a rolling-shutter readout time
    /// (`StabilizerParams::rolling_shutter_readout_s`); zeros otherwise.
    pub readout_angular_velocity_rps: [f64; 3],
    /// Number of frames averaged (`min(j + 1, N_avg)`).
    pub n_averaged: usize,
}

/// The two pinhole cameras of one rendering path and its undistortion.
#[derive(Debug, Clone)]
struct RenderPath {
    /// Camera of the buffered source frames.
    source: Pinhole,
    source_size: (usize, usize),
    /// Camera of the output.
    output: Pinhole,
    output_size: (usize, usize),
}

/// The streaming Artificial Microsaccade Compensation stabilizer (Algorithm 1).
#[derive(Debug)]
pub struct Stabilizer {
    params: StabilizerParams,
    fps: f64,
    input_size: (usize, usize),
    processing_size: (usize, usize),
    processing_camera: Pinhole,
    undistort_processing: Option<UndistortMap>,
    /// The lens of a distorted render source (processing or full resolution), sampled once.
    render_lens: Option<SourceLens>,
    render: RenderPath,
    full_output: bool,
    tracker: Option<RotationTracker>,
    tracker_params: TrackerParams,
    /// The readout geometry of the processing frame for a rolling-shutter camera.
    rolling: Option<RollingGeometry>,
    filter: ViewFilter,
    orientation: Rotation3<f64>,
    /// Motion prior: averaged inter-frame rotation vector (camera frame) and whether the
    /// last solve was usable (so `orientation` is a measurement of the last frame).
    velocity: nalgebra::Vector3<f64>,
    velocity_ready: bool,
    small_rgb: RgbImage,
    gray: GrayImage,
    gray_undist: GrayImage,
    ring: Vec<RgbImage>,
    packed: Vec<PackedFrame>,
    ring_orientation: Vec<Rotation3<f64>>,
    ring_next: usize,
    ring_len: usize,
    maps: Vec<PixelMap>,
    recursive: Option<RecursiveAverage>,
    blank: StabilizedFrame,
    index: usize,
}

fn pinhole_part(model: &CameraModel) -> Result<Pinhole> {
    let k = model.k_matrix();
    Ok(Pinhole::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)])?)
}

fn margin_px(size: usize, margin: f64) -> usize {
    (margin * size as f64).round() as usize
}

fn undistort_map(source: &Camera, target: &Camera) -> Result<UndistortMap> {
    let map = UndistortMap::new(source, target, None)?;
    let n = target.width() * target.height();
    if map.valid_count() * 2 < n {
        return Err(Error::Camera(format!(
            "only {} of {} pixels of the pinhole virtual camera see the {:?} image",
            map.valid_count(),
            n,
            source.model()
        )));
    }
    Ok(map)
}

impl Stabilizer {
    /// A stabilizer for frames of `camera` (intrinsics of the FULL-resolution input, pinhole
    /// or distorted: [`embodied_core::camera::Camera`]) at `fps` frames per second
    /// (`dt = 1 / fps`).
    ///
    /// For a distorted camera (fisheye, radial-tangential) the grey processing frame is
    /// undistorted to the pinhole virtual camera with the same `fx, fy, cx, cy` for the
    /// rotation estimate; the output samples each distorted RGB frame once through the
    /// lens's closed-form projection at the render resolution
    /// ([`crate::averaging::direct_into_distorted`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on a non-positive `fps`, invalid parameters, a
    /// `downsample` that leaves fewer than 16 x 16 processing pixels, or margins that
    /// leave fewer than 8 x 8 output pixels; [`Error::Camera`] when the virtual camera
    /// sees less than half of a distorted image.
    pub fn new(camera: Camera, fps: f64, params: StabilizerParams) -> Result<Self> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid(
                "fps",
                format!("the frame rate must be positive, got {fps}"),
            ));
        }
        params.check()?;
        let (w, h) = (camera.width(), camera.height());
        let ds = params.downsample;
        let (pw, ph) = (w / ds, h / ds);
        if pw < 16 || ph < 16 {
            return Err(Error::invalid(
                "downsample",
                format!(
                    "{ds} leaves {pw} x {ph} processing pixels from {w} x {h}; at least 16 x 16 are needed"
                ),
            ));
        }
        let distorted = camera.model().as_pinhole().is_none();
        let small_model = camera.model().box_downsampled(ds)?;
        let processing_camera = pinhole_part(&small_model)?;
        let undistort_processing = if distorted {
            Some(undistort_map(
                &Camera::new(pw, ph, small_model)?,
                &Camera::new(pw, ph, processing_camera)?,
            )?)
        } else {
            None
        };
        let (mx, my) = (margin_px(pw, params.margin), margin_px(ph, params.margin));
        let (ow, oh) = (pw - 2 * mx.min(pw / 2), ph - 2 * my.min(ph / 2));
        if ow < 8 || oh < 8 {
            return Err(Error::invalid(
                "margin",
                format!(
                    "margins of {} leave {ow} x {oh} output pixels of {pw} x {ph}; at least 8 x 8 are needed",
                    params.margin
                ),
            ));
        }
        let full_pinhole = pinhole_part(camera.model())?;
        let (render, render_lens, full_output) = match params.output {
            OutputSize::Processing => {
                let p = &processing_camera;
                let out = Pinhole::new(p.fx(), p.fy(), p.cx() - mx as f64, p.cy() - my as f64)?;
                (
                    RenderPath {
                        source: processing_camera,
                        source_size: (pw, ph),
                        output: out,
                        output_size: (ow, oh),
                    },
                    distorted
                        .then(|| SourceLens::new(&Camera::new(pw, ph, small_model)?))
                        .transpose()?,
                    false,
                )
            }
            OutputSize::Full | OutputSize::FullCrop => {
                let p = &full_pinhole;
                let (out, size) = if params.output == OutputSize::Full {
                    let z = pw as f64 / ow as f64;
                    let (ccx, ccy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
                    (
                        Pinhole::new(
                            p.fx() * z,
                            p.fy() * z,
                            ccx + z * (p.cx() - ccx),
                            ccy + z * (p.cy() - ccy),
                        )?,
                        (w, h),
                    )
                } else {
                    let (fx, fy) = (margin_px(w, params.margin), margin_px(h, params.margin));
                    let (fw, fh) = (w - 2 * fx.min(w / 2), h - 2 * fy.min(h / 2));
                    (
                        Pinhole::new(p.fx(), p.fy(), p.cx() - fx as f64, p.cy() - fy as f64)?,
                        (fw, fh),
                    )
                };
                let lens = distorted.then(|| SourceLens::new(&camera)).transpose()?;
                (
                    RenderPath {
                        source: full_pinhole,
                        source_size: (w, h),
                        output: out,
                        output_size: size,
                    },
                    lens,
                    true,
                )
            }
        };
        let tracker_params = params.tracker_params();
        let dt = 1.0 / fps;
        let readout = params.rolling_shutter_readout_s;
        if readout >= dt {
            return Err(Error::invalid(
                "rolling_shutter_readout_s",
                format!(
                    "a readout of {readout} s is longer than the frame period {dt} s; the readout time is first row to last, in seconds"
                ),
            ));
        }
        let rolling = if readout > 0.0 {
            let row_time = match &undistort_processing {
                // A pinhole pixel's time is its distorted source row's.
                Some(map) => {
                    let rt =
                        RowTime::from_source_rows(&processing_camera, pw, ph, map.planes().1, ph)?;
                    if rt.fit_error() * ph as f64 > 1.0 {
                        return Err(Error::Camera(format!(
                            "the rolling-shutter readout times of this lens are not radially symmetric about the principal point (fit off by {:.1} rows); use rolling_shutter_readout_s = 0",
                            rt.fit_error() * ph as f64
                        )));
                    }
                    rt
                }
                None => RowTime::rows(ph)?,
            };
            Some(RollingGeometry {
                camera: processing_camera,
                row_time,
            })
        } else {
            None
        };
        let filter = ViewFilter::for_frame_period(dt, params.alpha_a_per_dt, params.alpha_b_per_dt)
            .map_err(|e| match e {
                Error::InvalidParameter { reason, .. } => Error::invalid("alpha_a_per_dt", reason),
                other => other,
            })?;
        let (sw, sh) = render.source_size;
        let ring = vec![RgbImage::new(sw, sh, [0; 3])?; params.n_avg];
        let packed = vec![PackedFrame::from_rgb(&ring[0]); params.n_avg];
        let recursive = match params.mode {
            Mode::Saccade => Some(RecursiveAverage::new(
                render.output_size.0,
                render.output_size.1,
                params.n_avg,
            )?),
            Mode::Smooth => None,
        };
        let blank = StabilizedFrame {
            index: 0,
            image: RgbImage::new(render.output_size.0, render.output_size.1, [0; 3])?,
            valid: Image::new(render.output_size.0, render.output_size.1, 0u8)?,
            valid_fraction: 0.0,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            view_wxyz: [1.0, 0.0, 0.0, 0.0],
            track: Status::Converged,
            track_rms: 0.0,
            track_iterations: 0,
            saccade: false,
            readout_angular_velocity_rps: [0.0; 3],
            n_averaged: 0,
        };
        Ok(Self {
            blank,
            fps,
            input_size: (w, h),
            processing_size: (pw, ph),
            processing_camera,
            undistort_processing,
            render_lens,
            render,
            full_output,
            tracker: None,
            tracker_params,
            rolling,
            filter,
            orientation: Rotation3::identity(),
            velocity: nalgebra::Vector3::zeros(),
            velocity_ready: false,
            small_rgb: RgbImage::new(pw, ph, [0; 3])?,
            gray: GrayImage::new(pw, ph, 0.0)?,
            gray_undist: GrayImage::new(pw, ph, 0.0)?,
            ring,
            packed,
            ring_orientation: vec![Rotation3::identity(); params.n_avg],
            ring_next: 0,
            ring_len: 0,
            maps: Vec::with_capacity(params.n_avg),
            recursive,
            index: 0,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &StabilizerParams {
        &self.params
    }

    /// The frame rate (frames per second).
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Frames between pushing a frame and receiving its output: 0 (Algorithm 1 is causal;
    /// the output of frame `j` averages frames `j - N_avg + 1 ..= j`).
    pub fn latency_frames(&self) -> usize {
        0
    }

    /// Input size `(width, height)`.
    pub fn input_size(&self) -> (usize, usize) {
        self.input_size
    }

    /// Processing size `(width, height)` (input / `downsample`).
    pub fn processing_size(&self) -> (usize, usize) {
        self.processing_size
    }

    /// The pinhole camera of the processing resolution the rotation is estimated in.
    pub fn processing_camera(&self) -> &Pinhole {
        &self.processing_camera
    }

    /// Output size `(width, height)`.
    pub fn output_size(&self) -> (usize, usize) {
        self.render.output_size
    }

    /// The pinhole camera of the output view.
    pub fn output_camera(&self) -> &Pinhole {
        &self.render.output
    }

    /// The current estimate `R_0j` of the last pushed frame.
    pub fn orientation(&self) -> &Rotation3<f64> {
        &self.orientation
    }

    /// Gauss–Newton iterations of the last rotation solve per pyramid level (level 0, the
    /// processing resolution, first; empty before the second frame). With
    /// [`LkWarmStart::Velocity`] a repeated solve reports its own levels.
    pub fn last_level_iterations(&self) -> &[usize] {
        self.tracker
            .as_ref()
            .map_or(&[], RotationTracker::level_iterations)
    }

    /// Passes over the template pixels of the last rotation solve per pyramid level
    /// (level 0 first), line-search trials included: the solve's cost is about
    /// `sum passes_l * pixels_l`.
    pub fn last_level_passes(&self) -> &[usize] {
        self.tracker
            .as_ref()
            .map_or(&[], RotationTracker::level_passes)
    }

    /// Template pixels of the rotation solver per pyramid level (level 0 first).
    pub fn level_pixels(&self) -> Vec<usize> {
        self.tracker
            .as_ref()
            .map_or(Vec::new(), RotationTracker::level_pixels)
    }

    /// The current view `R^view_{0,j}`.
    pub fn view(&self) -> &Rotation3<f64> {
        self.filter.view()
    }

    /// Number of frames pushed so far.
    pub fn frames_pushed(&self) -> usize {
        self.index
    }

    /// An output buffer of the right size for [`Stabilizer::push_into`].
    pub fn output_buffer(&self) -> StabilizedFrame {
        self.blank.clone()
    }

    /// Pushes the next input frame (8-bit RGB, full input resolution) and returns its
    /// stabilized frame: the output of frame `j` uses frames up to `j` only (zero
    /// latency), so every push gives a frame and nothing is left at the end of a stream.
    ///
    /// # Errors
    /// [`Error::FrameSize`] when the frame is not the camera's size; solver errors on
    /// non-finite data.
    pub fn push(&mut self, frame: &RgbImage) -> Result<StabilizedFrame> {
        let mut out = self.output_buffer();
        self.push_into(frame, &mut out)?;
        Ok(out)
    }

    /// [`Stabilizer::push`] into a reused output (resized if needed): after warm-up,
    /// allocates nothing.
    ///
    /// # Errors
    /// As [`Stabilizer::push`].
    pub fn push_into(&mut self, frame: &RgbImage, out: &mut StabilizedFrame) -> Result<()> {
        Error::check_size("input frame", self.input_size, frame.dimensions())?;
        let j = self.index;
        let slot = self.ring_next;
        let parallel = self.params.parallel;
        let direct =
            !self.full_output && self.undistort_processing.is_none() && self.params.downsample == 1;
        // 1. Processing-resolution grey image (and the buffered render source). A
        // distorted frame is buffered as it is (at render resolution) and sampled once
        // through the undistortion table at render time.
        if self.full_output || self.undistort_processing.is_some() {
            downsample_box_rgb_into(frame, self.params.downsample, &mut self.small_rgb, parallel)?;
        } else if direct {
            // Pinhole at the processing resolution: the frame itself is the grey source
            // and the render source; nothing to copy.
        } else {
            downsample_box_rgb_into(
                frame,
                self.params.downsample,
                &mut self.ring[slot],
                parallel,
            )?;
        }
        let lk_gray = match &self.undistort_processing {
            Some(map) => {
                self.small_rgb.to_gray_into(&mut self.gray);
                map.apply_into(&self.gray, 0.0, &mut self.gray_undist)?;
                &self.gray_undist
            }
            None => {
                let src = if self.full_output {
                    &self.small_rgb
                } else if direct {
                    frame
                } else {
                    &self.ring[slot]
                };
                src.to_gray_into(&mut self.gray);
                &self.gray
            }
        };
        let render_src = if self.full_output || direct {
            frame
        } else if self.undistort_processing.is_some() {
            &self.small_rgb
        } else {
            &self.ring[slot]
        };
        self.packed[slot].pack_from(render_src, parallel);
        // 2. Orientation estimate (5.5, 5.6) with template resets every N_track frames.
        let (track, track_rms, track_iterations, omega) = match &mut self.tracker {
            None => {
                let (pw, ph) = self.processing_size;
                let m = self.params.rotation.template_margin;
                let (mx, my) = (margin_px(pw, m), margin_px(ph, m));
                let mut t = RotationTracker::new(
                    lk_gray,
                    Rect::new(mx, my, pw - 2 * mx, ph - 2 * my),
                    self.processing_camera,
                    self.tracker_params.clone(),
                    self.rolling
                        .clone()
                        .map(|g| (g, self.params.rolling_shutter_readout_s * self.fps)),
                )?;
                if let Some(tol) = self.params.rotation.coarse_step_tol_px {
                    t.set_coarse_step_tol_px(tol)?;
                }
                self.tracker = Some(t);
                self.orientation = Rotation3::identity();
                self.velocity = nalgebra::Vector3::zeros();
                self.velocity_ready = false;
                (Status::Converged, 0.0, 0, nalgebra::Vector3::zeros())
            }
            Some(t) => {
                let (previous, previous_omega) = t.estimate();
                let predicted = match self.params.rotation.warm_start {
                    LkWarmStart::Velocity { gain, .. } if self.velocity_ready && gain > 0.0 => {
                        // R_jk ~ exp(gain v) R_{j-1,k}: D = R_j0 R_{j-1,0}^T maps frame j-1
                        // rays to frame j, so R_j0 = D R_{j-1,0} and R_jk = D R_{j-1,k}.
                        let d = Rotation3::new(self.velocity * gain);
                        t.set_estimate(&(d * previous), &previous_omega)?;
                        true
                    }
                    _ => false,
                };
                let mut info = t.track(lk_gray)?;
                if predicted && !info.status.is_usable() {
                    // The prediction failed: Algorithm 1's start, the previous R_kj.
                    let spent = info.iterations;
                    t.set_estimate(&previous, &previous_omega)?;
                    info = t.track(lk_gray)?;
                    info.iterations += spent;
                }
                // estimate = R_jk (identity right after a rebase), template_from_first = R_k0.
                let (r_jk, _) = t.estimate();
                let omega = t.readout_velocity();
                let r_j0 = r_jk * t.template_from_first();
                if let LkWarmStart::Velocity { frames, .. } = self.params.rotation.warm_start {
                    if info.status.is_usable() {
                        // Inter-frame rotation D = R_j0 R_{j-1,0}^T, R_{j-1,0} = orientation^T.
                        let v = so3::log(&(r_j0 * self.orientation));
                        if self.velocity_ready {
                            self.velocity += (v - self.velocity) / frames;
                        } else {
                            self.velocity = v;
                        }
                    }
                    self.velocity_ready = info.status.is_usable();
                }
                let mut r = r_j0.inverse();
                r.renormalize();
                self.orientation = r;
                (info.status, info.rms, info.iterations, omega)
            }
        };
        // 3. The view.
        if self.params.mode == Mode::Smooth {
            self.filter.update(&self.orientation);
        }
        // Buffers.
        self.ring_orientation[slot] = self.orientation;
        self.ring_next = (slot + 1) % self.params.n_avg;
        self.ring_len = (self.ring_len + 1).min(self.params.n_avg);
        // 4. Render.
        let (ow, oh) = self.render.output_size;
        ensure_size(&mut out.image, ow, oh, [0; 3]);
        ensure_size(&mut out.valid, ow, oh, 0);
        let n_pix = (ow * oh) as f64;
        let mut saccade = false;
        // The lens of a distorted render source (sampled once).
        let lens = self.render_lens.as_ref();
        let nvalid = match self.params.mode {
            Mode::Smooth => {
                self.maps.clear();
                for r in &self.ring_orientation[..self.ring_len] {
                    self.maps.push(map_for(&self.render, self.filter.view(), r));
                }
                match lens {
                    None => direct_into(
                        &self.packed[..self.ring_len],
                        &self.maps,
                        &mut out.image,
                        &mut out.valid,
                        parallel,
                    )?,
                    Some(lens) => direct_into_distorted(
                        &self.packed[..self.ring_len],
                        &self.maps,
                        lens,
                        &mut out.image,
                        &mut out.valid,
                        parallel,
                    )?,
                }
            }
            Mode::Saccade => {
                let map = self.map_for(&self.ring_orientation[slot]);
                let Some(rec) = self.recursive.as_mut() else {
                    return Err(Error::invalid("mode", "saccade state missing"));
                };
                push_frame(rec, &self.packed[slot], &map, lens, parallel)?;
                let mut n = rec.render_into(&mut out.image, &mut out.valid);
                if (n as f64) < self.params.recenter_valid_fraction * n_pix {
                    // A saccade: the view jumps to the current orientation, and the window
                    // is rebuilt for the new view (the direct average, 5.14).
                    saccade = true;
                    self.filter.set_view(self.orientation);
                    rec.clear();
                    for k in 0..self.ring_len {
                        let i = (self.ring_next + self.params.n_avg - self.ring_len + k)
                            % self.params.n_avg;
                        let map =
                            map_for(&self.render, self.filter.view(), &self.ring_orientation[i]);
                        push_frame(rec, &self.packed[i], &map, lens, parallel)?;
                    }
                    n = rec.render_into(&mut out.image, &mut out.valid);
                }
                n
            }
        };
        out.index = j;
        out.valid_fraction = nvalid as f64 / n_pix;
        out.orientation_wxyz = so3::quat_to_wxyz(&so3::rotation_to_quat(&self.orientation));
        out.view_wxyz = so3::quat_to_wxyz(&so3::rotation_to_quat(self.filter.view()));
        out.track = track;
        out.track_rms = track_rms;
        out.track_iterations = track_iterations;
        out.saccade = saccade;
        let readout = self.params.rolling_shutter_readout_s;
        out.readout_angular_velocity_rps = if readout > 0.0 {
            (omega / readout).into()
        } else {
            [0.0; 3]
        };
        out.n_averaged = self.ring_len;
        self.index += 1;
        Ok(())
    }

    fn map_for(&self, r_0i: &Rotation3<f64>) -> PixelMap {
        map_for(&self.render, self.filter.view(), r_0i)
    }
}

/// Pushes a buffered frame into the recursive average, through `lens` when distorted.
fn push_frame(
    rec: &mut RecursiveAverage,
    frame: &PackedFrame,
    map: &PixelMap,
    lens: Option<&SourceLens>,
    parallel: Parallelism,
) -> Result<()> {
    match lens {
        None => rec.push(frame, map, parallel),
        Some(lens) => rec.push_distorted(frame, map, lens, parallel),
    }
}

/// `p_src ~ K_src R^stab_{i,j} K_out^-1 p_out` with `R^stab_{i,j} = R_0i^T R_view` (5.12, 5.13).
fn map_for(render: &RenderPath, view: &Rotation3<f64>, r_0i: &Rotation3<f64>) -> PixelMap {
    let source_from_output = r_0i.inverse() * view;
    PixelMap::new(&source_from_output_matrix(
        &render.source,
        &source_from_output,
        &render.output,
    ))
}

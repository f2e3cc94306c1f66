//! What the pipeline reports for each frame.

use lk_tracker::Status;
use serde::Serialize;

use crate::bias::ImuBiasEstimate;
use crate::constraints::AxisSolution;

/// What the latest estimate is based on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum EstimateMode {
    /// No depth observation yet (the window is filling, or no axis has been excited).
    Waiting,
    /// The latest grid step observed depth from the axes in the bitmask (x = 1, y = 2,
    /// z = 4).
    Observed {
        /// Bitmask of the axes whose window solve passed the gate.
        axes: u8,
    },
    /// No axis excited in the latest window: depth dead-reckoned with Phi.
    DeadReckoning,
}

fn ser_status<S: serde::Serializer>(s: &Status, ser: S) -> std::result::Result<S::Ok, S::Error> {
    ser.serialize_str(s.as_str())
}

/// The pipeline's output for one frame.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// Frame time (s).
    pub t_s: f64,
    /// Camera position in the fixed frame (axes of the first frame's camera orientation,
    /// origin at the patch centre): `-X = -x Z^` (section 2.4.2), metres (embodied
    /// units with efference copies). `None` until the first depth observation.
    pub camera_position: Option<[f64; 3]>,
    /// Rotation fixed_from_camera integrated from the gyro, quaternion `[w, x, y, z]`.
    pub fixed_from_camera_wxyz: [f64; 4],
    /// Filtered depth `Z^` of the patch centre (same units as `camera_position`).
    pub depth: Option<f64>,
    /// Filtered depth rate `Z'^` (observer state).
    pub depth_rate: Option<f64>,
    /// What the estimate is based on.
    pub mode: EstimateMode,
    /// Tracker status of this frame.
    #[serde(serialize_with = "ser_status")]
    pub track: Status,
    /// Phi's third column for the patch centre relative to the first frame (2.2).
    pub phi: [f64; 3],
    /// Latest frequency of contact F (2.1) of the patch centre (1/s).
    pub frequency_of_contact: [f64; 3],
    /// The patch centre in the rotation-compensated frame (normalized coordinates).
    pub centre: [f64; 2],
    /// The latest window solutions per axis (`None`: gated out or ill posed).
    pub solutions: [Option<AxisSolution>; 3],
    /// Bias-corrected acceleration RMS per axis over the latest window (the excitation
    /// gate's measure; 0 until the window is full).
    pub excitation_mps2: [f64; 3],
    /// Latest gravity estimate per axis in the fixed frame (`g` of (2.8); with efference
    /// copies a constant input bias).
    pub gravity: [Option<f64>; 3],
    /// The IMU bias estimate with its observability per component (`None` with
    /// [`crate::bias::BiasEstimation::None`]).
    pub imu_bias: Option<ImuBiasEstimate>,
}

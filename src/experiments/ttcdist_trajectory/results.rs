//! What a synthetic run's `results.json` holds.

use serde::Serialize;

use super::AteReport;

/// Results of one sequence.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceResult {
    /// `seq1` ... `seq10`.
    pub name: String,
    /// Duration (s).
    pub duration_s: f64,
    /// Camera path length (m), from the ground truth.
    pub length_m: f64,
    /// Camera-to-patch distance at rest (m).
    pub distance_m: f64,
    /// RMS of the true acceleration (m/s^2).
    pub rms_acceleration_mps2: f64,
    /// Frames.
    pub frames: usize,
    /// ATE of the Phi-constraint (cm), when it ran and produced positions.
    pub ate_phi_cm: Option<f64>,
    /// ATE of the tau-constraint (cm).
    pub ate_tau_cm: Option<f64>,
    /// Table 2.1's Phi figure for this sequence.
    pub dissertation_ate_phi_cm: Option<f64>,
    /// Table 2.1's tau figure for this sequence.
    pub dissertation_ate_tau_cm: Option<f64>,
    /// Per constraint: details.
    pub runs: Vec<RunSummary>,
}

/// Details of one constraint on one sequence.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// `phi` or `tau`.
    pub constraint: &'static str,
    /// ATE and its Sim(3) diagnostic, when there were positions.
    pub ate: Option<AteReport>,
    /// Fraction of frames with a position estimate.
    pub coverage: f64,
    /// Frames whose push failed.
    pub failed_frames: usize,
    /// The first error, if any.
    pub first_error: Option<String>,
    /// Pipeline frames per second on this sequence.
    pub fps: f64,
    /// Diagnostics of the depth estimate against the true depth (synthetic runs).
    pub depth: Option<DepthReport>,
    /// Frames whose tracker result was not usable.
    pub unusable_tracks: usize,
    /// Frames per mode: observed, dead reckoning, waiting.
    pub modes: [usize; 3],
    /// The last IMU bias estimate against the simulator's initial biases (online bias
    /// estimation only).
    pub imu_bias: Option<BiasReport>,
}

/// The estimated IMU biases of a run beside the truth (`None`: not observable).
#[derive(Debug, Clone, Serialize)]
pub struct BiasReport {
    /// Estimated gyro bias per camera axis (rad/s).
    pub gyro_rps: [Option<f64>; 3],
    /// True gyro bias at t = 0 (rad/s).
    pub true_gyro_rps: [f64; 3],
    /// Estimated accelerometer bias per camera axis (m/s^2).
    pub accel_mps2: [Option<f64>; 3],
    /// True accelerometer bias at t = 0 (m/s^2).
    pub true_accel_mps2: [f64; 3],
    /// Largest relative error of an observed gyro component (|est - true| / |true|).
    pub gyro_max_rel_error: Option<f64>,
    /// Largest relative error of an observed accelerometer component.
    pub accel_max_rel_error: Option<f64>,
}

impl BiasReport {
    /// The report of `b` against the truth.
    pub fn new(
        b: &ttcdist::bias::ImuBiasEstimate,
        true_g: &nalgebra::Vector3<f64>,
        true_a: &nalgebra::Vector3<f64>,
    ) -> Self {
        let gyro = b.gyro_rps.map(|c| c.value());
        let accel = b.accel_mps2.map(|c| c.value());
        let rel = |est: &[Option<f64>; 3], truth: &nalgebra::Vector3<f64>| {
            est.iter()
                .zip(truth.iter())
                .filter_map(|(e, t)| e.map(|e| (e - t).abs() / t.abs().max(1e-12)))
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        };
        Self {
            gyro_max_rel_error: rel(&gyro, true_g),
            accel_max_rel_error: rel(&accel, true_a),
            gyro_rps: gyro,
            true_gyro_rps: [true_g.x, true_g.y, true_g.z],
            accel_mps2: accel,
            true_accel_mps2: [true_a.x, true_a.y, true_a.z],
        }
    }
}

/// The depth estimate against the truth.
#[derive(Debug, Clone, Serialize)]
pub struct DepthReport {
    /// RMS of `estimate / truth - 1` over frames with a depth.
    pub rms_relative_error: f64,
    /// Median of `estimate / truth`.
    pub median_ratio: f64,
    /// Per frame with a depth: time, estimate, truth (m).
    #[serde(skip)]
    pub series: Vec<(f64, f64, f64)>,
}

/// Everything `results.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct SyntheticResults {
    /// The binary.
    pub binary: &'static str,
    /// Seed.
    pub seed: u64,
    /// Quick settings.
    pub quick: bool,
    /// Machine.
    pub machine: String,
    /// Build profile of the measurement.
    pub profile: &'static str,
    /// Pipeline parameters (Debug form).
    pub pipeline_params: String,
    /// Sequence settings (Debug form).
    pub sequence_config: String,
    /// The IMU variant of the sequences.
    pub imu: String,
    /// Per sequence.
    pub sequences: Vec<SequenceResult>,
    /// Mean over the sequences with an ATE of the Phi-constraint's ATE (cm).
    pub mean_ate_phi_cm: Option<f64>,
    /// Mean over sequences of the tau-constraint's ATE (cm).
    pub mean_ate_tau_cm: Option<f64>,
    /// Sequences without a Phi ATE (the pipeline failed on them); not in the mean.
    pub missing_phi: Vec<String>,
    /// Sequences without a tau ATE; not in the mean.
    pub missing_tau: Vec<String>,
    /// Frames per second of one pipeline (tracking included), one thread: all frames of
    /// all runs over the time spent in `push_*` calls.
    pub fps: f64,
    /// `fps` over the camera's 90 fps.
    pub x_real_time: f64,
    /// As `fps`, from the thread's CPU time instead of the wall clock (what one core
    /// delivers when nothing else competes for it).
    pub fps_cpu: Option<f64>,
    /// 1-minute load average before and after the run (the machine is shared).
    pub load_average: [Option<f64>; 2],
    /// Per constraint frames per second.
    pub fps_phi: Option<f64>,
    /// Per constraint frames per second.
    pub fps_tau: Option<f64>,
    /// Wall-clock time spent rendering (s, all threads).
    pub render_s: f64,
    /// The dissertation's figures.
    pub dissertation_mean_ate_phi_cm: f64,
    /// The dissertation's figures.
    pub dissertation_mean_ate_tau_cm: f64,
    /// The dissertation's figures.
    pub dissertation_fps: f64,
}

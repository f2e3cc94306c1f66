//! The dissertation's Tables 5.1 and 5.2 (and its stabilizer speeds), per sequence, to
//! print beside ours.

use serde::Serialize;

/// The dissertation's figures of one sequence (Tables 5.1, 5.2).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DissertationRow {
    /// Sequence name.
    pub name: &'static str,
    /// NF RMS (px): none, stab, sacc.
    pub nf: [f64; 3],
    /// `ΔI_j` RMS: none, stab, sacc.
    pub di: [f64; 3],
    /// Sharpness: none, stab, sacc.
    pub sharpness: [f64; 3],
    /// Valid pixels (%): none, stab, sacc.
    pub valid: [f64; 3],
    /// Image-based ω RMS (deg/s).
    pub w_image: f64,
    /// ω^view RMS (deg/s): stab, sacc.
    pub w_view: [f64; 2],
}

/// A row of the tables (the reference stream's valid pixels are 100 %).
const fn row(
    name: &'static str,
    nf: [f64; 3],
    di: [f64; 3],
    sharpness: [f64; 3],
    valid: [f64; 2],
    w_image: f64,
    w_view: [f64; 2],
) -> DissertationRow {
    DissertationRow {
        name,
        nf,
        di,
        sharpness,
        valid: [100.0, valid[0], valid[1]],
        w_image,
        w_view,
    }
}

/// Tables 5.1 and 5.2 of the dissertation.
pub const DISSERTATION: [DissertationRow; 15] = [
    row(
        "UD",
        [1.047, 0.598, 0.129],
        [0.075, 0.032, 0.009],
        [0.056, 0.050, 0.050],
        [100.0, 97.8],
        85.0,
        [32.0, 21.0],
    ),
    row(
        "LR",
        [1.106, 0.739, 0.155],
        [0.080, 0.041, 0.010],
        [0.055, 0.049, 0.048],
        [99.8, 97.4],
        97.0,
        [50.0, 44.0],
    ),
    row(
        "FB",
        [1.077, 0.801, 0.157],
        [0.070, 0.038, 0.010],
        [0.050, 0.045, 0.045],
        [99.7, 97.6],
        88.0,
        [43.0, 39.0],
    ),
    row(
        "Yaw",
        [1.168, 0.959, 0.207],
        [0.089, 0.062, 0.014],
        [0.054, 0.046, 0.048],
        [97.1, 96.8],
        157.0,
        [130.0, 129.0],
    ),
    row(
        "Circle1",
        [1.082, 0.855, 0.169],
        [0.073, 0.049, 0.011],
        [0.052, 0.046, 0.047],
        [99.2, 97.2],
        128.0,
        [99.0, 97.0],
    ),
    row(
        "Circle2",
        [1.085, 0.810, 0.175],
        [0.076, 0.040, 0.011],
        [0.052, 0.046, 0.045],
        [99.9, 97.4],
        93.0,
        [48.0, 42.0],
    ),
    row(
        "FF1",
        [1.120, 0.874, 0.182],
        [0.083, 0.049, 0.012],
        [0.053, 0.047, 0.047],
        [99.4, 97.2],
        107.0,
        [71.0, 66.0],
    ),
    row(
        "FF2",
        [1.102, 0.876, 0.174],
        [0.079, 0.048, 0.011],
        [0.053, 0.046, 0.047],
        [99.4, 97.1],
        105.0,
        [70.0, 65.0],
    ),
    row(
        "FF3",
        [1.155, 0.973, 0.197],
        [0.080, 0.053, 0.012],
        [0.051, 0.045, 0.046],
        [99.1, 97.2],
        124.0,
        [87.0, 89.0],
    ),
    row(
        "Hand",
        [1.025, 0.912, 0.103],
        [0.078, 0.062, 0.007],
        [0.056, 0.051, 0.051],
        [99.2, 96.7],
        92.0,
        [82.0, 75.0],
    ),
    row(
        "Hall",
        [1.026, 0.554, 0.229],
        [0.048, 0.018, 0.009],
        [0.047, 0.042, 0.041],
        [100.0, 97.3],
        80.0,
        [24.0, 17.0],
    ),
    row(
        "Stairs",
        [1.104, 0.694, 0.231],
        [0.073, 0.029, 0.011],
        [0.053, 0.045, 0.045],
        [100.0, 98.0],
        99.0,
        [39.0, 32.0],
    ),
    row(
        "Atrium1",
        [1.053, 0.734, 0.170],
        [0.078, 0.043, 0.010],
        [0.054, 0.047, 0.047],
        [99.7, 97.7],
        101.0,
        [57.0, 49.0],
    ),
    row(
        "Atrium2",
        [1.119, 0.853, 0.192],
        [0.079, 0.048, 0.010],
        [0.053, 0.046, 0.046],
        [99.5, 97.4],
        110.0,
        [63.0, 58.0],
    ),
    row(
        "Lab",
        [1.052, 0.574, 0.203],
        [0.078, 0.033, 0.012],
        [0.060, 0.053, 0.052],
        [100.0, 97.6],
        80.0,
        [32.0, 22.0],
    ),
];

/// The dissertation's stabilizer speed at 320 x 180 (fps, Atrium2): smooth, saccade.
pub const DISSERTATION_FPS: [f64; 2] = [67.0, 77.0];

/// The dissertation's row of sequence `name`.
pub fn dissertation_row(name: &str) -> Option<&'static DissertationRow> {
    DISSERTATION.iter().find(|r| r.name == name)
}

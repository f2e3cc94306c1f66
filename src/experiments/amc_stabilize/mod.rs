//! Chapter 5: Artificial Microsaccade Compensation on the synthetic flight benchmark
//! (Tables 5.1 and 5.2, Fig. 5.4), on real inputs (a video, a folder of frames, an MCAP
//! image topic), and against ffmpeg's vidstab.
//!
//! **Benchmark** ([`run_benchmark`]): each sequence of
//! [`embodied_sim::worlds::flight`] is rendered frame by frame (never held in memory)
//! and fed to two stabilizers, smooth and saccade ([`amc_stabilize::Stabilizer`] with the
//! dissertation's parameters: 4x downsampling, 12.5% margins, `N_track = 5`,
//! `N_avg = 6`, `a = 2 dt`, `b = 40 dt`, re-centre below 90% valid). The metrics of
//! section 5.4.2 ([`amc_stabilize::metrics`]) are taken on three streams of the same
//! size and field of view:
//!
//! - **none**: the input box-downsampled by the same factor, undistorted to the same
//!   pinhole virtual camera and cropped by the same margins as the stabilizer's output,
//!   i.e. the output the stabilizer would give with every stabilizing rotation the
//!   identity and no averaging. This is the fair baseline: same resolution, same
//!   undistortion, same crop, so NF RMS, sharpness and `ΔI` differ only by the
//!   stabilization;
//! - **stab**: the smooth-mode output; **sacc**: the saccade-mode output.
//!
//! Frames are rendered with the benchmark's 8 ms exposure (motion blur; `exposure_s` 0
//! renders instantaneous frames). With [`BenchmarkOptions::oracle`] the sharpness loss is
//! decomposed into resampling, averaging with true rotations and estimation (streams
//! `gt1`, `gt6`, `gt1s`, `gt6s`, `est6s`: [`SHARPNESS_NOTE`], [`sharpness_text`]).
//!
//! Orientation error: per frame, the angle of `R̂_0i^T R_0i` between the estimate and the
//! ground truth (camera rotation relative to frame 0 at the frames' middle rows), RMS over
//! the frames. Speed (`fps_stab`, `fps_sacc`): frames over the time spent in
//! `Stabilizer::push_into` alone (rendering and metrics excluded), one thread.
//!
//! | module | what |
//! | --- | --- |
//! | [`dissertation`] | Tables 5.1 and 5.2 as the dissertation prints them |
//! | [`benchmark`] | the benchmark driver: options, one sequence through the three streams, `results.json` |
//! | [`results`] | what `results.json` holds: rows per sequence and [`Stream`], truth, settings |
//! | [`reference`](mod@reference) | the unstabilized reference stream `none` |
//! | [`sharpness`] | the oracle streams of the sharpness decomposition and its table |
//! | [`tables`] | Tables 5.1/5.2 side by side with the dissertation, and the headlines |
//! | [`figures`] | the Fig. 5.4 plot and the real input's metrics plot |
//! | [`side_by_side`] | the input / smooth / saccade video |
//! | [`vidstab`] | the comparison with ffmpeg's vidstab |
//! | [`user_input`] | stabilizing a real video, frame folder or MCAP topic |

pub mod benchmark;
pub mod dissertation;
pub mod figures;
pub mod reference;
pub mod results;
pub mod sharpness;
pub mod side_by_side;
pub mod tables;
pub mod user_input;
pub mod vidstab;

use anyhow::Result;

pub use benchmark::{BenchmarkOptions, run_benchmark};
pub use dissertation::{DISSERTATION, DISSERTATION_FPS, DissertationRow};
pub use reference::Reference;
pub use results::{
    BenchmarkReport, RenderSettings, SequenceResult, SequenceTruth, Stream, VidstabComparison,
};
pub use sharpness::{SHARPNESS_NOTE, sharpness_text};
pub use tables::{Metric, headlines, headlines_text, tables_text};
pub use user_input::{InputOptions, InputReport, stabilize_input};
pub use vidstab::compare_vidstab;

use super::{Headline, Settings};

/// Runs the benchmark with `reproduce`'s settings and returns its headlines.
///
/// # Errors
/// As [`run_benchmark`].
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    let opts = BenchmarkOptions {
        progress: false,
        ..BenchmarkOptions::from_settings(settings)
    };
    Ok(run_benchmark(&opts)?.headlines)
}

//! The line protocol through which an outside controller drives the insertion world:
//! one JSON object per line in, one per tick out.
//!
//! In: `{"pose_mm_deg": [x, y, z, a, b, c]}`, the commanded gripper pose (mm; intrinsic
//! x-y-z Euler angles in degrees, chapter 4's convention). Out, after each tick:
//! `{"t_s", "pose_mm_deg", "inserted", "flagged", "tactile"}`: the time, the arm's
//! measured gripper pose, whether the object is in to within 0.5 mm of full depth (4.3)
//! (ground truth), whether any substep of the tick was flagged by the contact solver,
//! and the tactile frame (`null` while no renderer is attached; see [`TactileHook`]).
//! Blank lines are skipped. A line that is not such an object is an error naming the line
//! and what was expected, never a panic.

use std::io::{BufRead, Write};

use serde::{Deserialize, Serialize};

use super::world::{InsertionWorld, pose_from_mm_deg, pose_to_mm_deg};

/// One command line.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Command {
    /// Commanded gripper pose `[x, y, z, a, b, c]` (mm, degrees).
    pub pose_mm_deg: [f64; 6],
}

/// A tactile frame as sent on the wire.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TactileFrame {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// The 8-bit gray image as a base64-encoded PNG.
    pub png_base64: String,
}

/// Where tactile frames come from: the gel renderer implements this; until one is
/// attached, [`NoTactile`] sends `null`.
pub trait TactileHook {
    /// The frame to send after the tick just taken (or `None` between frames).
    fn frame(&mut self, world: &InsertionWorld) -> Option<TactileFrame>;
}

/// No tactile renderer: every tick reports `"tactile": null`.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTactile;

impl TactileHook for NoTactile {
    fn frame(&mut self, _world: &InsertionWorld) -> Option<TactileFrame> {
        None
    }
}

/// One tick's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TickReport {
    /// Simulated time after the tick (s).
    pub t_s: f64,
    /// The measured gripper pose `[x, y, z, a, b, c]` (mm, degrees).
    pub pose_mm_deg: [f64; 6],
    /// Ground truth: the tip is within 0.5 mm of full depth (4.3).
    pub inserted: bool,
    /// A substep of this tick stayed above the penetration tolerance or its program failed.
    pub flagged: bool,
    /// The tactile frame, when one was rendered.
    pub tactile: Option<TactileFrame>,
}

/// What the protocol can fail on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProtocolError {
    /// An input line is not a command.
    #[error("line {line}: expected {EXPECTED}: {reason}")]
    BadLine {
        /// 1-based line number.
        line: usize,
        /// What was wrong with it.
        reason: String,
    },
    /// Reading or writing the streams failed.
    #[error("input/output failed")]
    Io(#[from] std::io::Error),
    /// The world refused the command or failed a tick.
    #[error("line {line}: the world could not take the tick")]
    World {
        /// 1-based line number.
        line: usize,
        /// The world's error.
        #[source]
        source: super::Error,
    },
}

/// What a command line must look like.
pub const EXPECTED: &str =
    r#"one JSON object per line like {"pose_mm_deg": [x, y, z, a, b, c]} (mm, degrees)"#;

/// Parses line `line` (1-based) of the input.
pub fn parse_command(line: usize, text: &str) -> Result<Command, ProtocolError> {
    let command: Command = serde_json::from_str(text).map_err(|e| ProtocolError::BadLine {
        line,
        reason: e.to_string(),
    })?;
    if let Some(bad) = command.pose_mm_deg.iter().find(|v| !v.is_finite()) {
        return Err(ProtocolError::BadLine {
            line,
            reason: format!("pose values must be finite numbers, got {bad}"),
        });
    }
    Ok(command)
}

/// Takes one tick toward `command` and reports it.
pub fn tick(
    world: &mut InsertionWorld,
    tactile: &mut dyn TactileHook,
    line: usize,
    command: &Command,
) -> Result<TickReport, ProtocolError> {
    let world_err = |source| ProtocolError::World { line, source };
    let target = pose_from_mm_deg(&command.pose_mm_deg).map_err(world_err)?;
    let flagged_before = world.truth().flagged_substeps;
    world.step(&target).map_err(world_err)?;
    Ok(TickReport {
        t_s: world.t_s(),
        pose_mm_deg: pose_to_mm_deg(world.world_from_gripper()),
        inserted: world.inserted(),
        flagged: world.truth().flagged_substeps > flagged_before,
        tactile: tactile.frame(world),
    })
}

/// Serves the protocol: reads commands from `input` until it ends, writes one report line
/// per command to `output` (flushed per line, so a controller can wait for it); returns
/// the number of ticks taken. Stops at the first bad line with its error.
pub fn serve(
    world: &mut InsertionWorld,
    tactile: &mut dyn TactileHook,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<usize, ProtocolError> {
    let mut ticks = 0;
    for (index, text) in input.lines().enumerate() {
        let text = text?;
        if text.trim().is_empty() {
            continue;
        }
        let command = parse_command(index + 1, &text)?;
        let report = tick(world, tactile, index + 1, &command)?;
        let json = serde_json::to_string(&report).map_err(|e| ProtocolError::BadLine {
            line: index + 1,
            reason: format!("the report could not be written: {e}"),
        })?;
        writeln!(output, "{json}")?;
        output.flush()?;
        ticks += 1;
    }
    Ok(ticks)
}

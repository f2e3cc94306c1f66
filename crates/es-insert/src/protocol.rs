//! `es-insert control --stdio`: the controller alone behind a line protocol, so that a real
//! arm or another simulator can be driven by it without Rust.
//!
//! In, one JSON object per line:
//! `{"t_s": 1.23, "pose_mm_deg": [x, y, z, a, b, c], "tactile_png": "frame.png"}` — the
//! time, the measured tip pose (mm, intrinsic x-y-z Euler degrees, insertion along `-y`)
//! and, when a new tactile frame arrived, the path of its PNG (`null` or absent
//! otherwise). The first line is the start: its pose is `Y(t0)` of (4.2) and its frame the
//! reference of (4.1). The insertion world's own tick reports (`insertion-world --stdio`)
//! are accepted as they are: their `inserted` and `flagged` fields are ignored, and their
//! `tactile` must be `null` (inline images are not read; give `tactile_png`).
//!
//! Out, one line per line in:
//! `{"t_s", "command_mm_deg": [...], "state", "reason", "loss", "strain_px", "estimate_mm_deg"}`
//! — the pose to command next, the controller's state (`seeking`, `holding`,
//! `succeeded`, `aborted`), why it aborted (`strain_limit`, `time_limit`, else `null`),
//! the objective (4.3) (m) and strain (px) of this line's frame when it registered.
//! A malformed line is an error naming its line and field, never a panic.

use std::io::{BufRead, Write};
use std::path::Path;

use serde::Serialize;

use crate::procedure::{
    Controller, InsertParams, State, mm_deg_from_si as mm_deg, si_from_mm_deg as si,
};
use crate::strain::StrainReading;
use crate::{Error, Result};

/// One input line, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Time (s).
    pub t_s: f64,
    /// Measured tip pose (mm, degrees).
    pub pose_mm_deg: [f64; 6],
    /// The new tactile frame's PNG, if one arrived.
    pub tactile_png: Option<String>,
}

/// One output line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Output {
    /// The input's time (s).
    pub t_s: f64,
    /// The tip pose to command next (mm, degrees).
    pub command_mm_deg: [f64; 6],
    /// `seeking`, `holding`, `succeeded` or `aborted`.
    pub state: &'static str,
    /// Why the controller aborted or holds (`strain_limit`, `time_limit`, a tracker status).
    pub reason: Option<String>,
    /// The objective (4.3) at this line's frame (m), when it registered.
    pub loss: Option<f64>,
    /// The strain (4.1) of this line's frame (px), when it registered.
    pub strain_px: Option<f64>,
    /// The estimate `theta_hat` (mm, degrees).
    pub estimate_mm_deg: [f64; 6],
}

fn bad(line: usize, field: &'static str, reason: impl Into<String>) -> Error {
    Error::Protocol {
        line,
        field,
        reason: reason.into(),
    }
}

/// Parses line `line` (1-based).
///
/// # Errors
/// [`Error::Protocol`] naming the field at fault.
pub fn parse_input(line: usize, text: &str) -> Result<Input> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad(line, "line", format!("not JSON: {e}")))?;
    let serde_json::Value::Object(map) = value else {
        return Err(bad(line, "line", "expected a JSON object"));
    };
    for key in map.keys() {
        if !matches!(
            key.as_str(),
            "t_s" | "pose_mm_deg" | "tactile_png" | "tactile" | "inserted" | "flagged"
        ) {
            return Err(Error::Protocol {
                line,
                field: "line",
                reason: format!("unknown field `{key}`; expected t_s, pose_mm_deg, tactile_png"),
            });
        }
    }
    let t_s = map
        .get("t_s")
        .ok_or_else(|| bad(line, "t_s", "missing (time in seconds)"))?
        .as_f64()
        .filter(|t| t.is_finite())
        .ok_or_else(|| bad(line, "t_s", "must be a finite number (s)"))?;
    let pose = map
        .get("pose_mm_deg")
        .ok_or_else(|| {
            bad(
                line,
                "pose_mm_deg",
                "missing ([x, y, z, a, b, c], mm and degrees)",
            )
        })?
        .as_array()
        .ok_or_else(|| bad(line, "pose_mm_deg", "must be an array of 6 numbers"))?;
    if pose.len() != 6 {
        return Err(bad(
            line,
            "pose_mm_deg",
            format!("must hold 6 numbers, got {}", pose.len()),
        ));
    }
    let mut pose_mm_deg = [0.0; 6];
    for (o, v) in pose_mm_deg.iter_mut().zip(pose) {
        *o = v
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| bad(line, "pose_mm_deg", format!("{v} is not a finite number")))?;
    }
    let tactile_png = match map.get("tactile_png") {
        None | Some(serde_json::Value::Null) => None,
        Some(serde_json::Value::String(s)) => Some(s.clone()),
        Some(v) => {
            return Err(bad(
                line,
                "tactile_png",
                format!("must be a path or null, got {v}"),
            ));
        }
    };
    if let Some(v) = map.get("tactile") {
        if !v.is_null() {
            return Err(bad(
                line,
                "tactile",
                "inline tactile images are not read; write the frame to a PNG and give its path as tactile_png",
            ));
        }
    }
    Ok(Input {
        t_s,
        pose_mm_deg,
        tactile_png,
    })
}

/// The protocol's session: the controller, created by the first line.
#[derive(Debug)]
pub struct Session {
    params: InsertParams,
    depth_m: f64,
    controller: Option<Controller>,
    line: usize,
    last_t_s: f64,
}

impl Session {
    /// A session inserting `depth_m` from the first line's pose.
    pub fn new(params: InsertParams, depth_m: f64) -> Self {
        Self {
            params,
            depth_m,
            controller: None,
            line: 0,
            last_t_s: f64::NEG_INFINITY,
        }
    }

    /// Handles one input line (text); `None` for a blank line.
    ///
    /// # Errors
    /// [`Error::Protocol`] on a malformed line or an unreadable frame; the controller's
    /// errors.
    pub fn handle(&mut self, text: &str) -> Result<Option<Output>> {
        self.line += 1;
        let line = self.line;
        if text.trim().is_empty() {
            return Ok(None);
        }
        let input = parse_input(line, text)?;
        if input.t_s < self.last_t_s {
            return Err(bad(
                line,
                "t_s",
                format!(
                    "time must not go back: {} s after {} s",
                    input.t_s, self.last_t_s
                ),
            ));
        }
        self.last_t_s = input.t_s;
        let frame = match &input.tactile_png {
            Some(path) => Some(
                embodied_core::image::load_gray(Path::new(path))
                    .map_err(|e| bad(line, "tactile_png", format!("`{path}`: {e}")))?,
            ),
            None => None,
        };
        let pose = si(&input.pose_mm_deg);
        if self.controller.is_none() {
            self.controller = Some(
                Controller::new(self.params.clone(), pose, input.t_s, self.depth_m)
                    .map_err(|e| bad(line, "pose_mm_deg", e.to_string()))?,
            );
        }
        let Some(controller) = self.controller.as_mut() else {
            return Err(bad(line, "line", "no controller"));
        };
        let d = controller.on_tick(input.t_s, &pose, frame.as_ref())?;
        let reason = match d.state {
            State::Aborted(a) => Some(a.as_str().to_string()),
            State::Holding { status } => Some(status.as_str().to_string()),
            _ => None,
        };
        Ok(Some(Output {
            t_s: input.t_s,
            command_mm_deg: mm_deg(&d.command),
            state: d.state.as_str(),
            reason,
            loss: d.loss,
            strain_px: match d.strain {
                Some(StrainReading::Registered { strain_px, .. }) => Some(strain_px),
                _ => None,
            },
            estimate_mm_deg: mm_deg(&controller.estimate()),
        }))
    }
}

/// Serves the protocol from `input` to `output` until the input ends (one output line per
/// input line, flushed); returns the lines answered.
///
/// # Errors
/// The first malformed line's error; reading or writing failures as [`Error::Rig`].
pub fn serve(
    params: InsertParams,
    depth_m: f64,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<usize> {
    let mut session = Session::new(params, depth_m);
    let mut n = 0;
    for text in input.lines() {
        let text = text.map_err(|e| Error::Rig(format!("reading the input: {e}")))?;
        if let Some(out) = session.handle(&text)? {
            let json = serde_json::to_string(&out)
                .map_err(|e| Error::Rig(format!("writing a line: {e}")))?;
            writeln!(output, "{json}")
                .and_then(|_| output.flush())
                .map_err(|e| Error::Rig(format!("writing the output: {e}")))?;
            n += 1;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_lines_name_their_field() {
        let field = |text: &str| match parse_input(3, text) {
            Err(Error::Protocol { line: 3, field, .. }) => field,
            other => panic!("{text}: {other:?}"),
        };
        assert_eq!(field("not json"), "line");
        assert_eq!(field("[1, 2]"), "line");
        assert_eq!(field(r#"{"pose_mm_deg": [0,0,0,0,0,0]}"#), "t_s");
        assert_eq!(
            field(r#"{"t_s": "soon", "pose_mm_deg": [0,0,0,0,0,0]}"#),
            "t_s"
        );
        assert_eq!(field(r#"{"t_s": 0}"#), "pose_mm_deg");
        assert_eq!(
            field(r#"{"t_s": 0, "pose_mm_deg": [0,0,0]}"#),
            "pose_mm_deg"
        );
        assert_eq!(
            field(r#"{"t_s": 0, "pose_mm_deg": [0,0,0,0,0,"x"]}"#),
            "pose_mm_deg"
        );
        assert_eq!(
            field(r#"{"t_s": 0, "pose_mm_deg": [0,0,0,0,0,0], "tactile_png": 5}"#),
            "tactile_png"
        );
        assert_eq!(
            field(r#"{"t_s": 0, "pose_mm_deg": [0,0,0,0,0,0], "tactile": {"png_base64": ""}}"#),
            "tactile"
        );
        assert_eq!(
            field(r#"{"t_s": 0, "pose_mm_deg": [0,0,0,0,0,0], "speed": 1}"#),
            "line"
        );
        let msg = parse_input(3, r#"{"t_s": 0}"#).unwrap_err().to_string();
        assert!(
            msg.contains("line 3") && msg.contains("pose_mm_deg"),
            "{msg}"
        );
    }

    #[test]
    fn a_missing_png_is_an_error_naming_the_field() {
        let mut s = Session::new(InsertParams::default(), 0.01);
        let e = s
            .handle(
                r#"{"t_s": 0, "pose_mm_deg": [0,0,0,0,0,0], "tactile_png": "/nonexistent/f.png"}"#,
            )
            .unwrap_err();
        assert!(
            matches!(
                e,
                Error::Protocol {
                    line: 1,
                    field: "tactile_png",
                    ..
                }
            ),
            "{e:?}"
        );
    }

    #[test]
    fn time_going_back_is_an_error_naming_t_s() {
        let mut s = Session::new(InsertParams::default(), 0.01);
        s.handle(r#"{"t_s": 1, "pose_mm_deg": [0,0,0,0,0,0]}"#)
            .unwrap();
        let flat = std::env::temp_dir().join(format!("es-insert-flat-{}.png", std::process::id()));
        embodied_core::image::save_gray(
            &flat,
            &embodied_core::image::GrayImage::new(32, 24, 0.5).unwrap(),
        )
        .unwrap();
        let line = format!(
            r#"{{"t_s": 2, "pose_mm_deg": [0,0,0,0,0,0], "tactile_png": "{}"}}"#,
            flat.display()
        );
        s.handle(&line).unwrap();
        let line = format!(
            r#"{{"t_s": 1.5, "pose_mm_deg": [0,0,0,0,0,0], "tactile_png": "{}"}}"#,
            flat.display()
        );
        let e = s.handle(&line).unwrap_err();
        let _ = std::fs::remove_file(&flat);
        assert!(
            matches!(
                e,
                Error::Protocol {
                    line: 3,
                    field: "t_s",
                    ..
                }
            ),
            "{e:?}"
        );
    }
}

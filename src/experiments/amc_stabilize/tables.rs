//! Tables 5.1 and 5.2 with our figures beside the dissertation's, and the headline
//! figures `reproduce` checks against their goals.

use std::fmt::Write as _;

use super::dissertation::{DISSERTATION_FPS, DissertationRow, dissertation_row};
use super::results::{SequenceResult, SequenceTruth, Stream};
use crate::experiments::Headline;
use crate::report::{Table, mean};

/// A per-frame image metric of section 5.4.2, as the tables list them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// RMS normal flow (5.16, px per frame).
    NormalFlow,
    /// RMS difference of consecutive frames `ΔI`.
    RmsDifference,
    /// Sharpness (RMS Sobel gradient).
    Sharpness,
    /// Valid pixels (%).
    ValidPixels,
}

impl Metric {
    /// The four, in the order of Tables 5.1 and 5.2.
    pub const ALL: [Metric; 4] = [
        Metric::NormalFlow,
        Metric::RmsDifference,
        Metric::Sharpness,
        Metric::ValidPixels,
    ];

    /// The row label in the tables.
    pub const fn label(self) -> &'static str {
        match self {
            Metric::NormalFlow => "NF RMS (px)",
            Metric::RmsDifference => "dI RMS",
            Metric::Sharpness => "Sharpness",
            Metric::ValidPixels => "Valid pix. (%)",
        }
    }

    /// Digits after the decimal point in the tables.
    const fn digits(self) -> usize {
        match self {
            Metric::NormalFlow | Metric::RmsDifference => 3,
            Metric::Sharpness => 4,
            Metric::ValidPixels => 1,
        }
    }

    /// Our value in a row of `results.json`.
    pub fn of(self, r: &SequenceResult) -> Option<f64> {
        match self {
            Metric::NormalFlow => r.nf_rms,
            Metric::RmsDifference => r.di_rms,
            Metric::Sharpness => r.sharpness,
            Metric::ValidPixels => r.valid_pct,
        }
    }

    /// The dissertation's value for one of the [`Stream::BENCHMARK`] streams (`None` for
    /// the others, which the dissertation does not measure).
    pub fn dissertation(self, d: &DissertationRow, stream: Stream) -> Option<f64> {
        let k = Stream::BENCHMARK.iter().position(|s| *s == stream)?;
        let values = match self {
            Metric::NormalFlow => &d.nf,
            Metric::RmsDifference => &d.di,
            Metric::Sharpness => &d.sharpness,
            Metric::ValidPixels => &d.valid,
        };
        Some(values[k])
    }
}

/// The headline figures of a set of results.
pub fn headlines(
    results: &[SequenceResult],
    fps_stab: f64,
    fps_sacc: f64,
    quick: bool,
) -> Vec<Headline> {
    let by = |mode: Stream| -> Vec<&SequenceResult> {
        results.iter().filter(|r| r.mode == mode).collect()
    };
    let (none, stab, sacc) = (
        by(Stream::Reference),
        by(Stream::Smooth),
        by(Stream::Saccade),
    );
    let names: Vec<&str> = none.iter().map(|r| r.name.as_str()).collect();
    let diss: Vec<&DissertationRow> = names.iter().filter_map(|n| dissertation_row(n)).collect();
    let m = |rs: &[&SequenceResult], metric: Metric| mean(rs.iter().filter_map(|r| metric.of(r)));
    let dm = |metric: Metric, stream: Stream| {
        mean(diss.iter().filter_map(|d| metric.dissertation(d, stream)))
    };
    let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    let note = if quick {
        "quick settings (2 s sequences)"
    } else {
        ""
    };
    let check = |v: Option<f64>, f: &dyn Fn(f64) -> bool| v.map(f);
    let nf_stab = ratio(m(&stab, Metric::NormalFlow), m(&none, Metric::NormalFlow));
    let nf_sacc = ratio(m(&sacc, Metric::NormalFlow), m(&none, Metric::NormalFlow));
    let loss =
        ratio(m(&stab, Metric::Sharpness), m(&none, Metric::Sharpness)).map(|r| 100.0 * (1.0 - r));
    let d_loss = ratio(
        dm(Metric::Sharpness, Stream::Smooth),
        dm(Metric::Sharpness, Stream::Reference),
    )
    .map(|r| 100.0 * (1.0 - r));
    let err = {
        let e: Vec<f64> = stab
            .iter()
            .filter_map(|r| r.orientation_error_deg_rms.map(|e| e * e * r.frames as f64))
            .collect();
        let n: usize = stab.iter().map(|r| r.frames).sum();
        (n > 0 && !e.is_empty()).then(|| (e.iter().sum::<f64>() / n as f64).sqrt())
    };
    let rel = {
        let e: f64 = stab
            .iter()
            .filter_map(|r| {
                r.frame_rotation_error_deg_rms
                    .map(|e| e * e * r.frames as f64)
            })
            .sum();
        let n: usize = stab.iter().map(|r| r.frames).sum();
        (n > 0).then(|| (e / n as f64).sqrt())
    };
    vec![
        Headline::new(
            "NF RMS ratio stab/none",
            nf_stab,
            ratio(
                dm(Metric::NormalFlow, Stream::Smooth),
                dm(Metric::NormalFlow, Stream::Reference),
            ),
            "<= 0.75",
            check(nf_stab, &|v| v <= 0.75),
        )
        .note(note),
        Headline::new(
            "NF RMS ratio sacc/none",
            nf_sacc,
            ratio(
                dm(Metric::NormalFlow, Stream::Saccade),
                dm(Metric::NormalFlow, Stream::Reference),
            ),
            "<= 0.2",
            check(nf_sacc, &|v| v <= 0.2),
        )
        .note(note),
        Headline::new(
            "sharpness loss stab vs none (%)",
            loss,
            d_loss,
            "<= 12",
            check(loss, &|v| v <= 12.0),
        )
        .note(note),
        Headline::new(
            "valid pixels stab (%)",
            m(&stab, Metric::ValidPixels),
            dm(Metric::ValidPixels, Stream::Smooth),
            ">= 99",
            check(m(&stab, Metric::ValidPixels), &|v| v >= 99.0),
        )
        .note(note),
        Headline::new(
            "valid pixels sacc (%)",
            m(&sacc, Metric::ValidPixels),
            dm(Metric::ValidPixels, Stream::Saccade),
            ">= 97",
            check(m(&sacc, Metric::ValidPixels), &|v| v >= 97.0),
        )
        .note(note),
        Headline::new(
            "orientation error vs ground truth (deg RMS)",
            err,
            None,
            "< 0.2",
            check(err, &|v| v < 0.2),
        )
        .note(format!(
            "{note}{}absolute R_0i, includes drift from translation parallax",
            if note.is_empty() { "" } else { "; " }
        )),
        Headline::new(
            "frame-to-frame rotation error (deg RMS)",
            rel,
            None,
            "< 0.2",
            check(rel, &|v| v < 0.2),
        )
        .note(note),
        Headline::new(
            "stabilizer speed, smooth (fps)",
            Some(fps_stab),
            Some(DISSERTATION_FPS[0]),
            ">= 500",
            Some(fps_stab >= 500.0),
        )
        .note(if cfg!(debug_assertions) {
            "debug build: speed not meaningful"
        } else {
            "one thread, push_into only"
        }),
        Headline::new(
            "stabilizer speed, saccade (fps)",
            Some(fps_sacc),
            Some(DISSERTATION_FPS[1]),
            "",
            None,
        ),
    ]
}

/// `v` with `digits` decimals, `-` when there is none.
pub(super) fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The layout of Tables 5.1/5.2: metric x method rows, one column per sequence, each
/// cell `ours (dissertation)`.
pub fn tables_text(results: &[SequenceResult], truth: &[SequenceTruth]) -> String {
    let mut text = String::new();
    for table in [1u8, 2] {
        let names: Vec<&str> = truth
            .iter()
            .filter(|t| t.table == table)
            .map(|t| t.name.as_str())
            .collect();
        if names.is_empty() {
            continue;
        }
        let mut t = Table::new(
            ["Metric", "Method"]
                .into_iter()
                .map(String::from)
                .chain(names.iter().map(|n| n.to_string())),
        )
        .left_aligned(2);
        let get =
            |name: &str, mode: Stream| results.iter().find(|r| r.name == name && r.mode == mode);
        for metric in Metric::ALL {
            for (k, mode) in Stream::BENCHMARK.into_iter().enumerate() {
                let mut cells = vec![
                    if k == 0 {
                        metric.label().to_string()
                    } else {
                        String::new()
                    },
                    mode.to_string(),
                ];
                for n in &names {
                    let ours = get(n, mode).and_then(|r| metric.of(r));
                    let d = dissertation_row(n).and_then(|d| metric.dissertation(d, mode));
                    cells.push(format!(
                        "{} ({})",
                        fmt(ours, metric.digits()),
                        fmt(d, metric.digits())
                    ));
                }
                t.row(cells);
            }
        }
        // Angular velocities.
        let mut cells = vec!["w RMS (deg/s)".to_string(), "truth".to_string()];
        for n in &names {
            let w = truth
                .iter()
                .find(|t| t.name == *n)
                .map(|t| t.w_true_rms_dps);
            cells.push(format!(
                "{} ({})",
                fmt(w, 0),
                fmt(dissertation_row(n).map(|d| d.w_image), 0)
            ));
        }
        t.row(cells);
        let mut cells = vec![String::new(), "estimate".to_string()];
        for n in &names {
            cells.push(fmt(get(n, Stream::Smooth).and_then(|r| r.w_rms_dps), 0));
        }
        t.row(cells);
        for (k, mode) in [Stream::Smooth, Stream::Saccade].into_iter().enumerate() {
            let mut cells = vec![
                if k == 0 {
                    "w_view RMS (deg/s)".to_string()
                } else {
                    String::new()
                },
                mode.to_string(),
            ];
            for n in &names {
                cells.push(format!(
                    "{} ({})",
                    fmt(get(n, mode).and_then(|r| r.w_view_rms_dps), 0),
                    fmt(dissertation_row(n).map(|d| d.w_view[k]), 0)
                ));
            }
            t.row(cells);
        }
        let mut cells = vec!["orient. err (deg)".to_string(), "stab".to_string()];
        for n in &names {
            cells.push(fmt(
                get(n, Stream::Smooth).and_then(|r| r.orientation_error_deg_rms),
                3,
            ));
        }
        t.row(cells);
        let mut cells = vec![String::new(), "frame-to-frame".to_string()];
        for n in &names {
            cells.push(fmt(
                get(n, Stream::Smooth).and_then(|r| r.frame_rotation_error_deg_rms),
                3,
            ));
        }
        t.row(cells);
        let mut cells = vec!["V RMS (m/s)".to_string(), "truth".to_string()];
        for n in &names {
            cells.push(fmt(
                truth.iter().find(|t| t.name == *n).map(|t| t.speed_rms_mps),
                3,
            ));
        }
        t.row(cells);
        let _ = writeln!(
            text,
            "Table 5.{table}: ours (dissertation), synthetic benchmark\n{}",
            t.render()
        );
    }
    text
}

/// Renders the headline rows as a table.
pub fn headlines_text(h: &[Headline]) -> String {
    let mut t = Table::new(["figure", "ours", "dissertation", "goal", "met"]);
    for x in h {
        t.row([
            x.figure.clone(),
            fmt(x.ours, 3),
            fmt(x.dissertation, 3),
            x.goal.clone(),
            match x.met {
                Some(true) => "yes".into(),
                Some(false) => "NO".into(),
                None => "".into(),
            },
        ]);
    }
    t.render()
}

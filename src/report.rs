//! What every experiment binary prints and writes: an aligned table on stdout (ours beside
//! the dissertation's figures) and a `results.json` that carries the seed and parameters.

use std::fmt::Write as _;
use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

/// A plain text table, columns aligned: the first column(s) left-aligned, the rest right.
#[derive(Debug, Clone, Default)]
pub struct Table {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
    left_columns: usize,
}

impl Table {
    /// A table with these column headers.
    pub fn new<S: Into<String>>(headers: impl IntoIterator<Item = S>) -> Self {
        Self {
            headers: headers.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
            left_columns: 1,
        }
    }

    /// Left-aligns the first `n` columns (text), right-aligns the rest (numbers).
    /// Default 1.
    pub fn left_aligned(mut self, n: usize) -> Self {
        self.left_columns = n;
        self
    }

    /// Appends a row (missing cells print empty, extra cells are kept).
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) -> &mut Self {
        self.rows.push(cells.into_iter().map(Into::into).collect());
        self
    }

    /// The table as text, one line per row, a rule under the headers.
    pub fn render(&self) -> String {
        let cols = self
            .rows
            .iter()
            .map(Vec::len)
            .chain(std::iter::once(self.headers.len()))
            .max()
            .unwrap_or(0);
        let mut widths = vec![0usize; cols];
        for line in std::iter::once(&self.headers).chain(&self.rows) {
            for (w, cell) in widths.iter_mut().zip(line) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let mut out = String::new();
        let line = |cells: &[String], out: &mut String| {
            for (i, w) in widths.iter().enumerate() {
                let cell = cells.get(i).map(String::as_str).unwrap_or("");
                let sep = if i == 0 { "" } else { "  " };
                if i < self.left_columns {
                    let _ = write!(out, "{sep}{cell:<w$}");
                } else {
                    let _ = write!(out, "{sep}{cell:>w$}");
                }
            }
            out.push('\n');
        };
        line(&self.headers, &mut out);
        let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
        line(&rule, &mut out);
        for row in &self.rows {
            line(row, &mut out);
        }
        out
    }
}

/// `error` and its causes as one line, `outer: cause: cause`, for a binary's error
/// message.
///
/// anyhow's `{:#}` prints every cause after its context, but several of our library
/// errors already spell their cause out in their own message (`image file P: <io error>`
/// with the I/O error also as its `source()`), which `{:#}` would print twice. A cause
/// whose text the line already contains is left out.
pub fn error_chain(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// The headline figures of an experiment as a table: figure, ours, the dissertation's,
/// goal, met; values with `decimals` decimals, `-` where there is none.
pub fn headline_table(headlines: &[crate::experiments::Headline], decimals: usize) -> String {
    let value = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.decimals$}"));
    let mut t = Table::new(["figure", "ours", "dissertation", "goal", "met"]).left_aligned(1);
    for h in headlines {
        t.row([
            h.figure.clone(),
            value(h.ours),
            value(h.dissertation),
            h.goal.clone(),
            h.met
                .map_or("-".into(), |m| if m { "yes" } else { "no" }.to_string()),
        ]);
    }
    t.render()
}

/// The mean of `values`, `None` when there are none.
pub fn mean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (s, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// The progress bar every experiment draws on stderr: `msg [=====>   ] pos/len unit,
/// rate, eta` on a terminal; when stderr is not a terminal (a pipe, a CI log) the same
/// figures as one plain line every [`PLAIN_PROGRESS_EVERY`]; hidden when `show` is false.
/// `len: None` (a stream of unknown length) gives a counter instead of a bar.
pub fn progress(len: Option<u64>, msg: &str, unit: &str, show: bool) -> ProgressBar {
    use std::io::IsTerminal as _;
    if !show {
        return ProgressBar::hidden();
    }
    let terminal = std::io::stderr().is_terminal();
    let pb = match len {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    let template = match (len.is_some(), terminal) {
        (true, true) => format!(
            "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{per_sec}}, {{elapsed}} eta {{eta}}"
        ),
        (false, true) => format!("{{msg}} {{spinner}} {{pos}} {unit}, {{per_sec}}, {{elapsed}}"),
        (true, false) => format!(
            "{{msg}}: {{pos}}/{{len}} {unit} ({{percent}} %), {{per_sec}}, {{elapsed}} elapsed, eta {{eta}}"
        ),
        (false, false) => format!("{{msg}}: {{pos}} {unit}, {{per_sec}}, {{elapsed}} elapsed"),
    };
    if !terminal {
        pb.set_draw_target(indicatif::ProgressDrawTarget::term_like_with_hz(
            Box::new(PlainLines::default()),
            1,
        ));
    }
    pb.set_style(
        ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// How often [`progress`] prints its line when stderr is not a terminal.
pub const PLAIN_PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

/// A draw target for a pipe: each drawn state as one line on stderr, at most one per
/// [`PLAIN_PROGRESS_EVERY`] (the first at once); cursor moves and clears are ignored.
#[derive(Debug, Default)]
struct PlainLines {
    last: std::sync::Mutex<Option<std::time::Instant>>,
}

impl indicatif::TermLike for PlainLines {
    fn width(&self) -> u16 {
        160
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        use std::io::Write as _;
        let line = s.trim_end();
        if line.is_empty() {
            return Ok(());
        }
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        let now = std::time::Instant::now();
        if last.is_some_and(|t| now.duration_since(t) < PLAIN_PROGRESS_EVERY) {
            return Ok(());
        }
        *last = Some(now);
        writeln!(std::io::stderr(), "{line}")
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Writes `value` as pretty JSON to `path`, creating parent folders.
pub fn write_json(path: &Path, value: &impl Serialize) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create folder {}: {e}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n")
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(())
}

/// A short description of the machine for benchmark reports: logical cores and CPU model.
pub fn machine_description() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    format!("{cores} logical cores, {model}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_chain_names_each_cause_once() {
        use anyhow::Context;
        let missing = std::env::temp_dir().join("embodied-no-such-image-4711.png");
        let err = embodied_core::image::load_gray(&missing)
            .context("reading --template")
            .unwrap_err();
        let io = std::fs::File::open(&missing).unwrap_err().to_string();
        let line = error_chain(&err);
        assert!(
            line.starts_with("reading --template: image file "),
            "{line}"
        );
        assert!(line.contains("embodied-no-such-image-4711.png"), "{line}");
        // anyhow's `{:#}` repeats the I/O error the image error already spells out.
        assert_eq!(format!("{err:#}").matches(&io).count(), 2, "{err:#}");
        assert_eq!(line.matches(&io).count(), 1, "{line}");
        // A context without its cause in its text keeps the cause.
        let plain = anyhow::anyhow!("disk full").context("writing results.json");
        assert_eq!(error_chain(&plain), "writing results.json: disk full");
    }

    #[test]
    fn mean_of_nothing_is_none() {
        assert_eq!(mean(std::iter::empty()), None);
        assert_eq!(mean([1.0, 2.0, 6.0]), Some(3.0));
    }

    #[test]
    fn table_aligns_columns() {
        let mut t = Table::new(["warp", "solves/s"]);
        t.row(["affine", "21000"]).row(["rotation", "1200"]);
        let text = t.render();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines.iter().all(|l| l.len() == lines[0].len()), "{text}");
        assert!(lines[2].starts_with("affine  ") && lines[2].ends_with("21000"));
    }
}

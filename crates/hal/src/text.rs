//! Line-oriented text files (EuRoC CSV, TUM trajectories).

/// The data lines of `text` with their 1-based line numbers, trimmed; blank lines and `#`
/// comments are skipped.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, line)| (i + 1, line.trim()))
        .filter(|(_, line)| !line.is_empty() && !line.starts_with('#'))
}

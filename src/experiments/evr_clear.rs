//! Not implemented yet (placeholder so `reproduce` can list it).

use super::{Headline, Settings};

/// Runs the experiment; not implemented yet.
///
/// # Errors
/// Always, until the experiment exists.
pub fn reproduce(_settings: &Settings) -> anyhow::Result<Vec<Headline>> {
    anyhow::bail!("not implemented yet")
}

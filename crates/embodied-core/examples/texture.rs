//! Writes the workspace's procedural test textures as PNGs, to look at them:
//! `cargo run -p embodied-core --example texture -- [OUT_DIR] [SEED]`.

use embodied_core::image::save_gray;
use embodied_core::texture::{dead_leaves, fractal_noise, natural_texture};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().unwrap_or_else(|| ".".into()));
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    std::fs::create_dir_all(&dir)?;
    save_gray(
        dir.join("fractal_noise.png"),
        &fractal_noise(320, 240, seed)?,
    )?;
    save_gray(
        dir.join("dead_leaves.png"),
        &dead_leaves(320, 240, seed, 0)?,
    )?;
    save_gray(
        dir.join("natural_texture.png"),
        &natural_texture(320, 240, seed)?,
    )?;
    println!(
        "wrote fractal_noise.png, dead_leaves.png, natural_texture.png to {}",
        dir.display()
    );
    Ok(())
}

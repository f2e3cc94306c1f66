//! A first use of lk-tracker: align an image to a template with an affine warp.
//!
//! The image is the template seen through a known affine warp (rendered by bilinear
//! sampling), so the printed estimate can be compared with the truth.
//!
//! Run: `cargo run -p lk-tracker --example lk-tracker-quickstart`

use embodied_core::image::GrayImage;
use embodied_core::texture::natural_texture;
use lk_tracker::{Affine, PixelSelection, Rect, Solver, SolverParams, Warp};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (width, height) = (200, 200);
    // A natural-image-like texture, smoothed by one pyramid reduction.
    let template = natural_texture(2 * width, 2 * height, 42)?.pyr_down();
    // The truth, image_from_template: x' = A x + b, a 2 % scale, a slight shear and a shift.
    let truth = Affine::from_rows([[1.02, 0.01, 2.5], [-0.015, 0.99, -1.75]])?;
    let inverse = truth.inverse()?;
    let image = GrayImage::from_fn(width, height, |x, y| {
        let (u, v) = inverse.apply_f64(x as f64, y as f64);
        template.sample_bilinear(u as f32, v as f32).unwrap_or(0.5)
    })?;

    let params = SolverParams {
        selection: PixelSelection::Subsample(4000),
        ..SolverParams::default()
    };
    let rect = Rect::new(50, 50, 100, 100);
    let mut solver = Solver::<Affine>::new(&template, rect, (), params)?;
    let (estimate, info) = solver.solve(&image, &Affine::identity(&()))?;

    println!("status      {}", info.status);
    println!(
        "iterations  {} ({} passes over the template)",
        info.iterations, info.passes
    );
    println!("rms         {:.5} (intensity)", info.rms);
    println!("truth       {:?}", truth.rows());
    println!("estimate    {:?}", estimate.rows());
    Ok(())
}

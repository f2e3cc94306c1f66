//! `lk-track`: align a template rectangle to an image with inverse-compositional
//! Lucas–Kanade and print the result as one JSON object.
//!
//! ```text
//! lk-track --warp affine --template A.png --image B.png --rect 50,50,100,100 --pixels 4000
//! ```

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use embodied::cli::{self, flag};
use embodied_core::camera::Pinhole;
use embodied_core::image::{GrayImage, load_gray};
use lk_tracker::{
    Affine, GradientKind, Homography, HomographyGeometry, Info, Loss, PixelSelection, Rect,
    Rotation, Tracker, TrackerParams, Translation, Warp,
};
use serde_json::json;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum WarpArg {
    /// 2 parameters: (tx, ty).
    Translation,
    /// 6 parameters: [[1+p1, p3, p5], [p2, 1+p4, p6]] (chapter 2).
    Affine,
    /// 8 parameters: displacements (dx, dy) of the rectangle's 4 corners (chapter 4).
    Homography,
    /// 3 parameters: so(3) rotation vector, pixels mapped by K R K^-1 (chapter 5).
    Rotation,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SelectArg {
    /// Every pixel of the rectangle.
    All,
    /// N pixels spread regularly over the rectangle (needs --pixels).
    Subsample,
    /// The N pixels of largest gradient magnitude (needs --pixels).
    Gradient,
}

/// Align the rectangle --rect of --template to --image by inverse-compositional
/// Lucas–Kanade; print one JSON object with the warp parameters, the rectangle's corners
/// mapped into the image, the solver status, iterations, RMS residual, valid-pixel fraction
/// and the solve time.
///
/// Pixel coordinates put pixel centres on integers (OpenCV's convention). The corners
/// reported are the points (x,y), (x+w,y), (x+w,y+h), (x,y+h) of the rectangle mapped by
/// the estimated warp into the image. A solve that ends without a usable estimate
/// (diverged, insufficient texture, left the image) prints its JSON and exits 1.
#[derive(Parser, Debug)]
#[command(name = "lk-track", version, about, long_about, after_help = cli::AFTER_HELP, allow_negative_numbers = true)]
struct Args {
    /// Warp model.
    #[arg(long, value_enum)]
    warp: WarpArg,
    /// Template image (PNG or any format the `image` crate reads; converted to gray).
    #[arg(long)]
    template: PathBuf,
    /// Image to align the template to (same size for the rotation warp).
    #[arg(long)]
    image: PathBuf,
    /// Template rectangle x,y,w,h in pixels (default: the whole template image).
    #[arg(long, value_parser = cli::check::parse_rect)]
    rect: Option<Rect>,
    /// Use N template pixels (regular subsample unless --select says otherwise).
    #[arg(long)]
    pixels: Option<usize>,
    /// How template pixels are chosen (default: subsample with --pixels, else all).
    #[arg(long, value_enum)]
    select: Option<SelectArg>,
    /// Focal length in x (pixels, above 0 and at most 1e6); required for --warp rotation.
    #[arg(long)]
    fx: Option<f64>,
    /// Focal length in y (pixels); default: fx.
    #[arg(long)]
    fy: Option<f64>,
    /// Principal point x (pixels); default: (width - 1) / 2.
    #[arg(long)]
    cx: Option<f64>,
    /// Principal point y (pixels); default: (height - 1) / 2.
    #[arg(long)]
    cy: Option<f64>,
    /// Initial warp parameters, comma separated (as printed in "params").
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    init: Option<Vec<f64>>,
    /// Coarse-to-fine pyramid levels (1 = no pyramid, at most 8).
    #[arg(long, default_value_t = 1)]
    pyramid: usize,
    /// Huber loss threshold in intensity units (above 0, at most 1); default: plain least
    /// squares.
    #[arg(long)]
    huber: Option<f64>,
    /// Also estimate a gain and bias (I = (1+g) T + b): robust to lighting changes.
    #[arg(long)]
    photometric: bool,
    /// Template gradients by Sobel-3 instead of central differences.
    #[arg(long)]
    sobel: bool,
    /// Maximum Gauss–Newton iterations per level (at least 1).
    #[arg(long, default_value_t = 50)]
    max_iterations: usize,
}

fn main() -> std::process::ExitCode {
    cli::run_main("lk-track", run)
}

/// Every numeric flag in its range, before the images are read.
fn check_flags(args: &Args) -> Result<()> {
    flag("--pyramid", "").count(args.pyramid, 1, 8)?;
    flag("--max-iterations", "").count(args.max_iterations, 1, usize::MAX)?;
    if let Some(n) = args.pixels {
        flag("--pixels", "px").count(n, 1, usize::MAX)?;
    }
    if let Some(k) = args.huber {
        flag("--huber", "").positive_up_to(k, 1.0)?;
    }
    for (name, v) in [("--fx", args.fx), ("--fy", args.fy)] {
        if let Some(f) = v {
            flag(name, "px").positive_up_to(f, 1e6)?;
        }
    }
    for (name, v) in [("--cx", args.cx), ("--cy", args.cy)] {
        if let Some(c) = v {
            flag(name, "px").within(c, -1e6, 1e6)?;
        }
    }
    if let Some(init) = &args.init {
        if let Some(bad) = init.iter().find(|v| !v.is_finite()) {
            bail!("--init must hold finite numbers, got {bad}");
        }
    }
    Ok(())
}

fn run() -> Result<()> {
    let args = Args::parse();
    check_flags(&args)?;
    let template = load_gray(&args.template).context("reading --template")?;
    let image = load_gray(&args.image).context("reading --image")?;
    let rect = args.rect.unwrap_or_else(|| Rect::full(&template));
    rect.check_inside(template.width(), template.height())
        .context("--rect does not fit inside the template image")?;
    // Each pyramid level halves the rectangle; the coarsest must keep MIN_LEVEL_SIDE.
    let min_side = lk_tracker::MIN_LEVEL_SIDE << (args.pyramid - 1);
    if rect.width < min_side || rect.height < min_side {
        bail!(
            "--rect is {} x {} px; with --pyramid {} it must be at least {min_side} x {min_side} px{}",
            rect.width,
            rect.height,
            args.pyramid,
            if args.pyramid > 1 {
                " (or give fewer pyramid levels)"
            } else {
                ""
            }
        );
    }

    let selection = match (args.select, args.pixels) {
        (None | Some(SelectArg::All), None) => PixelSelection::All,
        (Some(SelectArg::All), Some(_)) => bail!("--select all takes no --pixels"),
        (None | Some(SelectArg::Subsample), Some(n)) => PixelSelection::Subsample(n),
        (Some(SelectArg::Gradient), Some(n)) => PixelSelection::LargestGradient(n),
        (Some(s), None) => bail!("--select {s:?} needs --pixels N"),
    };
    let mut params = TrackerParams {
        pyramid_levels: args.pyramid,
        ..TrackerParams::default()
    };
    params.solver.selection = selection;
    params.solver.max_iterations = args.max_iterations;
    params.solver.photometric = args.photometric;
    if args.sobel {
        params.solver.gradient = GradientKind::Sobel;
    }
    if let Some(k) = args.huber {
        params.solver.loss = Loss::Huber { k };
    }

    let out = match args.warp {
        WarpArg::Translation => track::<Translation>(&args, &template, &image, rect, (), params),
        WarpArg::Affine => track::<Affine>(&args, &template, &image, rect, (), params),
        WarpArg::Homography => {
            let geometry = HomographyGeometry::from_rect(&rect)?;
            track::<Homography>(&args, &template, &image, rect, geometry, params)
        }
        WarpArg::Rotation => {
            if image.dimensions() != template.dimensions() {
                bail!(
                    "--warp rotation needs template and image of one camera (same size): {}x{} vs {}x{}",
                    template.width(),
                    template.height(),
                    image.width(),
                    image.height()
                );
            }
            let Some(fx) = args.fx else {
                bail!(
                    "--warp rotation needs the camera intrinsics: give at least --fx (and --fy, --cx, --cy)"
                );
            };
            let camera = Pinhole::new(
                fx,
                args.fy.unwrap_or(fx),
                args.cx.unwrap_or((template.width() as f64 - 1.0) / 2.0),
                args.cy.unwrap_or((template.height() as f64 - 1.0) / 2.0),
            )
            .context("invalid intrinsics")?;
            track::<Rotation>(&args, &template, &image, rect, camera, params)
        }
    }?;
    println!("{}", serde_json::to_string(&out)?);
    match out["status"].as_str() {
        Some("converged" | "max_iterations") => Ok(()),
        Some("left_image") => cli::no_estimate(
            "the solve left the image: too few template pixels warp inside it; give an --init \
             nearer the template's position in the image, a smaller --rect or --pyramid 2-3",
        ),
        Some("insufficient_texture") => cli::no_estimate(
            "the template rectangle has too little texture to align (its gradients are too \
             weak or in one direction only); choose a --rect over edges or texture",
        ),
        other => cli::no_estimate(format!(
            "the solve ended {}: no usable estimate; try --pyramid 2-3, --huber, or an --init closer to the answer",
            other.unwrap_or("without a status")
        )),
    }
}

fn track<W: Warp>(
    args: &Args,
    template: &GrayImage,
    image: &GrayImage,
    rect: Rect,
    geometry: W::Geometry,
    params: TrackerParams,
) -> Result<serde_json::Value> {
    let step_tol_px = params.solver.step_tol_px;
    let mut tracker = Tracker::<W>::new(template, rect, geometry.clone(), params)?;
    if let Some(init) = &args.init {
        if init.len() != W::NUM_PARAMS {
            bail!(
                "--init has {} values; the {} warp has {} parameters",
                init.len(),
                W::NAME,
                W::NUM_PARAMS
            );
        }
        tracker.set_estimate(W::from_params(&geometry, init)?)?;
    }
    let start = Instant::now();
    let (warp, info): (W, Info) = tracker.track(image)?;
    let micros = start.elapsed().as_secs_f64() * 1e6;
    let (x, y, w, h) = (
        rect.x as f64,
        rect.y as f64,
        rect.width as f64,
        rect.height as f64,
    );
    let corners: Vec<[f64; 2]> = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
        .iter()
        .map(|&(cx, cy)| {
            let (u, v) = warp.apply_f64(cx, cy);
            [u, v]
        })
        .collect();
    let mut out = json!({
        "warp": W::NAME,
        "params": warp.params(),
        "corners": corners,
        "status": info.status.as_str(),
        "iterations": info.iterations,
        "rms": info.rms,
        "last_step_px": info.last_step_px,
        "valid_fraction": info.valid_fraction,
        "micros": micros,
    });
    // "converged" also ends a solve whose line search found no decrease along a step of
    // up to `stall_step_px` (1 px): at the minimum to that resolution, or, far from it on
    // fine texture, short of it.
    let stalled =
        info.status == lk_tracker::Status::Converged && info.last_step_px > 10.0 * step_tol_px;
    if stalled {
        eprintln!(
            "lk-track: note: the solve stopped where no part of a {:.2} px Gauss-Newton step lowered the loss (reported as converged); \
             if the RMS residual ({:.4}) is well above the image noise the estimate may be short of the minimum: try --pyramid 2 or 3, or an --init closer to it",
            info.last_step_px, info.rms
        );
    }
    if args.photometric {
        out["gain"] = json!(info.photometric.gain);
        out["bias"] = json!(info.photometric.bias);
    }
    Ok(out)
}

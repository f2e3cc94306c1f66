//! Exploration (temporary).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use lk_tracker::synth::*;
use lk_tracker::*;

fn go<W: Warp>(p: &Problem<W>, truth: &W, grad: GradientKind, noise: f64) -> (f64, usize) {
    let mut params = p.params.clone();
    params.gradient = grad;
    let pf: f64 = 0.0;
    let tpl = gaussian_blur(p.template(), pf).unwrap();
    let mut s = Solver::new(&tpl, p.rect, p.geometry.clone(), params).unwrap();
    let mut img = p.render(truth).unwrap();
    if noise > 0.0 { add_gaussian_noise(&mut img, noise, 7).unwrap(); }
    let img = gaussian_blur(&img, pf).unwrap();
    let id = W::identity(&p.geometry);
    let (w, info) = s.solve(&img, &id).unwrap();
    if std::env::var("LK_CRB").is_ok() { println!("{} crb {:.4} grad_rms {:.4}", W::NAME, s.predicted_corner_rms_px(noise).unwrap(), s.template_info().gradient_rms); }
    (corner_rms_px(&w, truth, &p.rect), info.passes)
}

fn main() {
    let grad = match std::env::var("LK_GRAD").as_deref() { Ok("sobel") => GradientKind::Sobel, _ => GradientKind::CentralDifferences };
    for noise in [0.0, 2.0/255.0] {
        let mut e = [[0.0f64; 4]; 5];
        let mut ps = [0usize; 4];
        for seed in 0..5u64 {
            let p = translation_problem(seed).unwrap();
            let r = go(&p, &Translation::new(1.3, -0.7).unwrap(), grad, noise); e[seed as usize][0] = r.0; ps[0] += r.1;
            let p = affine_problem(seed).unwrap();
            let r = go(&p, &Affine::from_rows([[1.02, 0.01, -1.5],[-0.015, 0.99, 2.2]]).unwrap(), grad, noise); e[seed as usize][1] = r.0; ps[1] += r.1;
            let p = homography_problem(seed).unwrap();
            let t = Homography::from_params(&p.geometry, &[1.0, -0.5, 0.3, 1.2, -0.8, 0.4, 0.6, -1.1]).unwrap();
            let r = go(&p, &t, grad, noise); e[seed as usize][2] = r.0; ps[2] += r.1;
            let p = rotation_problem(seed).unwrap();
            let t = Rotation::from_params(&p.geometry, &[0.004, -0.006, 0.01]).unwrap();
            let r = go(&p, &t, grad, noise); e[seed as usize][3] = r.0; ps[3] += r.1;
        }
        for k in 0..4 {
            let v: Vec<String> = (0..5).map(|s| format!("{:.4}", e[s][k])).collect();
            println!("noise {noise:.4} warp {k}: {} passes {}", v.join(" "), ps[k]);
        }
    }
}

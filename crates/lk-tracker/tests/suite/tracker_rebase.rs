//! The automatic template reset of [`Tracker::track`] (which reuses the pyramid levels it
//! just built for the image) is the same as tracking without automatic resets and
//! calling [`Tracker::rebase`] with the image (which rebuilds the levels from it), bit for
//! bit, over a sequence of frames.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use lk_tracker::synth;
use lk_tracker::{Rotation, Tracker, TrackerParams, Warp};

#[test]
fn automatic_reset_equals_explicit_rebase() {
    let p = synth::rotation_problem(36).unwrap();
    let frames: Vec<_> = (1..9)
        .map(|k| {
            let a = 0.003 * k as f64;
            let truth = Rotation::from_params(&p.geometry, &[a, -0.7 * a, 0.4 * a]).unwrap();
            p.render(&truth).unwrap()
        })
        .collect();
    let params = |reset_every| TrackerParams {
        solver: p.params.clone(),
        pyramid_levels: 3,
        reset_every,
        finest_selection: None,
    };
    let mut auto =
        Tracker::<Rotation>::new(p.template(), p.rect, p.geometry, params(Some(2))).unwrap();
    let mut manual =
        Tracker::<Rotation>::new(p.template(), p.rect, p.geometry, params(None)).unwrap();
    for (k, f) in frames.iter().enumerate() {
        let (wa, ia) = auto.track(f).unwrap();
        let (wm, im) = manual.track(f).unwrap();
        assert!(ia.status.is_usable(), "frame {k}: {ia:?}");
        if manual.frames_since_reset() >= 2 {
            manual.rebase(f).unwrap();
        }
        assert_eq!(wa.params(), wm.params(), "frame {k}: estimates differ");
        assert_eq!(ia, im, "frame {k}: infos differ");
        assert_eq!(
            auto.template_from_first().params(),
            manual.template_from_first().params(),
            "frame {k}"
        );
        assert_eq!(auto.frames_since_reset(), manual.frames_since_reset());
    }
    // The resets happened (frames 2, 4, ...), and the composed estimate follows the truth:
    // the last frame is 0.024 rad about (1, -0.7, 0.4) from the template.
    let total = auto.estimate().compose(auto.template_from_first()).unwrap();
    let truth = Rotation::from_params(&p.geometry, &[0.024, -0.0168, 0.0096]).unwrap();
    let err = total
        .params()
        .iter()
        .zip(truth.params())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-4, "composed estimate off by {err} rad");
}

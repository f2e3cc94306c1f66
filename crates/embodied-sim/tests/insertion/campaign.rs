//! The campaign's start poses: seeded, within chapter 4's 6-DOF ranges (Table 4.2), and
//! a short trial's figures consistent with the world's own counters.

use embodied_sim::worlds::insertion::campaign::{
    CampaignParams, CampaignReport, run_trial, start_pose,
};

#[test]
fn start_poses_are_seeded_and_within_table_4_2_ranges() {
    let params = CampaignParams::default();
    let poses: Vec<[f64; 6]> = (0..200).map(|i| start_pose(&params, i)).collect();
    for p in &poses {
        assert!(
            p[0].abs() <= 2.5 && p[2].abs() <= 2.5 && p[1] == 0.5,
            "{p:?}"
        );
        assert!(p[3..].iter().all(|a| a.abs() <= 10.0), "{p:?}");
    }
    // Uniform over the ranges: the extremes come near the bounds, the mean near 0.
    let max_x = poses.iter().map(|p| p[0].abs()).fold(0.0, f64::max);
    let mean_a: f64 = poses.iter().map(|p| p[3]).sum::<f64>() / poses.len() as f64;
    assert!(
        max_x > 2.3 && mean_a.abs() < 1.5,
        "max |x| {max_x}, mean a {mean_a}"
    );
    assert_eq!(poses[7], start_pose(&params, 7));
    let other = CampaignParams { seed: 1, ..params };
    assert_ne!(poses[7], start_pose(&other, 7));
}

#[test]
fn a_short_trial_counts_what_the_world_counted() {
    let params = CampaignParams {
        duration_s: 0.5,
        ..CampaignParams::default()
    };
    let trial = run_trial(&params, [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(trial.ticks, 7); // 0.5 s at 13 Hz
    assert_eq!(trial.tick_penetration_mm.len(), trial.ticks);
    assert!(trial.substeps >= trial.ticks);
    let one = trial.substeps;
    let report = CampaignReport {
        trials: vec![trial.clone(), trial],
    };
    let (ticks, substeps, _, _) = report.counts();
    assert_eq!((ticks, substeps), (14, 2 * one));
    assert!(report.penetration_quantile_mm(0.99) <= report.max_penetration_mm());
}

//! The trials of Tables 4.1, 4.2 and 4.4 and the dissertation's figures to put beside ours.

use embodied_sim::worlds::insertion::assemblies::PegShape;
use embodied_sim::worlds::insertion::{Fixture, LockKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Which controller a trial runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// The dissertation's extremum seeking controller.
    Esc,
    /// ESC with the stuck/wedged detector and back-off (beyond the dissertation).
    EscBackoff,
    /// The CMA-ES baseline.
    CmaEs,
}

impl ControllerKind {
    /// `"esc"`, `"esc+backoff"`, `"cma-es"`.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Esc => "esc",
            ControllerKind::EscBackoff => "esc+backoff",
            ControllerKind::CmaEs => "cma-es",
        }
    }
}

/// One trial to run.
#[derive(Debug, Clone)]
pub struct TrialSpec {
    /// `"4.1"`, `"4.2"` or `"4.4"`.
    pub table: &'static str,
    /// The controller.
    pub controller: ControllerKind,
    /// The lock or assembly.
    pub fixture: Fixture,
    /// Table 4.1: the perturbed axis (`"x"`, `"z"`, `"rx"`, `"ry"`, `"rz"`).
    pub axis: Option<&'static str>,
    /// Table 4.1: the perturbation (mm or degrees).
    pub offset: Option<f64>,
    /// Start pose offset from alignment `[x y z a b c]` (mm, deg); `y` is the standoff
    /// above the face before clearing.
    pub start: [f64; 6],
    /// The trial's seed (gel noise, back-off and CMA-ES streams).
    pub seed: u64,
}

/// Table 4.1's translation perturbations (mm) and rotations (deg).
pub const T41_MM: [f64; 4] = [-2.5, -1.9, 1.9, 2.5];
/// Table 4.1's rotation perturbations (deg).
pub const T41_DEG: [f64; 4] = [-10.0, -5.0, 5.0, 10.0];
/// Table 4.1's CMA-ES rotation perturbations (deg) on X and Z.
pub const T41_CMA_DEG: [f64; 4] = [-5.0, -2.0, 2.0, 5.0];
/// The axes of Table 4.1 in its column order.
pub const T41_AXES: [&str; 5] = ["x", "z", "rx", "ry", "rz"];

/// Table 4.1's ESC success rates (%), per lock L1..L4, columns X(4) Z(4) rX(4) rY(4) rZ(4).
pub const T41_SUCCESS: [[f64; 20]; 4] = [
    [
        100., 100., 100., 100., 100., 100., 100., 0., 100., 100., 100., 100., 100., 100., 100.,
        33., 100., 100., 100., 100.,
    ],
    [
        67., 67., 100., 0., 33., 100., 33., 67., 100., 100., 100., 67., 100., 100., 100., 100.,
        67., 100., 67., 67.,
    ],
    [
        100., 100., 100., 0., 0., 100., 100., 0., 100., 67., 100., 100., 0., 100., 33., 0., 100.,
        33., 67., 100.,
    ],
    [
        100., 100., 100., 100., 100., 100., 100., 100., 100., 100., 100., 67., 100., 100., 100.,
        100., 100., 100., 100., 100.,
    ],
];
/// Table 4.1's CMA-ES success rates (%), per lock, columns rX(4) rZ(4).
pub const T41_CMA_SUCCESS: [[f64; 8]; 4] = [
    [0., 100., 67., 0., 0., 33., 0., 0.],
    [0., 0., 33., 0., 0., 0., 33., 0.],
    [33., 100., 100., 67., 100., 67., 67., 67.],
    [67., 100., 100., 33., 67., 0., 100., 0.],
];
/// Table 4.2's overall success per lock (%), ESC.
pub const T42_SUCCESS: [f64; 4] = [77.0, 63.0, 44.0, 100.0];
/// Table 4.4's success (%): locks L1..L4.
pub const T44_LOCKS: [f64; 4] = [80.0, 80.0, 50.0, 90.0];
/// Table 4.4's success (%): assemblies 00340, 00320, 00346, 00015, 00296 chamfered, and
/// not chamfered (Ours-NC).
pub const T44_CHAMFERED: [f64; 5] = [100.0, 100.0, 100.0, 100.0, 90.0];
/// Table 4.4, Ours-NC.
pub const T44_SHARP: [f64; 5] = [30.0, 80.0, 40.0, 60.0, 40.0];

/// Our stand-in for each AutoMate assembly of Table 4.4, in its column order (the
/// simulator's five profiles; the dissertation's objects are not reproduced).
pub const ASSEMBLIES: [PegShape; 5] = [
    PegShape::Round,
    PegShape::Square,
    PegShape::KeyedRectangle,
    PegShape::D,
    PegShape::Triangle,
];
/// The AutoMate ids of [`ASSEMBLIES`].
pub const AUTOMATE_IDS: [&str; 5] = ["00340", "00320", "00346", "00015", "00296"];

/// Table 4.3's vision error (mean, std) per object: pitch, roll, yaw (deg), X, Y, Z (mm);
/// locks L1..L4 then the five assemblies.
pub const T43_ERROR: [[(f64, f64); 6]; 9] = [
    [
        (0.504, 0.415),
        (2.490, 0.681),
        (2.298, 0.577),
        (2.0, 1.0),
        (2.0, 1.0),
        (2.0, 1.0),
    ],
    [
        (0.522, 0.463),
        (1.337, 0.500),
        (1.441, 0.850),
        (1.0, 1.0),
        (3.0, 1.0),
        (3.0, 2.0),
    ],
    [
        (2.174, 0.710),
        (0.879, 0.325),
        (0.696, 0.555),
        (1.0, 1.0),
        (3.0, 1.0),
        (5.0, 2.0),
    ],
    [
        (0.636, 0.521),
        (0.511, 0.319),
        (0.922, 0.631),
        (1.0, 1.0),
        (3.0, 1.0),
        (3.0, 2.0),
    ],
    [
        (0.882, 0.545),
        (96.289, 0.470),
        (0.849, 0.660),
        (2.0, 1.0),
        (2.0, 1.0),
        (4.0, 2.0),
    ],
    [
        (4.677, 2.174),
        (2.640, 0.646),
        (3.319, 2.169),
        (2.0, 2.0),
        (2.0, 1.0),
        (7.0, 2.0),
    ],
    [
        (4.677, 2.174),
        (2.640, 0.646),
        (3.319, 2.169),
        (2.0, 2.0),
        (2.0, 1.0),
        (7.0, 2.0),
    ],
    [
        (3.064, 1.971),
        (62.755, 35.238),
        (1.984, 1.293),
        (2.0, 1.0),
        (3.0, 2.0),
        (1.0, 1.0),
    ],
    [
        (1.768, 0.913),
        (89.953, 0.922),
        (2.547, 0.913),
        (1.0, 1.0),
        (2.0, 1.0),
        (4.0, 2.0),
    ],
];

/// L1..L4 in the dissertation's order.
pub const LOCKS: [LockKind; 4] = LockKind::ALL;

/// The start offset of a Table 4.1 cell: 0.5 mm above the face, one coordinate perturbed.
fn one_axis(axis: &str, v: f64) -> [f64; 6] {
    let mut s = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
    let i = match axis {
        "x" => 0,
        "z" => 2,
        "rx" => 3,
        "ry" => 4,
        _ => 5,
    };
    s[i] = v;
    s
}

/// A vision-initialized start (Table 4.4) drawn from Table 4.3's error of `object`:
/// each magnitude `|N(mean, std)|` with a random sign. The vision error along the
/// insertion axis (Y in the dissertation's table) becomes extra standoff above the face.
/// Roll errors above 45 degrees are those of objects symmetric about roll (the
/// dissertation's note); they are symmetry, not error, and are drawn as `N(0, std)` capped
/// at 2 degrees instead.
pub fn vision_start(object: usize, rng: &mut ChaCha8Rng) -> [f64; 6] {
    let e = T43_ERROR[object];
    let mut draw = |(m, s): (f64, f64)| {
        let v: f64 = Normal::new(m, s.max(1e-9)).map_or(m, |n| n.sample(&mut *rng));
        let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        sign * v.abs()
    };
    let pitch = draw(e[0]);
    let roll = if e[1].0 > 45.0 {
        draw((0.0, e[1].1)).clamp(-2.0, 2.0)
    } else {
        draw(e[1])
    };
    let yaw = draw(e[2]);
    let x = draw(e[3]);
    let y = draw(e[4]).abs();
    let z = draw(e[5]);
    // Pitch about the lateral X axis, roll about the insertion axis Y, yaw about Z.
    [x, 0.5 + y, z, pitch, roll, yaw]
}

/// Every trial of a run: `per_cell` trials per Table 4.1 cell (default 3), `per_lock`
/// random starts per lock for Table 4.2 (default 30), `per_object` for Table 4.4 (default
/// 10), `cma_42` CMA-ES starts per lock in Table 4.2 (default 5). `backoff` adds the
/// esc+backoff row on the same starts as ESC in Tables 4.1 and 4.2.
pub struct Plan {
    /// Trials per Table 4.1 cell.
    pub per_cell: usize,
    /// Random starts per lock (Table 4.2).
    pub per_lock: usize,
    /// Trials per object (Table 4.4).
    pub per_object: usize,
    /// CMA-ES starts per lock in Table 4.2.
    pub cma_42: usize,
    /// Whether to run the esc+backoff row.
    pub backoff: bool,
    /// Only these tables.
    pub tables: Vec<&'static str>,
    /// Only these locks/fixtures of Tables 4.1/4.2 (all when empty).
    pub locks: Vec<LockKind>,
    /// `--quick`: two Table 4.1 cells (x +1.9 mm, rz +5 deg; CMA-ES rx +2 deg) and three
    /// Table 4.4 objects (the first lock, the round peg chamfered and not).
    pub quick: bool,
}

fn quick_cell(axis: &str, v: f64, cma: bool) -> bool {
    if cma {
        axis == "rx" && v == 2.0
    } else {
        (axis == "x" && v == 1.9) || (axis == "rz" && v == 5.0)
    }
}

/// The trials of `plan`, seeded from `seed`.
pub fn trials(plan: &Plan, seed: u64) -> Vec<TrialSpec> {
    let mut out = Vec::new();
    let mut next_seed = seed;
    let mut push = |out: &mut Vec<TrialSpec>, mut t: TrialSpec| {
        t.seed = next_seed;
        next_seed = next_seed.wrapping_add(1);
        out.push(t);
    };
    let locks: Vec<LockKind> = if plan.locks.is_empty() {
        LOCKS.to_vec()
    } else {
        plan.locks.clone()
    };
    let mut controllers = vec![ControllerKind::Esc];
    if plan.backoff {
        controllers.push(ControllerKind::EscBackoff);
    }
    if plan.tables.contains(&"4.1") {
        for &lock in &locks {
            for axis in T41_AXES {
                let values = if axis.starts_with('r') {
                    T41_DEG
                } else {
                    T41_MM
                };
                for v in values {
                    if plan.quick && !quick_cell(axis, v, false) {
                        continue;
                    }
                    for _ in 0..plan.per_cell {
                        for &c in &controllers {
                            let spec = TrialSpec {
                                table: "4.1",
                                controller: c,
                                fixture: Fixture::Lock(lock),
                                axis: Some(axis),
                                offset: Some(v),
                                start: one_axis(axis, v),
                                seed: 0,
                            };
                            push(&mut out, spec);
                        }
                    }
                }
            }
            for axis in ["rx", "rz"] {
                for v in T41_CMA_DEG {
                    if plan.quick && !quick_cell(axis, v, true) {
                        continue;
                    }
                    for _ in 0..plan.per_cell {
                        let spec = TrialSpec {
                            table: "4.1",
                            controller: ControllerKind::CmaEs,
                            fixture: Fixture::Lock(lock),
                            axis: Some(axis),
                            offset: Some(v),
                            start: one_axis(axis, v),
                            seed: 0,
                        };
                        push(&mut out, spec);
                    }
                }
            }
        }
    }
    if plan.tables.contains(&"4.2") {
        for (li, &lock) in locks.iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (0x42_0000 + li as u64));
            for k in 0..plan.per_lock.max(plan.cma_42) {
                let mut u = |r: f64| rng.random_range(-r..=r);
                let start = [u(2.5), 0.5, u(2.5), u(10.0), u(10.0), u(10.0)];
                let mut kinds = Vec::new();
                if k < plan.per_lock {
                    kinds.extend(controllers.iter().copied());
                }
                if k < plan.cma_42 {
                    kinds.push(ControllerKind::CmaEs);
                }
                for c in kinds {
                    let spec = TrialSpec {
                        table: "4.2",
                        controller: c,
                        fixture: Fixture::Lock(lock),
                        axis: None,
                        offset: None,
                        start,
                        seed: 0,
                    };
                    push(&mut out, spec);
                }
            }
        }
    }
    if plan.tables.contains(&"4.4") {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x44_0000);
        let mut objects: Vec<(usize, Fixture)> = LOCKS
            .iter()
            .enumerate()
            .map(|(i, &l)| (i, Fixture::Lock(l)))
            .collect();
        for (i, &shape) in ASSEMBLIES.iter().enumerate() {
            for chamfered in [true, false] {
                objects.push((4 + i, Fixture::Assembly { shape, chamfered }));
            }
        }
        if plan.quick {
            let first = plan.locks.first().copied().unwrap_or(LockKind::PinTumbler);
            objects.retain(|(_, f)| {
                *f == Fixture::Lock(first)
                    || matches!(
                        f,
                        Fixture::Assembly {
                            shape: PegShape::Round,
                            ..
                        }
                    )
            });
        }
        for (object, fixture) in objects {
            for _ in 0..plan.per_object {
                let start = vision_start(object, &mut rng);
                let spec = TrialSpec {
                    table: "4.4",
                    controller: ControllerKind::Esc,
                    fixture,
                    axis: None,
                    offset: None,
                    start,
                    seed: 0,
                };
                push(&mut out, spec);
            }
        }
    }
    out
}

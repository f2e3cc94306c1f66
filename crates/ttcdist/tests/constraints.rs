//! Window least squares of the tau- and Phi-constraints (2.7, 2.8) against analytic
//! motion, the excitation gate and the well-posedness boundary of 2.9.3.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ttcdist::Error;
use ttcdist::constraints::{AxisSolution, WindowParams, WindowSolver, tau_effect_into};

const H: f64 = 0.01;
const N: usize = 201;

/// Camera motion along one axis: position polynomial `v t + a t^2/2 + j t^3/6 + s t^4/24`.
#[derive(Clone, Copy)]
struct Poly {
    v: f64,
    a: f64,
    j: f64,
    s: f64,
}

impl Poly {
    fn pos(&self, t: f64) -> f64 {
        self.v * t + self.a * t * t / 2.0 + self.j * t.powi(3) / 6.0 + self.s * t.powi(4) / 24.0
    }
    fn vel(&self, t: f64) -> f64 {
        self.v + self.a * t + self.j * t * t / 2.0 + self.s * t.powi(3) / 6.0
    }
    fn acc(&self, t: f64) -> f64 {
        self.a + self.j * t + self.s * t * t / 2.0
    }
}

/// Phi columns and accelerations per axis, frequency-of-contact rows.
type Window = ([Vec<f64>; 3], [Vec<f64>; 3], Vec<[f64; 3]>);

/// Point `X = P - c(t)`, camera motion `c` per axis; returns (phi columns, accel per
/// axis, F rows). Gravity `g` (fixed frame): `a^m = c'' - g`.
fn simulate(p: [f64; 3], motion: [Poly; 3], g: [f64; 3]) -> Window {
    let z0 = p[2];
    let mut phi = [vec![0.0; N], vec![0.0; N], vec![0.0; N]];
    let mut acc = [vec![0.0; N], vec![0.0; N], vec![0.0; N]];
    let mut f = vec![[0.0; 3]; N];
    for k in 0..N {
        let t = k as f64 * H;
        let x: Vec<f64> = (0..3).map(|i| p[i] - motion[i].pos(t)).collect();
        phi[0][k] = (x[0] - p[0]) / z0;
        phi[1][k] = (x[1] - p[1]) / z0;
        phi[2][k] = x[2] / z0 - 1.0;
        for i in 0..3 {
            acc[i][k] = motion[i].acc(t) - g[i];
            f[k][i] = -motion[i].vel(t) / x[2];
        }
    }
    (phi, acc, f)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

const P: [f64; 3] = [0.3, -0.2, 3.0];
const G: [f64; 3] = [1.5, 9.0, -3.2];

fn excited() -> Poly {
    Poly {
        v: 0.2,
        a: -6.0,
        j: 6.0,
        s: 0.0,
    }
}
fn still() -> Poly {
    Poly {
        v: 0.0,
        a: 0.0,
        j: 0.0,
        s: 0.0,
    }
}

/// The window's `Z0` and gravity along `axis` are the simulated `P[2]` and `G[axis]` to
/// 1e-6 relative.
fn assert_depth_and_gravity(sol: &AxisSolution, axis: usize) {
    assert!(
        rel(sol.z0, P[2]) < 1e-6,
        "axis {axis}: z0 {} vs {}",
        sol.z0,
        P[2]
    );
    assert!(
        rel(sol.g, G[axis]) < 1e-6,
        "axis {axis}: g {} vs {}",
        sol.g,
        G[axis]
    );
}

#[test]
fn phi_constraint_recovers_depth_velocity_gravity_on_each_axis() {
    for axis in 0..3 {
        let mut motion = [still(); 3];
        motion[axis] = excited();
        let (phi, acc, _) = simulate(P, motion, G);
        let mut s = WindowSolver::new(N);
        let sol = s
            .solve_phi(axis, &phi[axis], &acc[axis], H, &WindowParams::default())
            .unwrap();
        assert_depth_and_gravity(&sol, axis);
        assert!(
            rel(sol.dz0, -excited().v) < 1e-6,
            "axis {axis}: dz0 {}",
            sol.dz0
        );
        assert!(sol.excitation_power >= 2.0);
    }
}

#[test]
fn phi_constraint_on_sinusoidal_motion() {
    // Non-polynomial motion: the double integral is O(h^4); 1e-5 relative.
    let (w, amp) = (2.0 * std::f64::consts::PI * 0.7, 0.4);
    let z0 = 2.5;
    let mut phi = vec![0.0; N];
    let mut acc = vec![0.0; N];
    for k in 0..N {
        let t = k as f64 * H;
        let c = amp * (w * t + 0.3).sin() - amp * 0.3f64.sin();
        phi[k] = (z0 - c) / z0 - 1.0;
        acc[k] = -amp * w * w * (w * t + 0.3).sin() - 9.81;
    }
    let sol = WindowSolver::new(N)
        .solve_phi(2, &phi, &acc, H, &WindowParams::default())
        .unwrap();
    assert!(rel(sol.z0, z0) < 1e-5, "{}", sol.z0);
    assert!(rel(sol.g, 9.81) < 1e-5, "{}", sol.g);
}

#[test]
fn tau_constraint_recovers_depth_and_gravity_on_each_axis() {
    for axis in 0..3 {
        let mut motion = [still(); 3];
        motion[axis] = excited();
        let (_, acc, f) = simulate(P, motion, G);
        let mut e = vec![0.0; N];
        let mut scratch = vec![0.0; 2 * N];
        tau_effect_into(&f, H, axis, &mut scratch, &mut e);
        let mut s = WindowSolver::new(N);
        let sol = s
            .solve_tau(
                axis,
                &e,
                f[0][axis],
                &acc[axis],
                H,
                &WindowParams::default(),
            )
            .unwrap();
        // Phi is integrated from F (a rational function): O(h^4) quadrature error.
        assert_depth_and_gravity(&sol, axis);
    }
}

#[test]
fn constant_acceleration_is_not_excited() {
    for axis in 0..3 {
        let mut motion = [still(); 3];
        motion[axis] = Poly {
            v: 0.5,
            a: 3.0,
            j: 0.0,
            s: 0.0,
        };
        let (phi, acc, f) = simulate(P, motion, G);
        let mut s = WindowSolver::new(N);
        let r = s.solve_phi(axis, &phi[axis], &acc[axis], H, &WindowParams::default());
        match r {
            Err(Error::NotExcited {
                axis: a,
                power,
                threshold,
            }) => {
                assert_eq!(a, axis);
                assert!(power < 1e-9 && threshold == 2.0);
            }
            other => panic!("expected NotExcited, got {other:?}"),
        }
        let mut e = vec![0.0; N];
        let mut scratch = vec![0.0; 2 * N];
        tau_effect_into(&f, H, axis, &mut scratch, &mut e);
        assert!(matches!(
            s.solve_tau(
                axis,
                &e,
                f[0][axis],
                &acc[axis],
                H,
                &WindowParams::default()
            ),
            Err(Error::NotExcited { .. })
        ));
    }
}

/// 2.9.3: with gravity unknown the problem is well posed iff jerk is non-zero somewhere.
/// Gate disabled, so only the well-posedness check decides.
#[test]
fn well_posed_iff_jerk_nonzero() {
    let no_gate = WindowParams {
        excitation_threshold_mps2: 0.0,
        ..WindowParams::default()
    };
    for axis in 0..3 {
        // Zero jerk, non-zero acceleration: ill posed.
        let mut motion = [still(); 3];
        motion[axis] = Poly {
            v: 0.5,
            a: 3.0,
            j: 0.0,
            s: 0.0,
        };
        let (phi, acc, _) = simulate(P, motion, G);
        let r = WindowSolver::new(N).solve_phi(axis, &phi[axis], &acc[axis], H, &no_gate);
        assert!(
            matches!(r, Err(Error::IllPosed { .. })),
            "axis {axis}: {r:?}"
        );
        // Small but non-zero jerk (acceleration RMS 0.14 m/s^2, far below the gate):
        // well posed, exact answer.
        motion[axis] = Poly {
            v: 0.5,
            a: 3.0,
            j: 0.25,
            s: 0.0,
        };
        let (phi, acc, _) = simulate(P, motion, G);
        let sol = WindowSolver::new(N)
            .solve_phi(axis, &phi[axis], &acc[axis], H, &no_gate)
            .unwrap();
        assert!(sol.excitation_power < 0.2);
        assert!(rel(sol.z0, P[2]) < 1e-6, "axis {axis}: {}", sol.z0);
        assert!(rel(sol.g, G[axis]) < 1e-6, "axis {axis}: {}", sol.g);
    }
}

/// Theorem 2.3.1/2.3.2 with gravity known: acceleration alone (no jerk) suffices. Our
/// solver always estimates gravity, so this checks the complementary statement: with
/// zero acceleration as well the problem stays ill posed.
#[test]
fn no_motion_is_ill_posed() {
    let no_gate = WindowParams {
        excitation_threshold_mps2: 0.0,
        ..WindowParams::default()
    };
    let motion = [Poly {
        v: 0.3,
        a: 0.0,
        j: 0.0,
        s: 0.0,
    }; 3];
    let (phi, acc, _) = simulate(P, motion, G);
    let r = WindowSolver::new(N).solve_phi(2, &phi[2], &acc[2], H, &no_gate);
    assert!(matches!(r, Err(Error::IllPosed { .. })), "{r:?}");
}

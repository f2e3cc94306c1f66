//! Dropping implied contacts: of points with one normal on one fixture plane, those inside
//! the hull of the others with a gap at least the interpolated one add no constraint.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_sim::worlds::insertion::Contact;
use embodied_sim::worlds::insertion::contact::{Reduction, reduce_coplanar};
use nalgebra::Vector3;

/// A 3 x 3 grid of points on the object's face `y = y0` under the fixture plane `y = 0`
/// (normal `+y`), the face tilted so that the gap is `g0 + slope * x`.
fn grid(g0: f64, slope: f64) -> Vec<Contact> {
    let mut out = Vec::new();
    for i in -1..=1 {
        for k in -1..=1 {
            let (x, z) = (2.0 * f64::from(i), 3.0 * f64::from(k));
            let gap = g0 + slope * x;
            out.push(Contact {
                point_mm: Vector3::new(x, -gap, z),
                normal: Vector3::y(),
                gap_mm: gap,
            });
        }
    }
    out
}

fn reduced(contacts: &[Contact]) -> Vec<Contact> {
    let mut out = Vec::new();
    reduce_coplanar(contacts, &mut out, &mut Reduction::default());
    out
}

#[test]
fn a_flat_grid_keeps_its_corners() {
    for slope in [0.0, 0.01] {
        let out = reduced(&grid(0.05, slope));
        assert_eq!(out.len(), 4, "slope {slope}: kept {out:?}");
        for c in &out {
            assert!(
                c.point_mm.x.abs() == 2.0 && c.point_mm.z.abs() == 3.0,
                "{c:?}"
            );
        }
    }
}

#[test]
fn a_closer_interior_point_is_kept() {
    // The centre 10 µm closer to the fixture than the face through the corners.
    let mut contacts = grid(0.05, 0.0);
    contacts[4].gap_mm -= 0.01;
    contacts[4].point_mm.y += 0.01;
    let out = reduced(&contacts);
    assert!(
        out.iter()
            .any(|c| c.point_mm.x == 0.0 && c.point_mm.z == 0.0),
        "{out:?}"
    );
    assert_eq!(out.len(), 5, "corners + centre, kept {out:?}");
}

#[test]
fn points_on_other_planes_or_normals_are_not_merged() {
    let mut contacts = grid(0.05, 0.0);
    // The same grid 1 mm further down (another wall step) and one with another normal.
    let lower: Vec<Contact> = grid(0.05, 0.0)
        .into_iter()
        .map(|c| Contact {
            point_mm: c.point_mm - Vector3::new(0.0, 1.0, 0.0),
            ..c
        })
        .collect();
    contacts.extend(lower);
    contacts.push(Contact {
        point_mm: Vector3::new(0.0, 0.0, 0.0),
        normal: Vector3::x(),
        gap_mm: 0.1,
    });
    let out = reduced(&contacts);
    assert_eq!(out.len(), 4 + 4 + 1, "kept {out:?}");
}

/// Regression: a normal from f32 geometry is unit only to about 1e-7, and a contact was
/// once left out of its own group (a cube on an incline lost all four contacts).
#[test]
fn a_rectangle_with_a_not_quite_unit_normal_keeps_all_four() {
    let normal = Vector3::<f64>::new(0.454_326_093_196_868_9, -0.890_835_404_396_057_1, 0.0);
    let contacts: Vec<Contact> = [
        [4.454, 2.272, 5.0],
        [-4.454, -2.272, 5.0],
        [-4.454, -2.272, -5.0],
        [4.454, 2.272, -5.0],
    ]
    .iter()
    .map(|p| Contact {
        point_mm: Vector3::new(p[0], p[1], p[2]),
        normal,
        gap_mm: 0.0,
    })
    .collect();
    assert_eq!(reduced(&contacts).len(), 4);
}

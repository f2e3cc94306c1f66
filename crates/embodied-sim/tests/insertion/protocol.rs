//! The line protocol over in-memory streams: one report per command, the arm's rate
//! limit in the measured pose, success at full depth, bad lines named by number.

use embodied_sim::worlds::insertion::protocol::{NoTactile, ProtocolError, serve};
use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{Fixture, InsertionWorld, LockKind, WorldParams};

fn world() -> InsertionWorld {
    let setup = Fixture::Lock(LockKind::DiscDetainer).build().unwrap();
    let start = pose_from_mm_deg(&[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
    InsertionWorld::from_setup(setup, WorldParams::default(), start).unwrap()
}

#[test]
fn served_push_reports_every_tick_and_ends_inserted() {
    let mut w = world();
    let depth = w.depth_mm();
    let line = format!("{{\"pose_mm_deg\": [0, {}, 0, 0, 0, 0]}}\n", -(depth + 1.0));
    let input = line.repeat(25);
    let mut out = Vec::new();
    let ticks = serve(&mut w, &mut NoTactile, input.as_bytes(), &mut out).unwrap();
    assert_eq!(ticks, 25);
    let reports: Vec<serde_json::Value> = String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(reports.len(), 25);
    // 20 mm/s for 1/13 s from y = 1 mm.
    let y0 = reports[0]["pose_mm_deg"][1].as_f64().unwrap();
    assert!((y0 - (1.0 - 20.0 / 13.0)).abs() < 1e-9, "{y0}");
    assert_eq!(reports[0]["inserted"], false);
    assert_eq!(reports[24]["inserted"], true, "{}", reports[24]);
    assert!(
        reports
            .iter()
            .all(|r| r["flagged"] == false && r["tactile"].is_null())
    );
}

#[test]
fn a_bad_line_is_an_error_naming_it() {
    let mut w = world();
    let input = "{\"pose_mm_deg\": [0, 1, 0, 0, 0, 0]}\n\n[1, 2]\n";
    let mut out = Vec::new();
    let err = serve(&mut w, &mut NoTactile, input.as_bytes(), &mut out).unwrap_err();
    assert!(
        matches!(err, ProtocolError::BadLine { line: 3, .. }),
        "{err:?}"
    );
    assert!(
        err.to_string()
            .starts_with("line 3: expected one JSON object"),
        "{err}"
    );
    let short = "{\"pose_mm_deg\": [0, 1, 0]}\n";
    let err = serve(&mut w, &mut NoTactile, short.as_bytes(), &mut Vec::new()).unwrap_err();
    assert!(
        matches!(err, ProtocolError::BadLine { line: 1, .. }),
        "{err:?}"
    );
}

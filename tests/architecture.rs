//! The architecture invariants of DESIGN.md, checked against `cargo metadata`.
//!
//! Every workspace crate has a row in [`RULES`]: which workspace crates it may depend on
//! (normal and build dependencies; dev-dependencies are free, so chapter crates may test
//! against `embodied-sim`), and which outside crates it must not pull in. A new crate
//! without a row fails the test on purpose: decide its place in the layering and add it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use cargo_metadata::{DependencyKind, MetadataCommand};

/// `(crate, workspace crates it may depend on, outside crates it must not depend on)`.
const RULES: &[(&str, &[&str], &[&str])] = &[
    // The core knows nothing of time sources, devices, files or chapters.
    ("embodied-core", &[], &["mcap"]),
    // The tracker is pure image math.
    ("lk-tracker", &["embodied-core"], &["mcap"]),
    ("hal", &["embodied-core"], &[]),
    ("embodied-sim", &["hal", "embodied-core"], &[]),
    // Chapter crates: algorithms over hal traits, never the simulator outside their tests.
    ("ttcdist", &["lk-tracker", "hal", "embodied-core"], &[]),
    ("evr-core", &["hal", "embodied-core"], &[]),
    ("evr-jump", &["evr-core", "hal", "embodied-core"], &[]),
    ("es-insert", &["lk-tracker", "hal", "embodied-core"], &[]),
    (
        "amc-stabilize",
        &["lk-tracker", "hal", "embodied-core"],
        &[],
    ),
    // The root package wires everything together; nothing depends on it.
    (
        "embodied",
        &[
            "embodied-core",
            "lk-tracker",
            "hal",
            "embodied-sim",
            "ttcdist",
            "evr-core",
            "evr-jump",
            "es-insert",
            "amc-stabilize",
        ],
        &[],
    ),
];

/// A dependency edge of the workspace: `(from, to, to_is_workspace_member)`.
type Edge = (String, String, bool);

/// Checks edges against [`RULES`]; returns one message per violation.
fn violations(members: &[String], edges: &[Edge]) -> Vec<String> {
    let mut out = Vec::new();
    for member in members {
        if !RULES.iter().any(|(name, _, _)| name == member) {
            out.push(format!(
                "workspace crate `{member}` has no row in RULES: decide what it may depend on"
            ));
        }
    }
    for (from, to, to_is_member) in edges {
        let Some((_, allowed, forbidden)) = RULES.iter().find(|(name, _, _)| name == from) else {
            continue; // reported above
        };
        if *to_is_member && !allowed.contains(&to.as_str()) {
            out.push(format!(
                "`{from}` depends on workspace crate `{to}`, which DESIGN.md's layering forbids"
            ));
        }
        if forbidden.contains(&to.as_str()) {
            out.push(format!(
                "`{from}` depends on `{to}`, which DESIGN.md forbids for it"
            ));
        }
    }
    out
}

#[test]
fn workspace_dependency_edges_follow_design_md() {
    let metadata = MetadataCommand::new()
        .manifest_path(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .no_deps()
        .exec()
        .expect("cargo metadata runs");
    let members: Vec<String> = metadata
        .workspace_packages()
        .iter()
        .map(|p| p.name.to_string())
        .collect();
    let mut edges = Vec::new();
    for package in metadata.workspace_packages() {
        for dep in &package.dependencies {
            if dep.kind == DependencyKind::Development {
                continue;
            }
            let to_is_member = members.iter().any(|m| m == &dep.name);
            edges.push((package.name.to_string(), dep.name.clone(), to_is_member));
        }
    }
    assert!(
        edges.iter().any(|(from, _, _)| from == "embodied-core"),
        "metadata lists no dependencies of embodied-core: the check would be vacuous"
    );
    let problems = violations(&members, &edges);
    assert!(
        problems.is_empty(),
        "architecture violations:\n{}",
        problems.join("\n")
    );
}

#[test]
fn checker_flags_forbidden_edges() {
    let members: Vec<String> = [
        "embodied-core",
        "lk-tracker",
        "hal",
        "ttcdist",
        "embodied-sim",
    ]
    .map(String::from)
    .to_vec();
    let edge = |a: &str, b: &str, m: bool| (a.to_string(), b.to_string(), m);
    // Allowed edges pass.
    assert!(
        violations(
            &members,
            &[
                edge("lk-tracker", "embodied-core", true),
                edge("hal", "mcap", false)
            ]
        )
        .is_empty()
    );
    // Upward, sideways and forbidden-external edges are caught.
    assert_eq!(
        violations(&members, &[edge("embodied-core", "hal", true)]).len(),
        1
    );
    assert_eq!(
        violations(&members, &[edge("lk-tracker", "hal", true)]).len(),
        1
    );
    assert_eq!(
        violations(&members, &[edge("lk-tracker", "mcap", false)]).len(),
        1
    );
    assert_eq!(
        violations(&members, &[edge("ttcdist", "embodied-sim", true)]).len(),
        1
    );
    // An unknown crate is caught.
    let with_new = [members.clone(), vec!["new-crate".to_string()]].concat();
    assert_eq!(violations(&with_new, &[]).len(), 1);
}

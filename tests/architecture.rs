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

/// The dev profile's rule (`Cargo.toml`, `docs/ARCHITECTURE.md`): `[profile.dev.package."*"]`
/// optimizes every dependency and outranks `build-override`, so each proc macro must be
/// named with `opt-level = 0`, or a clean CI spends minutes optimizing code that only runs
/// inside the compiler. Fails on a proc macro (of the resolved graph) without its line.
#[test]
fn proc_macros_are_unoptimized_in_the_dev_profile() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let metadata = MetadataCommand::new()
        .manifest_path(format!("{dir}/Cargo.toml"))
        .exec()
        .expect("cargo metadata runs");
    let manifest = std::fs::read_to_string(format!("{dir}/Cargo.toml")).expect("Cargo.toml");
    let resolve = metadata
        .resolve
        .as_ref()
        .expect("metadata has the resolved graph");
    let mut proc_macros = Vec::new();
    for node in &resolve.nodes {
        let Some(package) = metadata.packages.iter().find(|p| p.id == node.id) else {
            continue;
        };
        let is_member = metadata.workspace_members.contains(&package.id);
        if !is_member && package.targets.iter().any(|t| t.is_proc_macro()) {
            proc_macros.push(package.name.to_string());
        }
    }
    proc_macros.sort();
    proc_macros.dedup();
    assert!(
        proc_macros.iter().any(|n| n == "serde_derive"),
        "no serde_derive among the proc macros {proc_macros:?}: the check would be vacuous"
    );
    let missing: Vec<&String> = proc_macros
        .iter()
        .filter(|name| {
            !manifest
                .lines()
                .any(|l| l.trim() == format!("{name}.opt-level = 0"))
        })
        .collect();
    assert!(
        missing.is_empty(),
        "proc macros built optimized in the dev profile (add `NAME.opt-level = 0` under \
         `[profile.dev.package]` in Cargo.toml, with their parsers if new): {missing:?}"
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

//! The main command compiles each crate once: `cargo run -p launcher` resolves the same
//! packages with the same features as the launcher's nested build of the pipeline's binaries
//! (`pipeline_process::build`), so the nested build finds everything it needs up to date. A service that
//! gains a dependency (or a feature) the launcher's tree lacks fails here, not on a fresh
//! clone's second compile. The bridge between hosts is no part of it, and zenoh is not in
//! the launcher's tree: the main command's time does not pay for it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::collections::BTreeSet;
use std::process::Command;

fn cargo() -> Command {
    let mut c = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Every package and its enabled features, in the build of these packages' normal and build
/// dependencies.
fn resolved(packages: &[String]) -> BTreeSet<String> {
    let mut c = cargo();
    c.args([
        "tree",
        "--locked",
        "-e",
        "normal,build,features",
        "--prefix",
        "none",
    ])
    .args(["-f", "{p}|{f}"]);
    for p in packages {
        c.args(["-p", p]);
    }
    String::from_utf8(test_support::cli::output_ok(&mut c).stdout)
        .unwrap()
        .lines()
        // Feature lines name who asked for a feature; the package lines carry the result.
        .filter(|l| !l.contains(" feature \"") && !l.trim().is_empty())
        .map(|l| l.replace(" (*)", ""))
        .collect()
}

#[test]
fn the_launchers_build_resolves_what_the_services_binaries_need() {
    let meta = test_support::cli::json_ok(cargo().args([
        "metadata",
        "--locked",
        "--no-deps",
        "--format-version",
        "1",
    ]));
    let services: Vec<String> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["manifest_path"].as_str().unwrap().contains("/services/"))
        .map(|p| p["name"].as_str().unwrap().to_string())
        // The bridge is built only for a host's share of a pipeline spread over several
        // (`tgrasp run --host`), never by the main command: zenoh stays out of its build.
        .filter(|name| name != "bridge")
        .collect();
    assert!(services.len() >= 6, "{services:?}");
    let launcher = resolved(&["launcher".to_string()]);
    let nested = resolved(&services);
    // The services themselves are the nested build's to compile (a binary-only package such
    // as stability_service is in no one's dependencies); everything under them is not.
    let own = |line: &&String| services.iter().any(|s| line.starts_with(&format!("{s} v")));
    let missing: Vec<_> = nested.difference(&launcher).filter(|l| !own(l)).collect();
    assert!(
        missing.is_empty(),
        "the nested build needs packages or features the launcher's build does not have \
         (add the service's library to the launcher's dependencies): {missing:?}"
    );
    assert!(launcher.len() > 100, "{} packages", launcher.len());
    let zenoh: Vec<_> = launcher.iter().filter(|l| l.starts_with("zenoh")).collect();
    assert!(
        zenoh.is_empty(),
        "the main command would compile zenoh: {zenoh:?}"
    );
}

//! Under `cargo run`, brings the pipeline's binaries beside the running executable (the
//! launcher, the bench) up to date, in one build that compiles each crate once: the nested
//! `cargo build` selects the caller's own package and the packages of the pipeline's
//! binaries (found with `cargo metadata`), in the caller's profile and target folder. The
//! launcher depends on the services' libraries (its Cargo.toml), so those packages need
//! nothing the launcher does not, with the same features (the launcher's
//! `tests/one_build.rs` compares the two feature sets), and whatever the outer `cargo run
//! --release -p launcher` compiled is up to date in the nested build, which links only the
//! services' binaries. (The whole workspace, `--workspace --bins`, would unify other
//! features, the bench's, and compile most crates a second time.)

use std::collections::BTreeSet;
use std::process::Command;

/// Why the pipeline's binaries could not be brought up to date.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("running cargo {what}: {error}")]
    CargoNotRun {
        what: &'static str,
        error: std::io::Error,
    },
    #[error("cargo metadata failed: {0}")]
    Metadata(String),
    #[error("finding the running executable: {error}")]
    CurrentExe { error: std::io::Error },
    /// `cargo build` ran and failed: its own output above says why.
    #[error("building the pipeline's processes failed ({status})")]
    BuildFailed { status: std::process::ExitStatus },
}

/// The workspace packages that have these binaries.
fn packages_of(
    cargo: &std::ffi::OsStr,
    binaries: &BTreeSet<String>,
) -> Result<BTreeSet<String>, BuildError> {
    let out = Command::new(cargo)
        .args(["metadata", "--no-deps", "--format-version", "1"])
        .output()
        .map_err(|error| BuildError::CargoNotRun {
            what: "metadata",
            error,
        })?;
    if !out.status.success() {
        return Err(BuildError::Metadata(
            String::from_utf8_lossy(&out.stderr).trim().to_string(),
        ));
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| BuildError::Metadata(e.to_string()))?;
    let mut packages = BTreeSet::new();
    for p in meta["packages"].as_array().into_iter().flatten() {
        let has = p["targets"].as_array().into_iter().flatten().any(|t| {
            t["kind"]
                .as_array()
                .is_some_and(|k| k.iter().any(|k| k == "bin"))
                && t["name"].as_str().is_some_and(|n| binaries.contains(n))
        });
        if has {
            packages.insert(p["name"].as_str().unwrap_or_default().to_string());
        }
    }
    Ok(packages)
}

/// Under `cargo run` (CARGO is set) builds `binaries` (names beside the running executable)
/// with the caller's package (`own_package`), profile and target folder; a no-op when they
/// are up to date. Without cargo, does nothing: the binaries must be there
/// ([`crate::sibling_binary`] says so if not).
pub fn build_pipeline_binaries<'a>(
    own_package: &str,
    binaries: impl IntoIterator<Item = &'a str>,
) -> Result<(), BuildError> {
    let Some(cargo) = std::env::var_os("CARGO") else {
        return Ok(());
    };
    let exe = std::env::current_exe().map_err(|error| BuildError::CurrentExe { error })?;
    let Some(profile_dir) = exe.parent() else {
        return Ok(());
    };
    let (Some(profile), Some(target_dir)) = (
        profile_dir.file_name().and_then(|n| n.to_str()),
        profile_dir.parent(),
    ) else {
        return Ok(());
    };
    let profile = if profile == "debug" { "dev" } else { profile };
    // Paths are binaries outside the workspace: not cargo's to build.
    let names: BTreeSet<String> = binaries
        .into_iter()
        .filter(|b| !b.contains('/'))
        .map(str::to_string)
        .collect();
    let mut packages = packages_of(&cargo, &names)?;
    packages.insert(own_package.to_string());
    let mut args: Vec<String> = vec!["build".into(), "--profile".into(), profile.into()];
    args.push("--target-dir".into());
    args.push(target_dir.display().to_string());
    for p in &packages {
        args.push("-p".into());
        args.push(p.clone());
    }
    args.push("--bins".into());
    eprintln!(
        "{}: bringing the pipeline's processes up to date (cargo {})",
        exe.file_name().unwrap_or_default().to_string_lossy(),
        args.join(" ")
    );
    let status =
        Command::new(&cargo)
            .args(&args)
            .status()
            .map_err(|error| BuildError::CargoNotRun {
                what: "build",
                error,
            })?;
    if !status.success() {
        return Err(BuildError::BuildFailed { status });
    }
    Ok(())
}

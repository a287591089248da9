//! The Python package (`python/`): `pip install ./python` into a virtual environment beside the
//! binaries (`target/python-venv`), then its pytest suite (`python/tests/`): PettingZoo's own
//! `parallel_api_test` and `parallel_seed_test`, `marlas.sim` against `marlas sim`, the
//! environment stepped with the shipped policy's moves against `marlas sim`'s trajectories, the
//! policy file round trip, refusals. Skipped only where there is no `python3`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use crate::support::*;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The virtual environment's python with `python/requirements-test.txt` (which `.ci/run`
/// installs first), made on first use.
fn python() -> Option<PathBuf> {
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!("SKIPPED: no python3 on PATH, so the Python package cannot be built and tested");
        return None;
    }
    let target = bin_dir().parent().expect("target/<profile> has a parent").to_path_buf();
    let venv = target.join("python-venv");
    let py = venv.join("bin/python");
    let has = Command::new(&py).args(["-c", "import maturin, pettingzoo, numpy, pytest"]).output();
    if !has.is_ok_and(|o| o.status.success()) {
        run_ok(Command::new("python3").args(["-m", "venv"]).arg(&venv), Duration::from_secs(120));
        run_ok(
            Command::new(&py)
                .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "-r"])
                .arg(repo().join("python/requirements-test.txt")),
            Duration::from_secs(600),
        );
    }
    Some(py)
}

/// PATH with the virtual environment's bin folder first (the build backend runs `maturin`).
fn with_venv(py: &Path) -> std::ffi::OsString {
    let bin = py.parent().expect("bin/python has a folder").to_path_buf();
    let rest = std::env::var_os("PATH").unwrap_or_default();
    std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(&rest))).expect("PATH joins")
}

#[test]
fn the_python_package_passes_its_tests() {
    let Some(py) = python() else { return };
    let target = bin_dir().parent().expect("target/<profile> has a parent").to_path_buf();
    // The extension builds in its own target folder, kept between runs (`.ci/run` builds it
    // before the tests, so here cargo finds it up to date).
    run_ok(
        Command::new(&py)
            .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-build-isolation"])
            .arg(repo().join("python"))
            .env("CARGO_TARGET_DIR", target.join("python-build"))
            .env("PATH", with_venv(&py)),
        Duration::from_secs(1800),
    );
    let out = run_ok(
        Command::new(&py)
            .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
            .arg(repo().join("python/tests"))
            .env("MARLAS_BIN", bin_dir().join("marlas")),
        Duration::from_secs(900),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    eprintln!("pytest: {last}");
    assert!(last.contains(" passed") && !last.contains("failed") && !last.contains("skipped"), "{text}");
}

//! Every field file in `../shared/data` (GeoTIFFs with nodata, CSV, NumPy, PNG) trains for an
//! epoch and evaluates, read in place and driven through the real command-line arguments: start
//! cells, rollouts and every controller respect the walls of the rasters that have them.

use std::path::{Path, PathBuf};

use clap::Parser;
use marlas_shared::field;

use crate::evaluate::{self, EvalArgs};
use crate::train::{self, TrainArgs};

#[derive(Parser)]
struct Train {
    #[command(flatten)]
    args: TrainArgs,
}

#[derive(Parser)]
struct Evaluate {
    #[command(flatten)]
    args: EvalArgs,
}

/// Every field file of the shared data folder (all but its README), in name order.
fn data_files() -> Vec<PathBuf> {
    let dir = field::shared_data("");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x != "md"))
        .collect();
    files.sort();
    files
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-rasters-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn text(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn the_data_folder_has_every_kind_of_field_file() {
    let names: Vec<String> =
        data_files().iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    for kind in ["lux_elev_wgs84.tif", "meuse_rd.tif", ".csv", ".npy", ".png"] {
        assert!(names.iter().any(|n| n.ends_with(kind)), "no {kind} in {names:?}");
    }
}

#[test]
fn one_training_epoch_on_every_data_file() {
    let data = text(&field::shared_data(""));
    for f in data_files() {
        let out = tmp(&format!("train-{}", f.file_stem().unwrap().to_string_lossy()));
        let (field, out_text) = (text(&f), text(&out));
        let argv = [
            "train",
            "--field",
            &field,
            "--field-mode",
            "fixed",
            "--epochs",
            "1",
            "--rollouts",
            "2",
            "--agents",
            "3",
            "--horizon",
            "12",
            "--data-dir",
            &data,
            "--out",
            &out_text,
            "--quiet",
        ];
        let args = Train::try_parse_from(argv).unwrap().args;
        let ck = train::run(&args).unwrap_or_else(|e| panic!("training on {field}: {e:#}"));
        assert_eq!(ck.epochs_done, 1, "{field}");
        assert!(out.join("policy.bin").is_file(), "{field}");
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn evaluate_runs_every_method_and_start_on_every_data_file() {
    let files = data_files();
    let out = tmp("evaluate");
    let out_text = text(&out);
    let mut argv: Vec<String> =
        ["evaluate", "--trials", "2", "--agents", "3", "--horizon", "12", "--out", &out_text].map(String::from).into();
    for f in &files {
        argv.extend(["--field".to_string(), text(f)]);
    }
    let args = Evaluate::try_parse_from(&argv).unwrap().args;
    let trials = evaluate::run(&args).unwrap_or_else(|e| panic!("evaluate: {e:#}"));
    // Every (method, field, start, seed), as the default methods and starts make them.
    assert_eq!(trials.len(), args.methods.len() * files.len() * 3 * 2);
    for name in ["lux_elev_wgs84", "meuse_rd", "andros_crop_rgb"] {
        assert!(trials.iter().any(|t| t.field == name), "no trial on {name}");
    }
    assert!(trials.iter().all(|t| t.discounted_reward.is_finite() && t.discounted_reward >= 0.0));
    let _ = std::fs::remove_dir_all(&out);
}

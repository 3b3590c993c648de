//! `eant-master baseline` and `eant-master eval`, run as the built binary.

use std::path::PathBuf;
use std::process::Output;

use eant_tests::{master, scratch};

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn baseline_json_reports_every_controller_exactly() {
    let v = json(&master(&["baseline", "--json"]));
    assert_eq!(v["set"], "paper937");
    assert_eq!(v["poses"], 937);
    assert_eq!(v["no_move"].as_f64(), Some(2721.771877864912));
    assert_eq!(v["jacobian"].as_f64(), Some(1391.0102447676131));
    for key in ["jacobian_current", "jacobian_true_depth", "jacobian_mean"] {
        assert!(v[key].as_f64().is_some_and(f64::is_finite), "{key}");
    }
    let extra = json(&master(&["baseline", "--json", "--set", "extra2000"]));
    assert_eq!(extra["set"], "extra2000");
    assert_eq!(extra["poses"], 2000);
    assert_ne!(extra["no_move"], v["no_move"]);
}

#[test]
fn the_old_pose_set_names_still_work_with_a_warning() {
    let old = master(&["baseline", "--json", "--set", "train"]);
    let warned = String::from_utf8_lossy(&old.stderr).into_owned();
    assert!(
        warned.contains("deprecated") && warned.contains("extra2000"),
        "{warned}"
    );
    assert_eq!(
        json(&old),
        json(&master(&["baseline", "--json", "--set", "extra2000"]))
    );
    let unknown = master(&["baseline", "--set", "holdout"]);
    assert!(!unknown.status.success());
    let said = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        said.contains("paper937") && said.contains("holdout"),
        "{said}"
    );
    // A config that still says `train` is read the same way, and warned about.
    let minimal = master(&["genome", "minimal"]);
    let file = scratch(
        "minimal-old-set.json",
        &String::from_utf8(minimal.stdout).unwrap(),
    );
    let eval = master(&[
        "eval",
        file.to_str().unwrap(),
        "--setting",
        "fitness_set=train",
        "--json",
    ]);
    let warned = String::from_utf8_lossy(&eval.stderr).into_owned();
    assert!(warned.contains("deprecated"), "{warned}");
    assert_eq!(json(&eval)["poses"], 2000);
}

#[test]
fn eval_reports_the_minimal_genome_as_the_no_move_controller() {
    let minimal = master(&["genome", "minimal"]);
    let file = scratch("minimal.json", &String::from_utf8(minimal.stdout).unwrap());
    let v = json(&master(&["eval", file.to_str().unwrap(), "--json"]));
    assert_eq!(v["error"].as_f64(), Some(2721.771877864912));
    assert_eq!(v["fitness"].as_f64(), Some(-2721.771877864912));
    assert_eq!(v["poses"], 937);
    assert_eq!(v["lost_marker_poses"], 0);
    assert_eq!(v["touch_poses"], 0);
    assert_eq!(v["ratio_no_move"].as_f64(), Some(1.0));
    let rms = (2721.771877864912f64 / (4.0 * 937.0)).sqrt();
    assert_eq!(v["rms_mm"].as_f64(), Some(rms));
    let text = master(&["eval", file.to_str().unwrap()]);
    assert!(
        String::from_utf8(text.stdout)
            .unwrap()
            .contains("e(N)              2721.771877864912")
    );
}

#[test]
fn eval_refuses_bad_input_with_one_line() {
    let wrong_shape =
        String::from_utf8(master(&["genome", "minimal", "--inputs", "9"]).stdout).unwrap();
    let cases = [
        (
            scratch("shape.json", &wrong_shape),
            "needs a genome with 10 inputs and 3 outputs, not 9 and 3",
        ),
        (
            scratch("bad.json", "{\"format\": \"eant-genome/1\", "),
            "not valid genome JSON",
        ),
        (
            scratch(
                "invalid.json",
                &wrong_shape
                    .replace("\"inputs\": 9", "\"inputs\": 10")
                    .replace("\"outputs\": 3", "\"outputs\": 2"),
            ),
            "rule output-count",
        ),
        (PathBuf::from("/nonexistent/g.json"), "cannot read"),
    ];
    for (file, expected) in cases {
        let out = master(&["eval", file.to_str().unwrap()]);
        assert!(!out.status.success(), "{}", file.display());
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(expected), "{}: {err}", file.display());
    }
}

#[test]
fn config_defaults_prints_every_key_as_a_config_a_run_accepts() {
    let out = master(&["config", "--defaults"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("max_population = 20  # "), "{text}");
    assert!(text.contains("[servo]\nfitness_margin = 0.0  # "), "{text}");
    let file = scratch("defaults.toml", &text);
    let check = master(&[
        "eval",
        "--config",
        file.to_str().unwrap(),
        "--json",
        "/dev/null",
    ]);
    let said = String::from_utf8_lossy(&check.stderr);
    // The file is read as settings; only the genome path (/dev/null) is wrong.
    assert!(!said.contains("defaults.toml"), "{said}");
}

/// The 6-DOF task's classic controllers and `eval`, from the command line.
#[test]
fn servo6_baselines_and_eval() {
    let v = json(&master(&["baseline", "--task", "servo6", "--json"]));
    assert_eq!(v["set"], "test");
    assert_eq!(v["poses"], 937);
    let e = |key: &str| v[key].as_f64().unwrap();
    // docs/servo6.md, section 8 (the fixtures check them to 1e-12).
    assert!((e("no_move") - 1515.4564111935463).abs() < 1e-9);
    assert!((e("jacobian") - 1101.0078300769337).abs() < 1e-9);
    assert!(e("jacobian_mean") < e("jacobian") && e("jacobian") < e("no_move"));
    assert!(e("jacobian_current") > e("no_move") && e("jacobian_true_depth") > e("no_move"));
    assert!(e("optimal") < 1e-12, "the floor");
    let train = json(&master(&[
        "baseline", "--task", "servo6", "--json", "--set", "train",
    ]));
    assert_eq!(train["poses"], 2000);
    let wrong = master(&["baseline", "--task", "servo6", "--set", "paper937"]);
    assert!(!wrong.status.success());
    let said = String::from_utf8_lossy(&wrong.stderr);
    assert!(
        said.contains("`paper937`") && said.contains("`test`"),
        "{said}"
    );

    let minimal = master(&["genome", "minimal", "--inputs", "10", "--outputs", "6"]);
    let file = scratch(
        "servo6-minimal.json",
        &String::from_utf8(minimal.stdout).unwrap(),
    );
    let eval = json(&master(&[
        "eval",
        file.to_str().unwrap(),
        "--task",
        "servo6",
        "--setting",
        "fitness_set=test",
        "--json",
    ]));
    assert_eq!(eval["set"], "test");
    assert_eq!(eval["error"], v["no_move"], "a network that does not move");
    assert_eq!(eval["ratio_no_move"], 1.0);
    // A 3-output genome is refused by the 6-output task, saying why.
    let three = master(&["genome", "minimal"]);
    let file = scratch(
        "servo6-three.json",
        &String::from_utf8(three.stdout).unwrap(),
    );
    let refused = master(&["eval", file.to_str().unwrap(), "--task", "servo6"]);
    assert!(!refused.status.success());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(said.contains('6') && said.contains('3'), "{said}");
}

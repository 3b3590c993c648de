//! `eant-master plot`: Figure 3 as SVG, checked by reading the SVG back: one curve per
//! run with its points, a legend naming each run, and the two reference lines in their
//! places. Bad run directories are errors naming what is wrong.

use std::path::{Path, PathBuf};

use eant_tests::master;

fn run_dir(name: &str, strategy: &str, errors: &[f64]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-plot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        format!("strategy = \"{strategy}\"\n"),
    )
    .unwrap();
    let lines: String = errors
        .iter()
        .enumerate()
        .map(|(g, e)| format!("{{\"generation\":{g},\"best_error\":{e}}}\n"))
        .collect();
    std::fs::write(dir.join("generations.jsonl"), lines).unwrap();
    dir
}

/// A polyline: its stroke colour and its points.
type Polyline = (String, Vec<(f64, f64)>);

/// The SVG's texts and polylines.
fn read_svg(path: &Path) -> (Vec<String>, Vec<Polyline>) {
    let svg = std::fs::read_to_string(path).unwrap();
    let texts = svg
        .split("<text")
        .skip(1)
        .map(|t| {
            let body = &t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()];
            body.trim().replace("&amp;", "&")
        })
        .collect();
    let attribute = |element: &str, name: &str| -> String {
        let start = element.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        element[start..].split('"').next().unwrap().to_string()
    };
    let lines = svg
        .split("<polyline")
        .skip(1)
        .map(|p| {
            let element = &p[..p.find("/>").unwrap()];
            let points = attribute(element, "points")
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            (attribute(element, "stroke"), points)
        })
        .collect();
    (texts, lines)
}

#[test]
fn figure_3_has_the_curves_the_legend_and_the_reference_lines() {
    let cmaes = run_dir("cma", "cmaes", &[310.0, 250.0, 190.0]);
    let es = run_dir("orig", "es", &[900.0, 850.0, 800.0, 760.0]);
    for log in [false, true] {
        let out = std::env::temp_dir().join(format!("eant-plot-{}-{log}.svg", std::process::id()));
        let mut args = vec!["plot", cmaes.to_str().unwrap(), es.to_str().unwrap()];
        args.extend(["--out", out.to_str().unwrap()]);
        if log {
            args.push("--log");
        }
        let result = master(&args);
        assert!(
            result.status.success(),
            "{}",
            String::from_utf8_lossy(&result.stderr)
        );
        let (texts, lines) = read_svg(&out);
        let names = [
            "CMA-ES EANT (eant-plot-",
            "EANT (ES) (eant-plot-",
            "no movement (2721.77)",
            "Image Jacobian (1391.01)",
        ];
        for name in names {
            assert!(
                texts.iter().any(|t| t.starts_with(name)),
                "{name} in {texts:?}"
            );
        }
        assert!(
            texts.iter().any(|t| t == "exploration generation"),
            "{texts:?}"
        );
        // The curves: as many points as generations, lower error drawn lower (larger y).
        let curve = |n: usize| {
            lines
                .iter()
                .find(|(_, p)| p.len() == n)
                .unwrap_or_else(|| panic!("a curve of {n} points: {lines:?}"))
                .1
                .clone()
        };
        for points in [curve(3), curve(4)] {
            assert!(
                points
                    .windows(2)
                    .all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1),
                "{points:?}"
            );
        }
        assert!(curve(4)[0].1 < curve(3)[0].1, "900 is above 310");
        // The reference lines: horizontal, as wide as the plot, no movement above the
        // Image Jacobian, both above every curve.
        let mut references: Vec<f64> = lines
            .iter()
            .filter(|(_, p)| p.len() == 2 && p[0].1 == p[1].1 && p[1].0 - p[0].0 > 500.0)
            .map(|(_, p)| p[0].1)
            .collect();
        references.sort_by(f64::total_cmp);
        let top_of_curves = curve(4)[0].1;
        assert!(references.len() >= 2, "{lines:?}");
        let (no_move, jacobian) = (references[0], references[1]);
        assert!(
            no_move < jacobian && jacobian < top_of_curves,
            "{references:?}"
        );
    }
}

#[test]
fn a_run_fitted_on_the_training_poses_is_drawn_on_the_937() {
    let dir = run_dir("train", "cmaes", &[]);
    std::fs::write(
        dir.join("config.toml"),
        "strategy = \"cmaes\"\n[servo]\nfitness_set = \"extra2000\"\n",
    )
    .unwrap();
    // best_error is on the 2000 poses, above both reference lines; the held-out column
    // is the champion on the 937, below them.
    std::fs::write(
        dir.join("generations.jsonl"),
        "{\"generation\":0,\"best_error\":6000.0,\"champion_heldout_error\":300.0}\n\
         {\"generation\":1,\"best_error\":5000.0,\"champion_heldout_error\":250.0}\n",
    )
    .unwrap();
    let out = std::env::temp_dir().join(format!("eant-plot-train-{}.svg", std::process::id()));
    let result = master(&[
        "plot",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let (texts, lines) = read_svg(&out);
    assert!(
        texts
            .iter()
            .any(|t| t.starts_with("CMA-ES EANT (eant-plot-")
                && t.ends_with("fitted on 2000 poses)")),
        "{texts:?}"
    );
    // The run's curve: the first palette colour across the plot (not its legend swatch).
    let curve = &lines
        .iter()
        .find(|(colour, p)| colour == "#0072B2" && p.len() == 2 && p[1].0 - p[0].0 > 500.0)
        .expect("the run's curve")
        .1;
    // The wide horizontal lines, top down: no movement, the Image Jacobian, the x axis.
    let mut horizontal: Vec<f64> = lines
        .iter()
        .filter(|(_, p)| p.len() == 2 && p[0].1 == p[1].1 && p[1].0 - p[0].0 > 500.0)
        .map(|(_, p)| p[0].1)
        .collect();
    horizontal.sort_by(f64::total_cmp);
    let jacobian = horizontal[1];
    assert!(curve[0].1 > jacobian, "300 is below 1391: {lines:?}");
}

#[test]
fn bad_run_directories_are_named() {
    let out = std::env::temp_dir().join(format!("eant-plot-bad-{}.svg", std::process::id()));
    let missing = std::env::temp_dir().join("eant-plot-no-such-run");
    let said = master(&[
        "plot",
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&said.stderr);
    assert!(
        !said.status.success() && err.contains("is not a run folder"),
        "{err}"
    );

    let broken = run_dir("broken", "cmaes", &[300.0]);
    std::fs::write(
        broken.join("generations.jsonl"),
        "{\"generation\":0,\"best_error\":null}\n",
    )
    .unwrap();
    let said = master(&[
        "plot",
        broken.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&said.stderr);
    assert!(!said.status.success() && err.contains("line 1"), "{err}");

    let fine = run_dir("fine", "cmaes", &[300.0]);
    let nowhere = std::env::temp_dir().join("eant-plot-no-such-dir/fig.svg");
    let said = master(&[
        "plot",
        fine.to_str().unwrap(),
        "--out",
        nowhere.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&said.stderr);
    assert!(!said.status.success() && err.contains("drawing"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// Against evaluations (log axis), an EANT run is drawn at each generation's evaluations
/// and a traced fixed-topology run from its trace, every budget a point on the 937, with
/// equal ratios of evaluations equally far apart.
#[test]
fn the_evaluations_axis_puts_eant_and_a_traced_fixed_network_at_equal_cost() {
    let eant = run_dir("eant-evals", "cmaes", &[]);
    std::fs::write(
        eant.join("generations.jsonl"),
        "{\"generation\":0,\"fevals\":10000,\"best_error\":300.0}\n\
         {\"generation\":1,\"fevals\":100000,\"best_error\":200.0}\n\
         {\"generation\":2,\"fevals\":1000000,\"best_error\":150.0}\n",
    )
    .unwrap();
    let fixed = run_dir("fixed-evals", "cmaes", &[]);
    std::fs::write(
        fixed.join("config.toml"),
        "initial_hidden = 8\ngenerations = 1\nruns_per_individual = 1\n[servo]\nfitness_set = \"extra2000\"\n",
    )
    .unwrap();
    std::fs::write(
        fixed.join("generations.jsonl"),
        "{\"generation\":0,\"fevals\":1000000,\"best_error\":110.0,\"champion_heldout_error\":52.0}\n",
    )
    .unwrap();
    // The fitted error (on the 2000) is the larger; the held-out one is drawn.
    std::fs::write(
        fixed.join("trace.jsonl"),
        "{\"generation\":0,\"fevals\":1000,\"error\":900.0,\"heldout_error\":400.0}\n\
         {\"generation\":0,\"fevals\":100000,\"error\":300.0,\"heldout_error\":100.0}\n\
         {\"generation\":0,\"fevals\":1000000,\"error\":110.0,\"heldout_error\":52.0}\n",
    )
    .unwrap();
    let out = std::env::temp_dir().join(format!("eant-plot-evals-{}.svg", std::process::id()));
    let said = master(&[
        "plot",
        eant.to_str().unwrap(),
        fixed.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--x",
        "evaluations",
        "--log",
    ]);
    assert!(
        said.status.success(),
        "{}",
        String::from_utf8_lossy(&said.stderr)
    );
    let (texts, lines) = read_svg(&out);
    for name in [
        "CMA-ES EANT (eant-plot-",
        "CMA-ES, fixed 10-8-3 (eant-plot-",
    ] {
        assert!(
            texts.iter().any(|t| t.starts_with(name)),
            "{name} in {texts:?}"
        );
    }
    assert!(
        texts.iter().any(|t| t == "evaluations (log scale)"),
        "{texts:?}"
    );
    assert!(texts.iter().any(|t| t == "1.0 M"), "{texts:?}");
    let curve = |colour: &str| -> Vec<(f64, f64)> {
        lines
            .iter()
            .find(|(c, p)| c == colour && p.len() == 3)
            .unwrap_or_else(|| panic!("{colour}: {lines:?}"))
            .1
            .clone()
    };
    let (eant, fixed) = (curve("#0072B2"), curve("#D55E00"));
    // Decades are equally wide: 10 k → 100 k → 1 M, and 1 k → 100 k is two of them.
    let decade = eant[1].0 - eant[0].0;
    assert!((eant[2].0 - eant[1].0 - decade).abs() <= 1.0, "{eant:?}");
    assert!(
        (fixed[1].0 - fixed[0].0 - 2.0 * decade).abs() <= 1.0,
        "{fixed:?}"
    );
    // Both end at 1 M evaluations; the fixed network's 52 is drawn lower (SVG y grows
    // downwards) than EANT's 150.
    assert!((fixed[2].0 - eant[2].0).abs() <= 1.0);
    assert!(fixed[2].1 > eant[2].1, "{fixed:?} {eant:?}");
}

//! Runs that count env steps (`env_trace.jsonl`, `env_run.json` beside generations.jsonl):
//! `plot --x env-steps` draws each run's held-out returns against env steps on a log
//! axis with marked points and lines, `table` lists one row per run with its method, and
//! a run without its trace, or with steps out of order, is an error naming the file.

use std::path::{Path, PathBuf};

use eant_tests::master;

/// A run folder: its config, one generation line, its env trace and its sums.
fn env_run(
    name: &str,
    config: &str,
    trace: &[(Option<u64>, u64, f64)],
    to_bar: Option<u64>,
) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-env-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.toml"), config).unwrap();
    std::fs::write(
        dir.join("generations.jsonl"),
        "{\"generation\":0,\"best_error\":-20.0,\"fevals\":100}\n",
    )
    .unwrap();
    let lines: String = trace
        .iter()
        .map(|(checkpoint, steps, heldout)| {
            let checkpoint = checkpoint.map_or("null".to_string(), |c| c.to_string());
            format!(
                "{{\"checkpoint\":{checkpoint},\"env_steps\":{steps},\"heldout_return\":{heldout},\"genome\":\"\"}}\n"
            )
        })
        .collect();
    std::fs::write(dir.join("env_trace.jsonl"), lines).unwrap();
    let last = trace.last().unwrap();
    let to_bar = to_bar.map_or("null".to_string(), |v| v.to_string());
    std::fs::write(
        dir.join("env_run.json"),
        format!(
            "{{\"task\":\"servo3\",\"seed\":7,\"env_steps\":{},\"test_env_steps\":50,\
             \"evaluations\":300,\"solved_at_env_steps\":null,\"wall_seconds\":12.5,\
             \"heldout_return\":{},\"bar\":500.0,\"env_steps_to_bar\":{to_bar},\
             \"champion_weights\":9}}",
            last.1, last.2
        ),
    )
    .unwrap();
    dir
}

fn eant_run(name: &str) -> PathBuf {
    env_run(
        name,
        "generations = 5\n",
        &[
            (Some(1000), 990, 20.0),
            (Some(2000), 1990, 150.0),
            (Some(3000), 2900, 500.0),
            (None, 3500, 500.0),
        ],
        Some(3000),
    )
}

fn fixed_run(name: &str) -> PathBuf {
    env_run(
        name,
        "generations = 1\ninitial_hidden = 4\ninitial_recurrence = \"self\"\n",
        &[(Some(1000), 800, 10.0), (None, 1500, 40.0)],
        None,
    )
}

/// A fixed topology restarted by EANT's loop: its structure kept over the generations.
fn restarts_run(name: &str) -> PathBuf {
    env_run(
        name,
        "generations = 40\ninitial_hidden = 4\ninitial_recurrence = \"self\"\n\
         [mutation]\nkeep_structure = true\n",
        &[
            (Some(1000), 900, 15.0),
            (Some(2000), 1500, 45.0),
            (None, 2200, 60.0),
        ],
        None,
    )
}

/// The SVG's texts and its polylines' points.
fn read_svg(path: &Path) -> (Vec<String>, Vec<Vec<(f64, f64)>>) {
    let svg = std::fs::read_to_string(path).unwrap();
    let texts = svg
        .split("<text")
        .skip(1)
        .map(|t| {
            t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()]
                .trim()
                .to_string()
        })
        .collect();
    let lines = svg
        .split("<polyline")
        .skip(1)
        .map(|p| {
            let start = p.find("points=\"").unwrap() + 8;
            p[start..]
                .split('"')
                .next()
                .unwrap()
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect();
    (texts, lines)
}

#[test]
fn plot_draws_held_out_returns_against_env_steps_with_marks_and_lines() {
    let (eant, fixed) = (eant_run("plotted"), fixed_run("plotted-fixed"));
    let out = std::env::temp_dir().join(format!("eant-env-{}.svg", std::process::id()));
    let result = master(&[
        "plot",
        eant.to_str().unwrap(),
        fixed.to_str().unwrap(),
        "--x",
        "env-steps",
        "--mark",
        "100000,500,RecurrentPPO (published)",
        "--line",
        "500,the bar",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let (texts, lines) = read_svg(&out);
    for text in [
        "env steps (log scale)",
        "average held-out return",
        "RecurrentPPO (published)",
        "the bar",
    ] {
        assert!(texts.iter().any(|t| t == text), "{text} in {texts:?}");
    }
    assert!(
        texts.iter().any(|t| t.contains("against env steps")),
        "{texts:?}"
    );
    // One polyline per run, one point per trace line, higher returns drawn higher.
    let eant_curve = lines
        .iter()
        .find(|p| p.len() == 4)
        .expect("the 4-point curve");
    assert!(
        eant_curve
            .windows(2)
            .all(|w| w[1].0 > w[0].0 && w[1].1 <= w[0].1),
        "{eant_curve:?}"
    );
    assert!(lines.iter().any(|p| p.len() == 2), "{lines:?}");
    // The mark at 100,000 steps lies right of every curve point (at most 3,500 steps).
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(
        svg.matches("<line").count() >= 2,
        "the mark's cross is drawn"
    );
}

#[test]
fn table_lists_env_step_runs_one_row_each_with_their_method() {
    let (eant, fixed) = (eant_run("tabled"), fixed_run("tabled-fixed"));
    let restarts = restarts_run("tabled-restarts");
    let result = master(&[
        "table",
        eant.to_str().unwrap(),
        fixed.to_str().unwrap(),
        restarts.to_str().unwrap(),
    ]);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let text = String::from_utf8(result.stdout).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| servo3")).collect();
    assert_eq!(rows.len(), 3, "{text}");
    assert!(
        rows[0].contains("| EANT |")
            && rows[0].contains("| 3000 |")
            && rows[0].contains("| 500.00 |"),
        "{}",
        rows[0]
    );
    assert!(
        rows[1].contains("CMA-ES, fixed, 4 hidden, self-loops") && rows[1].contains("| — |"),
        "{}",
        rows[1]
    );
    assert!(
        rows[2].contains("| CMA-ES restarts, fixed, 4 hidden, self-loops |"),
        "{}",
        rows[2]
    );
    let refused = master(&["table", eant.to_str().unwrap(), "--at", "0"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("one row per run"));
}

#[test]
fn a_run_without_its_env_trace_or_with_steps_out_of_order_is_named() {
    let bare = eant_run("bare");
    std::fs::remove_file(bare.join("env_trace.jsonl")).unwrap();
    let out = std::env::temp_dir().join(format!("eant-env-bad-{}.svg", std::process::id()));
    // A refused env-step plot of one run, and what it said.
    let refused = |run: &Path| {
        let said = master(&[
            "plot",
            run.to_str().unwrap(),
            "--x",
            "env-steps",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!said.status.success());
        String::from_utf8_lossy(&said.stderr).into_owned()
    };
    let stderr = refused(&bare);
    assert!(stderr.contains("env_trace.jsonl"), "{stderr}");
    let shuffled = env_run(
        "shuffled",
        "generations = 5\n",
        &[(Some(2000), 1990, 150.0), (Some(1000), 990, 20.0)],
        None,
    );
    let stderr = refused(&shuffled);
    assert!(
        stderr.contains("line 2") && stderr.contains("before"),
        "{stderr}"
    );
    for bad in ["100000,x,PPO", "1,2", "1,2,"] {
        let said = master(&[
            "plot",
            shuffled.to_str().unwrap(),
            "--mark",
            bad,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!said.status.success(), "{bad}");
        assert!(
            String::from_utf8_lossy(&said.stderr).contains("--mark"),
            "{bad}"
        );
    }
}

#[test]
fn by_method_gives_the_runs_of_one_method_one_colour() {
    let runs = [
        eant_run("coloured-a"),
        eant_run("coloured-b"),
        env_run(
            "coloured-fixed",
            "generations = 1\ninitial_hidden = 4\ninitial_recurrence = \"self\"\n",
            &[
                (Some(1000), 800, 10.0),
                (Some(2000), 1900, 30.0),
                (None, 2500, 40.0),
            ],
            None,
        ),
        restarts_run("coloured-restarts"),
    ];
    let out = std::env::temp_dir().join(format!("eant-env-colours-{}.svg", std::process::id()));
    let mut args = vec![
        "plot",
        "--x",
        "env-steps",
        "--by-method",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(runs.iter().map(|r| r.to_str().unwrap()));
    let result = master(&args);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let svg = std::fs::read_to_string(&out).unwrap();
    // The curves' strokes (polylines of more than the legend swatch's two points).
    let strokes: Vec<String> = svg
        .split("<polyline")
        .skip(1)
        .filter(|p| p[..p.find("/>").unwrap()].matches(',').count() > 2)
        .map(|p| {
            let start = p.find("stroke=\"").unwrap() + 8;
            p[start..].split('"').next().unwrap().to_string()
        })
        .collect();
    assert_eq!(strokes.len(), 4, "{strokes:?}");
    assert_eq!(strokes[0], strokes[1], "two EANT runs, one colour");
    assert_ne!(strokes[0], strokes[2], "the fixed run has its own");
    // Kept structure over many generations is a fixed topology with restarts, not EANT.
    assert_ne!(
        strokes[3], strokes[0],
        "the restarted fixed run is not EANT's"
    );
    assert_ne!(strokes[3], strokes[2], "nor the single-run fixed one's");
    let restarts = format!(
        "CMA-ES restarts, fixed 10-4-3, self-loops ({})",
        runs[3].file_name().unwrap().to_str().unwrap()
    );
    assert_eq!(svg.matches(&restarts).count(), 1, "{svg}");
    // The legend has an entry a method, naming its runs.
    let names = format!(
        "({}, {})",
        runs[0].file_name().unwrap().to_str().unwrap(),
        runs[1].file_name().unwrap().to_str().unwrap()
    );
    assert_eq!(svg.matches(&names).count(), 1, "{svg}");
}

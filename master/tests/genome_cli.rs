//! The `eant-master genome` tools, run as the built binary.

use eant_tests::{master, scratch};

#[test]
fn minimal_prints_a_genome_that_check_accepts() {
    let out = master(&["genome", "minimal", "--inputs", "10", "--outputs", "3"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let genome = eant_common::genome::Genome::from_json(&text).unwrap();
    assert_eq!(
        (genome.inputs(), genome.outputs(), genome.len()),
        (10, 3, 33)
    );
    let file = scratch("minimal.json", &text);
    let out = master(&["genome", "check", file.to_str().unwrap()]);
    assert!(out.status.success());
    let said = String::from_utf8(out.stdout).unwrap();
    assert!(
        said.contains("valid; 10 inputs, 3 outputs, 33 genes, 3 neurons, 30 weights"),
        "{said}"
    );
}

#[test]
fn bad_genome_files_fail_with_one_clear_line() {
    let good =
        String::from_utf8(master(&["genome", "minimal", "--inputs", "2", "--outputs", "1"]).stdout)
            .unwrap();
    let cases = [
        (
            "truncated.json",
            good[..good.len() / 2].to_string(),
            "not valid genome JSON",
        ),
        (
            "format.json",
            good.replace("eant-genome/1", "eant-genome/9"),
            "unknown genome format \"eant-genome/9\"",
        ),
        (
            "jumper.json",
            good.replace("{\"input\":1,", "{\"forward\":5,"),
            "rule source-exists",
        ),
        (
            "children.json",
            good.replace("\"inputs\":2,", "\"inputs\":3,"),
            "rule child-count",
        ),
        (
            "top-input.json",
            good.replace("\"inputs\":2,", "\"inputs\":1,"),
            "an input gene stands at the top level",
        ),
        (
            "nan.json",
            good.replace("\"weight\":0.0}", "\"weight\":NaN}"),
            "not valid genome JSON",
        ),
    ];
    for (name, contents, expected) in cases {
        let file = scratch(name, &contents);
        let out = master(&["genome", "check", file.to_str().unwrap()]);
        assert!(!out.status.success(), "{name} must be refused");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
        assert!(err.contains(expected), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        // Each cause once: no "EOF while parsing …: EOF while parsing …".
        let causes: Vec<&str> = err.trim_end().split(": ").collect();
        for (i, cause) in causes.iter().enumerate() {
            assert!(
                !causes[i + 1..].contains(cause),
                "{name}: said twice: {err}"
            );
        }
    }
    let out = master(&["genome", "check", "/nonexistent/genome.json"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("cannot read /nonexistent/genome.json")
    );
}

/// `show` on the committed champions: an SVG with a node per input, bias and neuron and an
/// edge per weight, jumpers styled by kind; DOT on standard output; the layers as text.
#[test]
fn show_draws_the_committed_champions() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let champions = [
        "experiments/results/grown/eant-grown-seed1.json",
        "experiments/results/paper-eant-s1-g14.json",
        "experiments/results/pole/dpnv/1.json",
    ];
    for relative in champions {
        let file = root.join(relative);
        let genome = eant_common::genome::Genome::from_json(
            &std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{relative}: {e}")),
        )
        .unwrap();
        let svg = scratch(&format!("show-{}.svg", genome.len()), "");
        let out = master(&[
            "show",
            file.to_str().unwrap(),
            "--svg",
            svg.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let svg = std::fs::read_to_string(&svg).unwrap();
        assert!(svg.starts_with("<svg"), "{relative}");
        assert_eq!(
            svg.matches("<path class=\"edge ").count(),
            genome.weight_count(),
            "{relative}: an edge per weight"
        );
        assert_eq!(
            svg.matches("class=\"node hidden\"").count()
                + svg.matches("class=\"node output\"").count(),
            genome.neuron_count(),
            "{relative}: a node per neuron"
        );
        let forward = genome
            .genes()
            .iter()
            .filter(|g| matches!(g, eant_common::genome::Gene::Forward { .. }))
            .count();
        assert_eq!(svg.matches("class=\"edge forward ").count(), forward);
        let recurrent = genome
            .genes()
            .iter()
            .filter(|g| matches!(g, eant_common::genome::Gene::Recurrent { .. }))
            .count();
        assert_eq!(svg.matches("class=\"edge recurrent ").count(), recurrent);
        let out = master(&["show", file.to_str().unwrap(), "--dot", "-"]);
        let dot = String::from_utf8(out.stdout).unwrap();
        assert!(dot.starts_with("digraph network {"), "{dot}");
        assert_eq!(dot.matches(" -> ").count(), genome.weight_count());
        let out = master(&["show", file.to_str().unwrap()]);
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(
            text.contains("layer 0 (inputs)") && text.contains("(outputs)"),
            "{text}"
        );
    }
    let missing = master(&["show", "no-such-genome.json", "--svg", "-"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read no-such-genome.json"));
}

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

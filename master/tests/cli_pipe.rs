//! A reader that stops early (`eant-master ... | head`) ends the master quietly, as it
//! ends any Unix tool: by SIGPIPE, with no panic and no "failed printing" message.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_master_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    // A genome of 20,000 input genes: far more than a pipe buffers.
    let mut child = Command::new(eant_tests::binary("eant-master"))
        .args(["genome", "minimal", "--inputs", "20000", "--outputs", "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert_eq!(first.trim(), "{");
    // The reader is gone; the rest of the genome has nowhere to go.
    let output = child.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&output.stderr);
    assert!(
        !said.contains("panicked") && !said.contains("failed printing"),
        "{said}"
    );
    assert_eq!(output.status.signal(), Some(SIGPIPE), "{:?}", output.status);
}

/// SIGPIPE's number on Linux (and every other Unix this project runs on).
const SIGPIPE: i32 = 13;

//! The dashboard in a real browser: a master (`--http`, `--linger`, a token) with two
//! worker processes, its page opened in headless Chromium through chromedriver's
//! WebDriver API. From the rendered page: the generation counter advances, two worker
//! rows, the curve's points equal `generations.jsonl`, and the champion is drawn. The
//! metrics pass Prometheus' own parser (Python's `prometheus_client`) and move as the run
//! does; the finished master lingers, answering status, until SIGTERM, then exits 0.
//!
//! Needs Debian's `chromium` and `chromium-driver`, and `pip install prometheus_client`,
//! as `.ci/run` installs them. To rerun it alone: `cargo build -p eant-master -p
//! eant-worker && cargo test -p eant-tests --test dashboard -- --nocapture`.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use eant_tests::cluster::{Master, out_dir, start_worker};
use eant_tests::http::{self, Reply};
use eant_tests::{master, scratch};

const TOKEN: &str = "dashboard-test-token";
/// Generations short enough for a debug build, long enough for the page to see each.
const CONFIG: &str = "generations = 5\nmax_population = 3\n[cmaes]\nmax_fevals = 1500\n";

/// chromedriver on a port of its own, stopped when dropped.
struct Driver {
    child: Child,
    url: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Driver {
    fn start() -> Driver {
        let port = free_port();
        let child = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| {
                panic!(
                    "cannot start chromedriver ({e}): this test needs Debian's chromium and \
                     chromium-driver (apt-get install chromium chromium-driver), as .ci/run \
                     installs them"
                )
            });
        let driver = Driver {
            child,
            url: format!("http://127.0.0.1:{port}"),
        };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok(reply) = http::request("GET", &format!("{}/status", driver.url), &[], None)
                && reply.json()["value"]["ready"] == true
            {
                return driver;
            }
            assert!(Instant::now() < deadline, "chromedriver never became ready");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn call(&self, method: &str, path: &str, body: serde_json::Value) -> serde_json::Value {
        let url = format!("{}{path}", self.url);
        let body = body.to_string();
        let reply = http::request(
            method,
            &url,
            &[],
            (method != "GET").then_some(body.as_str()),
        )
        .unwrap_or_else(|e| panic!("{method} {url}: {e}"));
        assert_eq!(reply.status, 200, "{method} {path}: {}", reply.body);
        reply.json()["value"].clone()
    }

    /// A headless Chromium session, with the flags a closed network needs.
    fn session(&self, profile: &Path) -> Session<'_> {
        let capabilities = serde_json::json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                "--no-first-run", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--window-size=1400,1700",
                format!("--user-data-dir={}", profile.display()),
            ]}
        }}});
        let value = self.call("POST", "/session", capabilities);
        Session {
            driver: self,
            id: value["sessionId"].as_str().unwrap().to_string(),
        }
    }
}

struct Session<'d> {
    driver: &'d Driver,
    id: String,
}

impl Session<'_> {
    fn open(&self, url: &str) {
        self.driver.call(
            "POST",
            &format!("/session/{}/url", self.id),
            serde_json::json!({ "url": url }),
        );
    }

    /// Runs `script` in the page and returns what it returns.
    fn run(&self, script: &str) -> serde_json::Value {
        self.driver.call(
            "POST",
            &format!("/session/{}/execute/sync", self.id),
            serde_json::json!({ "script": script, "args": [] }),
        )
    }

    fn screenshot(&self) -> Vec<u8> {
        let value = self.driver.call(
            "GET",
            &format!("/session/{}/screenshot", self.id),
            serde_json::Value::Null,
        );
        use base64::Engine;
        base64::engine::general_purpose::STANDARD
            .decode(value.as_str().unwrap())
            .expect("a base64 screenshot")
    }
}

impl Drop for Session<'_> {
    fn drop(&mut self) {
        let _ = http::request(
            "DELETE",
            &format!("{}/session/{}", self.driver.url, self.id),
            &[],
            Some(""),
        );
    }
}

/// What the page shows, read off its DOM.
const READ_PAGE: &str = r#"
const points = [...document.querySelectorAll('#curves-generations circle.point')]
  .map(c => [c.dataset.series, Number(c.dataset.generation), c.dataset.value]);
return {
  generation: document.getElementById('generation').textContent,
  phase: document.getElementById('phase').textContent,
  workers: [...document.querySelectorAll('#workers tr.worker')].map(r => r.dataset.name),
  points: points,
  champion_edges: document.querySelectorAll('#champion svg.network path.edge').length,
  error: document.getElementById('error').textContent,
};
"#;

/// `/metrics` parsed by Prometheus' Python client: sample name (with labels) → value.
fn parsed_metrics(url: &str) -> BTreeMap<String, f64> {
    let reply = http::get(
        &format!("{url}metrics"),
        &[("Authorization", &format!("Bearer {TOKEN}"))],
    );
    assert_eq!(reply.status, 200, "{}", reply.body);
    let parser = r#"
import json, sys
from prometheus_client.openmetrics.parser import text_string_to_metric_families
samples = {}
for family in text_string_to_metric_families(sys.stdin.read()):
    for s in family.samples:
        labels = ",".join(f"{k}={v}" for k, v in sorted(s.labels.items()))
        samples[s.name + ("{" + labels + "}" if labels else "")] = s.value
print(json.dumps(samples))
"#;
    let mut child = Command::new("python3")
        .args(["-c", parser])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(reply.body.as_bytes())
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "Prometheus' parser refused /metrics (is prometheus_client installed?): {}\n{}",
        String::from_utf8_lossy(&output.stderr),
        reply.body
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

fn state(url: &str) -> Reply {
    http::get(
        &format!("{url}api/state"),
        &[("Authorization", &format!("Bearer {TOKEN}"))],
    )
}

#[test]
fn the_dashboard_shows_a_live_cluster_run_in_a_real_browser() {
    let config = scratch("dashboard.toml", CONFIG);
    let out = out_dir("dashboard");
    let master_process = Master::start(
        &config,
        &out,
        &["--http", "127.0.0.1:0", "--linger", "--token", TOKEN],
    );
    let grpc = master_process.address();
    let url = master_process.wait_for("dashboard serving", None)["fields"]["url"]
        .as_str()
        .unwrap()
        .to_string();

    // Beyond /healthz, nothing without the token.
    for path in ["", "api/state", "metrics", "api/champion.svg"] {
        let reply = http::get(&format!("{url}{path}"), &[]);
        assert_eq!(reply.status, 401, "/{path} answered without the token");
    }
    assert_eq!(http::get(&format!("{url}healthz"), &[]).status, 200);
    let before = parsed_metrics(&url);

    let driver = Driver::start();
    let profile = out_dir("dashboard-chromium");
    let session = driver.session(&profile);
    session.open(&format!("{url}?token={TOKEN}&every=250"));

    let _workers = [
        start_worker(&grpc, "worker-a", &["--token", TOKEN]),
        start_worker(&grpc, "worker-b", &["--token", TOKEN]),
    ];
    // In either order.
    for _ in 0..2 {
        master_process.wait_for("worker joined", None);
    }
    let during = parsed_metrics(&url);

    // Live updates: the counter takes at least three values, in order, and two worker
    // rows show while the run is on.
    let mut seen: Vec<u64> = Vec::new();
    let mut both_workers = false;
    let deadline = Instant::now() + Duration::from_secs(240);
    let last = loop {
        let page = session.run(READ_PAGE);
        assert_eq!(page["error"], "", "the page lost the master: {page}");
        if let Ok(g) = page["generation"].as_str().unwrap_or("").parse::<u64>()
            && seen.last() != Some(&g)
        {
            assert!(
                seen.last().is_none_or(|&l| g > l),
                "back to {g} after {seen:?}"
            );
            seen.push(g);
        }
        let workers = page["workers"].as_array().unwrap();
        if page["phase"] == "running" && workers.len() == 2 {
            both_workers = true;
        }
        if page["phase"] == "lingering" {
            break page;
        }
        assert!(Instant::now() < deadline, "the run did not end: {page}");
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(seen.len() >= 3, "the counter took only {seen:?}");
    assert!(both_workers, "never two worker rows while running");

    // Every generation's best and median errors are points of the curve, exactly.
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("generations.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5);
    let points = last["points"].as_array().unwrap();
    for line in &lines {
        for series in ["best_error", "median_error", "champion_heldout_error"] {
            let expected = line[series].as_f64().unwrap();
            let generation = line["generation"].as_u64().unwrap();
            let drawn = points.iter().find(|p| p[0] == series && p[1] == generation);
            let drawn: f64 = drawn
                .unwrap_or_else(|| panic!("no {series} point for generation {generation}"))[2]
                .as_str()
                .unwrap()
                .parse()
                .unwrap();
            assert_eq!(drawn, expected, "{series} of generation {generation}");
        }
    }
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    let weights = eant_common::genome::Genome::from_json(&champion)
        .unwrap()
        .weight_count();
    assert_eq!(
        last["champion_edges"].as_u64().unwrap(),
        weights as u64,
        "the champion drawing has an edge per weight"
    );
    let screenshot = session.screenshot();
    assert_eq!(&screenshot[..8], b"\x89PNG\r\n\x1a\n");
    let shot = std::env::temp_dir().join("eant-dashboard.png");
    std::fs::write(&shot, &screenshot).unwrap();
    eprintln!("dashboard screenshot: {}", shot.display());
    drop(session);

    // The metrics moved with the run.
    let after = parsed_metrics(&url);
    assert_eq!(during["eant_workers"], 2.0);
    assert_eq!(after["eant_generation"], 4.0);
    assert_eq!(after["eant_generations_finished"], 5.0);
    assert_eq!(
        after["eant_evaluations_total"],
        lines[4]["fevals"].as_f64().unwrap()
    );
    assert_eq!(
        after["eant_best_error"],
        lines[4]["best_error"].as_f64().unwrap()
    );
    assert_eq!(
        after["eant_heldout_error"],
        lines[4]["champion_heldout_error"].as_f64().unwrap()
    );
    let jobs: f64 = lines.iter().map(|l| l["jobs"].as_f64().unwrap()).sum();
    assert_eq!(after["eant_jobs_completed_total"], jobs);
    assert_eq!(after["eant_jobs_dispatched_total"], jobs);
    assert_eq!(after["eant_job_duration_seconds_count"], jobs);
    assert_eq!(after["eant_dispatch_latency_seconds_count"], jobs);
    assert!(after["eant_job_duration_seconds_sum"] > 0.0);
    for name in [
        "eant_results_rejected_total",
        "eant_lease_expiries_total",
        "eant_jobs_given_up_total",
    ] {
        assert_eq!(after[name], 0.0, "{name} in a run without faults");
    }
    assert_eq!(before["eant_evaluations_total"], 0.0);
    assert_eq!(before["eant_jobs{state=leased}"], 0.0);

    // Lingering: status still answers, the run is over; SIGTERM ends it cleanly.
    let status = master(&["status", "--master", &grpc, "--token", TOKEN, "--json"]);
    let status: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    assert_eq!(status["finished"], true, "{status}");
    assert_eq!(state(&url).json()["phase"], "lingering");
    master_process.terminate();
    let code = master_process.exit_status();
    assert_eq!(
        code.code(),
        Some(0),
        "a lingering master stopped by SIGTERM"
    );
}

//! The master's gRPC service from a hand-written client: authentication, version and
//! fingerprint refusals, and hostile results that must never reach the population.

use std::time::Duration;

use eant_proto::PROTOCOL_VERSION;
use eant_proto::auth::Bearer;
use eant_proto::v1::{self, coordinator_client::CoordinatorClient};
use eant_tests::cluster::{Master, in_process_champion, out_dir, start_worker};
use eant_tests::scratch;
use tonic::Code;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;

const SMALL: &str = "generations = 2\nmax_population = 2\n[cmaes]\nmax_fevals = 200\n";
const TOKEN: &str = "s3cret-token";

type Client = CoordinatorClient<InterceptedService<Channel, Bearer>>;

async fn client(address: &str, token: Option<&str>) -> Client {
    let channel = Channel::from_shared(address.to_string())
        .unwrap()
        .connect()
        .await
        .expect("the master accepts connections");
    CoordinatorClient::with_interceptor(channel, Bearer::new(token).unwrap())
}

fn register(fingerprint: &str, version: u32) -> v1::RegisterRequest {
    v1::RegisterRequest {
        protocol_version: version,
        worker_name: "test-client".into(),
        slots: 1,
        task_fingerprint: fingerprint.into(),
        tasks: Vec::new(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refusals_and_hostile_results() {
    let config = scratch("rpc.toml", SMALL);
    let reference = in_process_champion(&config, "rpc-reference");
    let out = out_dir("rpc");
    let master = Master::start(&config, &out, &["--token", TOKEN]);
    let address = master.address();

    // Health answers without a token.
    let channel = Channel::from_shared(address.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let health = tonic_health::pb::health_client::HealthClient::new(channel)
        .check(tonic_health::pb::HealthCheckRequest {
            service: "eant.v1.Coordinator".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        health.status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );

    // No token, a wrong token: Unauthenticated.
    for token in [None, Some("guess")] {
        let err = client(&address, token)
            .await
            .register(register("", PROTOCOL_VERSION))
            .await
            .unwrap_err();
        assert_eq!(err.code(), Code::Unauthenticated, "{err}");
    }
    // The master saw it: a warning with the peer and the cause, never the token (later
    // refusals within the quiet spell are held back and counted; eant-proto tests that).
    let refused = master.wait_until("a refused-credentials warning", |fields| {
        fields["message"]
            .as_str()
            .is_some_and(|m| m.starts_with("refused a request"))
    });
    assert_eq!(refused["level"], "WARN", "{refused}");
    assert_eq!(refused["fields"]["cause"], "no token", "{refused}");
    let peer = refused["fields"]["peer"].as_str().unwrap_or_default();
    assert!(peer.starts_with("127.0.0.1:"), "{refused}");
    assert!(!refused.to_string().contains("guess"), "{refused}");
    let mut rpc = client(&address, Some(TOKEN)).await;
    // Another protocol version, another task: FailedPrecondition saying which.
    let err = rpc
        .register(register("", PROTOCOL_VERSION + 1))
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition);
    assert!(
        err.message().contains("protocol version"),
        "{}",
        err.message()
    );
    let err = rpc
        .register(register("0123456789abcdef", PROTOCOL_VERSION))
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition);
    assert!(err.message().contains("fingerprint"), "{}", err.message());

    let reply = rpc
        .register(register("", PROTOCOL_VERSION))
        .await
        .unwrap()
        .into_inner();
    let (worker_id, fingerprint) = (reply.worker_id, reply.task_fingerprint.clone());
    let next = |fingerprint: &str| v1::NextJobRequest {
        worker_id,
        free_slots: 1,
        wait_ms: 5_000,
        task_fingerprint: fingerprint.into(),
    };
    let err = rpc.next_job(next("ffffffffffffffff")).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition);

    // Three hostile completions of the generation-0 job; each is rejected and re-queued.
    let job = rpc
        .next_job(next(&fingerprint))
        .await
        .unwrap()
        .into_inner()
        .jobs
        .remove(0);
    let weights = job.genome.as_ref().unwrap().genes.len() - 3;
    let result = |weights: Vec<f64>, error: f64| v1::RunResult {
        run: 0,
        weights,
        error,
        fevals: 1,
        iterations: 1,
        termination: v1::Termination::MaxFevals.into(),
        ..Default::default()
    };
    let hostile = [
        (vec![0.0; weights - 1], 2721.77, "weights"),
        (
            {
                let mut w = vec![0.0; weights];
                w[3] = f64::NAN;
                w
            },
            2721.77,
            "not finite",
        ),
        (vec![0.0; weights], 1.0, "claims error"),
    ];
    for (i, (weights, error, says)) in hostile.into_iter().enumerate() {
        let attempt = job.attempt + i as u32;
        let results = (0..3)
            .map(|run| v1::RunResult {
                run,
                ..result(weights.clone(), error)
            })
            .collect();
        let reply = rpc
            .complete(v1::CompleteRequest {
                worker_id,
                job_id: job.job_id,
                attempt,
                results,
                failure: String::new(),
            })
            .await
            .unwrap()
            .into_inner();
        assert!(
            !reply.accepted && reply.reason.contains(says),
            "{says}: {reply:?}"
        );
        if i == 2 {
            break;
        }
        let again = rpc.next_job(next(&fingerprint)).await.unwrap().into_inner();
        assert_eq!(again.jobs[0].job_id, job.job_id, "the same job runs again");
        assert_eq!(again.jobs[0].attempt, attempt + 1);
    }
    // The last rejection put the job back in the queue, leased to nobody.
    let status = rpc.status(v1::StatusRequest {}).await.unwrap().into_inner();
    assert_eq!(
        (status.generation, status.running_jobs, status.queued_jobs),
        (0, 0, 1)
    );
    assert!(status.workers.iter().any(|w| w.name == "test-client"));
    // The same through `eant-master status`, which needs the token too.
    let said = eant_tests::master(&["status", "--master", &address, "--token", TOKEN, "--json"]);
    assert!(
        said.status.success(),
        "{}",
        String::from_utf8_lossy(&said.stderr)
    );
    let said: serde_json::Value = serde_json::from_slice(&said.stdout).unwrap();
    assert_eq!(
        (said["generation"].as_u64(), said["queued_jobs"].as_u64()),
        (Some(0), Some(1))
    );
    // Generation 0 has not finished: no error yet, rather than a perfect-looking 0.
    assert!(said["best_error"].is_null(), "{said}");
    assert_eq!(said["generation_running"], true, "{said}");
    assert_eq!(said["generations_finished"], 0, "{said}");
    let refused = eant_tests::master(&["status", "--master", &address]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("requires a token"));

    // A real worker finishes the run, and the champion is the in-process one: nothing
    // hostile reached the population.
    rpc.deregister(v1::DeregisterRequest { worker_id })
        .await
        .unwrap();
    let mut worker = start_worker(&address, "honest", &["--token", TOKEN]);
    tokio::task::spawn_blocking(move || master.finish())
        .await
        .unwrap();
    assert!(worker.wait().unwrap().success());
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
    tokio::time::sleep(Duration::from_millis(10)).await;
}

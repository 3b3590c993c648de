//! Absurd messages against a real master process over the network: a message past the
//! size cap is refused by the transport, naming the limit, and the run does not notice.

use eant_proto::PROTOCOL_VERSION;
use eant_proto::v1::{self, coordinator_client::CoordinatorClient};
use eant_tests::cluster::{Master, out_dir};
use eant_tests::scratch;
use tonic::Code;

async fn state(rpc: &mut CoordinatorClient<tonic::transport::Channel>) -> String {
    let mut status = rpc.status(v1::StatusRequest {}).await.unwrap().into_inner();
    for worker in &mut status.workers {
        worker.last_seen_ms_ago = 0;
    }
    format!("{status:?}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_message_past_the_size_cap_is_refused_and_changes_nothing() {
    let config = scratch(
        "hostile-size.toml",
        "generations = 1\nmax_population = 2\n[cmaes]\nmax_fevals = 60\n",
    );
    let out = out_dir("hostile-size");
    let master = Master::start(&config, &out, &[]);
    let address = master.address();
    let mut rpc = CoordinatorClient::connect(address).await.unwrap();
    let worker = rpc
        .register(v1::RegisterRequest {
            protocol_version: PROTOCOL_VERSION,
            worker_name: "giant".into(),
            slots: 1,
            task_fingerprint: String::new(),
            tasks: Vec::new(),
        })
        .await
        .unwrap()
        .into_inner();
    let job = rpc
        .next_job(v1::NextJobRequest {
            worker_id: worker.worker_id,
            free_slots: 1,
            wait_ms: 5_000,
            task_fingerprint: worker.task_fingerprint.clone(),
        })
        .await
        .unwrap()
        .into_inner()
        .jobs
        .remove(0);
    let before = state(&mut rpc).await;
    // 2.5 million weights: 20 MB, past the 16 MiB cap.
    let giant = v1::RunResult {
        run: 0,
        weights: vec![0.5; 2_500_000],
        error: 1.0,
        fevals: 1,
        iterations: 1,
        termination: v1::Termination::MaxFevals.into(),
        ..Default::default()
    };
    let err = rpc
        .complete(v1::CompleteRequest {
            worker_id: worker.worker_id,
            job_id: job.job_id,
            attempt: job.attempt,
            results: vec![giant],
            failure: String::new(),
        })
        .await
        .unwrap_err();
    assert!(
        matches!(err.code(), Code::OutOfRange | Code::ResourceExhausted),
        "{err}"
    );
    assert!(err.message().contains("too large"), "{err}");
    // The master is still there, and the lease, the queue and the workers are as before.
    assert_eq!(state(&mut rpc).await, before);
}

//! `eant-master status --master URL`: one `Status` call, printed for a person or as JSON.

use anyhow::{Context, Result};
use eant_proto::auth::Bearer;
use eant_proto::v1::{self, coordinator_client::CoordinatorClient};

/// Calls `Status` on the master at URL `master` and prints the reply, as text or as JSON.
pub fn status(
    master: &str,
    token: Option<String>,
    tls: Option<&eant_proto::tls::ClientTls>,
    json: bool,
) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let reply = runtime.block_on(async {
        let channel = eant_proto::tls::endpoint(master, tls)?
            .connect_timeout(std::time::Duration::from_secs(5))
            .connect()
            .await
            .with_context(|| format!("cannot reach the master at {master}"))?;
        let bearer = Bearer::new(token.as_deref()).map_err(anyhow::Error::msg)?;
        let mut client = CoordinatorClient::with_interceptor(channel, bearer);
        let reply = client
            .status(v1::StatusRequest {})
            .await
            .map_err(|s| anyhow::anyhow!("{}: {}", s.code(), s.message()))?;
        anyhow::Ok(reply.into_inner())
    })?;
    if json {
        let workers: Vec<serde_json::Value> = reply
            .workers
            .iter()
            .map(|w| {
                serde_json::json!({
                    "worker_id": w.worker_id, "name": w.name, "slots": w.slots,
                    "running": w.running, "jobs_done": w.jobs_done,
                    "last_seen_ms_ago": w.last_seen_ms_ago,
                })
            })
            .collect();
        let value = serde_json::json!({
            "run_id": reply.run_id, "generation": reply.generation,
            "best_error": reply.best_error, "median_error": reply.median_error,
            "population": reply.population, "queued_jobs": reply.queued_jobs,
            "running_jobs": reply.running_jobs, "finished": reply.finished,
            "workers": workers,
        });
        println!("{value}");
        return Ok(());
    }
    println!(
        "run {}: generation {}{}",
        reply.run_id,
        reply.generation,
        if reply.finished { " (finished)" } else { "" }
    );
    println!(
        "  population {}, best e {}, median e {}",
        reply.population, reply.best_error, reply.median_error
    );
    println!(
        "  jobs: {} queued, {} running",
        reply.queued_jobs, reply.running_jobs
    );
    println!("  workers ({}):", reply.workers.len());
    for w in &reply.workers {
        println!(
            "    {} {:<20} slots {} running {} done {} last seen {} ms ago",
            w.worker_id, w.name, w.slots, w.running, w.jobs_done, w.last_seen_ms_ago
        );
    }
    Ok(())
}

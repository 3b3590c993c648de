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
        println!("{}", status_json(&reply));
        return Ok(());
    }
    print!("{}", status_text(&reply));
    for w in &reply.workers {
        println!(
            "    {} {:<20} slots {} running {} done {} last seen {} ms ago",
            w.worker_id, w.name, w.slots, w.running, w.jobs_done, w.last_seen_ms_ago
        );
    }
    Ok(())
}

/// The reply as one JSON object: errors are null until a generation has finished.
fn status_json(reply: &v1::StatusReply) -> serde_json::Value {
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
    serde_json::json!({
        "run_id": reply.run_id,
        "generation": reply.generation,
        "generation_running": generation_running(reply),
        "generations_finished": reply.generations_finished,
        "generation_jobs": reply.generation_jobs,
        "generation_jobs_ended": reply.generation_jobs_ended,
        "best_error": reply.best_error, "median_error": reply.median_error,
        "population": reply.population, "queued_jobs": reply.queued_jobs,
        "running_jobs": reply.running_jobs, "finished": reply.finished,
        "workers": workers,
    })
}

fn generation_running(reply: &v1::StatusReply) -> bool {
    !reply.finished && reply.generations_finished == reply.generation
}

/// The reply for a person, up to the worker lines: what runs, and the last finished
/// generation's errors, or that none has finished yet.
fn status_text(reply: &v1::StatusReply) -> String {
    let state = if reply.finished {
        format!("finished after {} generations", reply.generations_finished)
    } else if generation_running(reply) {
        format!(
            "generation {} running, {} of {} jobs ended ({} finished before it)",
            reply.generation,
            reply.generation_jobs_ended,
            reply.generation_jobs,
            reply.generations_finished
        )
    } else {
        format!(
            "between generations, {} finished",
            reply.generations_finished
        )
    };
    let errors = match (reply.best_error, reply.median_error) {
        (Some(best), Some(median)) => format!(
            "last finished generation: population {}, best e {best}, median e {median}",
            reply.population
        ),
        _ => "no generation has finished yet: no errors to report".to_string(),
    };
    format!(
        "run {}: {state}\n  {errors}\n  jobs: {} queued, {} running\n  workers ({}):\n",
        reply.run_id,
        reply.queued_jobs,
        reply.running_jobs,
        reply.workers.len()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(generation: u32, finished: u32, best: Option<f64>) -> v1::StatusReply {
        v1::StatusReply {
            run_id: "r".into(),
            generation,
            generations_finished: finished,
            best_error: best,
            median_error: best.map(|b| b * 2.0),
            population: if best.is_some() { 5 } else { 0 },
            generation_jobs: 6,
            generation_jobs_ended: 2,
            ..Default::default()
        }
    }

    #[test]
    fn before_the_first_generation_no_error_is_reported() {
        let first = reply(0, 0, None);
        let text = status_text(&first);
        assert!(!text.contains("best e 0"), "{text}");
        assert!(text.contains("no generation has finished yet"), "{text}");
        assert!(text.contains("generation 0 running, 2 of 6 jobs"), "{text}");
        let json = status_json(&first);
        assert!(json["best_error"].is_null(), "{json}");
        assert_eq!(json["generation_running"], true);
    }

    #[test]
    fn the_generation_is_the_running_one_and_the_finished_count_is_apart() {
        let later = reply(3, 3, Some(250.0));
        let text = status_text(&later);
        assert!(text.contains("generation 3 running"), "{text}");
        assert!(text.contains("3 finished before it"), "{text}");
        assert!(text.contains("best e 250"), "{text}");
        let between = reply(3, 4, Some(240.0));
        assert!(status_text(&between).contains("between generations, 4 finished"));
        assert_eq!(status_json(&between)["generation_running"], false);
        let done = v1::StatusReply {
            finished: true,
            ..reply(4, 5, Some(230.0))
        };
        assert!(status_text(&done).contains("finished after 5 generations"));
    }
}

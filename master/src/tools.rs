//! The offline tools: `baseline` and `eval` on the servo task, `eval` on a pole task, and
//! the genome helpers.

use std::path::Path;

use anyhow::{Context, Result};
use eant_common::genome::Genome;
use eant_common::pole::{PoleKind, PoleSettings, PoleTask};
use eant_common::servo::{PoseSet, ServoTask, baseline};

/// Reads and validates a genome file.
pub fn load_genome(path: &Path) -> Result<Genome> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Genome::from_json(&text).with_context(|| format!("{}", path.display()))
}

pub fn baseline(set: PoseSet, json: bool) -> Result<()> {
    let task = ServoTask::new(set);
    let results = baseline::all(&task);
    if json {
        let fields: Vec<String> = results
            .iter()
            .map(|(k, v)| format!("\"{k}\":{v}"))
            .collect();
        println!(
            "{{\"set\":\"{}\",\"poses\":{},{}}}",
            set.name(),
            task.starts().len(),
            fields.join(",")
        );
    } else {
        println!(
            "baselines on the {} set ({} poses), e in mm²:",
            set.name(),
            task.starts().len()
        );
        for (k, v) in results {
            println!("  {k:<20} {v}");
        }
    }
    Ok(())
}

pub fn eval(path: &Path, set: PoseSet, json: bool) -> Result<()> {
    let genome = load_genome(path)?;
    let task = ServoTask::new(set);
    let eval = task
        .evaluate_genome(&genome)
        .with_context(|| format!("{}", path.display()))?;
    let ys = *task.y_star();
    let no_move = task.evaluate_normative(baseline::no_move).error;
    let jacobian = task
        .evaluate_normative(|o| baseline::jacobian(o, &ys))
        .error;
    let poses = task.starts().len();
    let rms_mm = (eval.error / (4.0 * poses as f64)).sqrt();
    if json {
        println!(
            "{{\"set\":\"{}\",\"error\":{},\"fitness\":{},\"rms_mm\":{},\"poses\":{},\"lost_marker_poses\":{},\"touch_poses\":{},\"ratio_no_move\":{},\"ratio_jacobian\":{}}}",
            set.name(),
            eval.error,
            -eval.error,
            rms_mm,
            poses,
            eval.lost_marker_poses,
            eval.touch_poses,
            eval.error / no_move,
            eval.error / jacobian
        );
    } else {
        println!(
            "{} on the {} set ({poses} poses):",
            path.display(),
            set.name()
        );
        println!("  e(N)              {}", eval.error);
        println!("  fitness           {}", -eval.error);
        println!("  RMS marker error  {rms_mm:.4} mm");
        println!("  lost a marker     {} poses", eval.lost_marker_poses);
        println!("  touched object    {} poses", eval.touch_poses);
        println!(
            "  vs no move        {:.4} ({no_move})",
            eval.error / no_move
        );
        println!(
            "  vs Image Jacobian {:.4} ({jacobian})",
            eval.error / jacobian
        );
    }
    Ok(())
}

/// A genome on a pole task, scored by the reference interpreter: the fitness episode,
/// and for DPNV the success test (the long test, then the 625 generalisation starts).
pub fn eval_pole(path: &Path, kind: PoleKind, settings: PoleSettings, json: bool) -> Result<()> {
    let genome = load_genome(path)?;
    let task = PoleTask::new(kind, settings);
    let a = task
        .assess_genome(&genome)
        .with_context(|| format!("{}", path.display()))?;
    if json {
        let mut doc = serde_json::json!({
            "task": kind.name(),
            "cart_friction": settings.cart_friction,
            "bias_input": settings.bias_input,
            "steps": a.steps,
            "max_steps": task.max_steps(),
            "fitness": a.fitness,
            "error": a.error,
            "solved": a.solved,
        });
        if kind == PoleKind::Dpnv {
            doc["long_test_steps"] = serde_json::json!(a.long_test_steps);
            doc["generalization"] = serde_json::json!(a.generalization);
        }
        println!("{doc}");
    } else {
        println!(
            "{} on {} (cart friction {}, bias input {}):",
            path.display(),
            kind.name(),
            if settings.cart_friction { "on" } else { "off" },
            if settings.bias_input { "on" } else { "off" }
        );
        println!("  steps balanced    {} of {}", a.steps, task.max_steps());
        println!("  fitness           {}", a.fitness);
        if let Some(steps) = a.long_test_steps {
            println!("  long test         {steps} steps");
        }
        if let Some(score) = a.generalization {
            println!("  generalisation    {score} of 625");
        }
        println!("  solved            {}", a.solved);
    }
    Ok(())
}

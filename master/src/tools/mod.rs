//! The offline tools: `eval` of a genome on any registered task, `baseline` (a task's
//! classic controllers) and the genome helpers (here), the figures (`plot`), the results table (`table`),
//! network drawings (`draw`) and a running master's state (`status`).

pub mod defaults;
pub mod draw;
pub mod env_runs;
pub mod plot;
pub mod status;
pub mod table;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use eant_common::config::RunConfig;
use eant_common::genome::Genome;
use eant_common::registry::Registry;
use eant_common::tools::TaskTools;

/// Reads and validates a genome file.
pub fn load_genome(path: &Path) -> Result<Genome> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Genome::from_json(&text).with_context(|| format!("{}", path.display()))
}

/// Writes a tool's output to `path`, or to standard output for `-`.
pub fn write_output(path: &Path, text: &str) -> Result<()> {
    if path == Path::new("-") {
        print!("{text}");
        return Ok(());
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// The names of the registered tasks whose tools offer what `offers` asks (of the tools
/// and the task's preset), comma-separated: the list a tool's refusal of a task gives.
pub fn tasks_offering(
    registry: &Registry,
    offers: impl Fn(&dyn TaskTools, &RunConfig) -> bool,
) -> String {
    let names: Vec<&str> = registry
        .tasks()
        .filter(|t| {
            registry
                .tools(t.name())
                .is_ok_and(|tools| offers(tools, &t.preset_config()))
        })
        .map(|t| t.name())
        .collect();
    names.join(", ")
}

/// `eant-master baseline`: the classic controllers' scores on `task`'s pose set `set`
/// (None: the task's default), as text or JSON.
pub fn baseline(
    registry: &Registry,
    task: Option<&str>,
    set: Option<&str>,
    json: bool,
) -> Result<()> {
    let task = match task {
        Some(task) => task,
        None => registry.default_task().context("no task is registered")?,
    };
    let tools = registry.tools(task)?;
    match tools.baseline(set, json) {
        Some(text) => {
            print!("{}", text?);
            Ok(())
        }
        None => bail!(
            "task {task} has no baseline controllers (tasks with them: {})",
            tasks_offering(registry, |tools, _| tools.has_baseline())
        ),
    }
}

/// `eant-master eval`: a genome, and the task's settings to score it on: a config file's
/// (or the task's preset), with `KEY=VALUE` overrides of the task's own settings.
#[derive(Clone, Debug, clap::Args)]
pub struct EvalArgs {
    /// The genome file to evaluate.
    pub genome: PathBuf,
    /// The task to evaluate on, over the config file's (default: the config's task,
    /// or the registry's first).
    #[arg(long)]
    pub task: Option<String>,
    /// A run's settings (e.g. its config.toml), for its task's settings.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// One of the task's own settings, over the config's: e.g. fitness_set=extra2000
    /// (servo3) or cart_friction=true (the pole tasks). Repeatable.
    #[arg(long = "setting", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    /// Print the task's JSON record instead of its text.
    #[arg(long)]
    pub json: bool,
}

/// A TOML value as written on a command line: a bare word is a string.
fn setting_value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// The config `eval` scores on.
pub fn eval_config(registry: &Registry, args: &EvalArgs) -> Result<RunConfig> {
    let text = match &args.config {
        Some(path) => std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?,
        None => String::new(),
    };
    let mut config = registry.config_from_toml(&text, args.task.as_deref())?;
    let section = registry.get(&config.task)?.section();
    for setting in &args.settings {
        let Some((key, value)) = setting.split_once('=') else {
            bail!("--setting {setting:?}: expected KEY=VALUE, a key of the task's [{section}]");
        };
        config
            .sections
            .entry(section.to_string())
            .or_default()
            .insert(key.trim().to_string(), setting_value(value.trim()));
    }
    registry.check(&config).context("--setting")
}

/// `eant-master eval`: a genome's score on a task, as the task reports it.
pub fn eval(registry: &Registry, args: &EvalArgs) -> Result<()> {
    let genome = load_genome(&args.genome)?;
    let config = eval_config(registry, args)?;
    let evaluation = registry
        .report(&config)?
        .eval(&genome)
        .with_context(|| format!("{}", args.genome.display()))?;
    if args.json {
        println!("{}", evaluation.json);
    } else {
        print!("{} {}", args.genome.display(), evaluation.text);
    }
    Ok(())
}

//! Conversions between the wire types and the engine's. Everything that arrives is
//! checked: a malformed message becomes a `WireError` naming the field, never a panic,
//! and a genome's size is checked before anything else is done with it.

use eant_common::config::{CmaesConfig, EsConfig, RunConfig, Strategy};
use eant_common::exploit::{
    ExploitJob, ExploitSettings, RunResult, Solved, TestCounts, TracePoint,
};
use eant_common::genome::{Activation, Gene, Genome, GenomeError};
use eant_common::optim::{SearchState, Termination};
use eant_common::registry::{Registry, RegistryError, TaskWire};
use eant_common::task::{SuccessTest, Task};

use crate::v1;

/// Why a message could not be turned into the engine's types.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// A required field is absent.
    #[error("{field} is missing")]
    Missing {
        /// The field's name.
        field: &'static str,
    },
    /// A field holds a value the engine cannot take.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field's name.
        field: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// A genome has more genes than the receiver accepts (checked before anything else).
    #[error("the genome has {genes} genes, more than the cap of {cap}")]
    GenomeTooLarge {
        /// The genes the message holds.
        genes: usize,
        /// The most genes accepted.
        cap: usize,
    },
    /// A genome's genes break the encoding's rules.
    #[error("the genome breaks the encoding: {0}")]
    Genome(#[from] GenomeError),
}

fn invalid(field: &'static str, reason: impl Into<String>) -> WireError {
    WireError::Invalid {
        field,
        reason: reason.into(),
    }
}

fn activation_to_wire(a: Activation) -> v1::Activation {
    match a {
        Activation::Linear => v1::Activation::Linear,
        Activation::Tanh => v1::Activation::Tanh,
        Activation::Sigmoid => v1::Activation::Sigmoid,
    }
}

/// A task's wire form as the protocol's `TaskSpec`.
pub fn task_spec(wire: &TaskWire) -> v1::TaskSpec {
    v1::TaskSpec {
        name: wire.name.clone(),
        settings_version: wire.settings_version,
        settings: wire.settings.clone(),
    }
}

/// What a worker needs to build a config's task, as the protocol's `TaskSpec`.
pub fn task_to_wire(
    registry: &Registry,
    config: &RunConfig,
) -> Result<v1::TaskSpec, RegistryError> {
    Ok(task_spec(&registry.wire(config)?))
}

/// The task a master's `TaskSpec` names, built by this build's registration of it.
pub fn task_from_wire(
    registry: &Registry,
    spec: &v1::TaskSpec,
) -> Result<std::sync::Arc<dyn Task>, RegistryError> {
    registry
        .get(&spec.name)?
        .build_from_wire(spec.settings_version, &spec.settings)
}

/// A genome on the wire: its input and output counts and its genes in order.
pub fn genome_to_wire(genome: &Genome) -> v1::Genome {
    use v1::gene::Kind;
    let genes = genome
        .genes()
        .iter()
        .map(|gene| {
            let kind = match *gene {
                Gene::Neuron {
                    id,
                    inputs,
                    activation,
                    ..
                } => Kind::Neuron(v1::Neuron {
                    id,
                    inputs,
                    activation: activation_to_wire(activation).into(),
                }),
                Gene::Input { index, .. } => Kind::Input(v1::Input { index }),
                Gene::Bias { .. } => Kind::Bias(v1::Bias {}),
                Gene::Forward { source, .. } => Kind::Forward(v1::Jumper { source }),
                Gene::Recurrent { source, .. } => Kind::Recurrent(v1::Jumper { source }),
            };
            v1::Gene {
                kind: Some(kind),
                weight: gene.weight(),
            }
        })
        .collect();
    v1::Genome {
        inputs: genome.inputs() as u32,
        outputs: genome.outputs() as u32,
        genes,
    }
}

/// A genome from the wire: at most `max_genes` genes (checked first), then every rule
/// of the encoding.
pub fn genome_from_wire(genome: &v1::Genome, max_genes: usize) -> Result<Genome, WireError> {
    use v1::gene::Kind;
    if genome.genes.len() > max_genes {
        return Err(WireError::GenomeTooLarge {
            genes: genome.genes.len(),
            cap: max_genes,
        });
    }
    let genes = genome
        .genes
        .iter()
        .enumerate()
        .map(|(i, gene)| {
            let weight = gene.weight;
            Ok(match gene.kind.as_ref() {
                None => return Err(invalid("genome.genes", format!("gene {i} has no kind"))),
                Some(Kind::Neuron(n)) => {
                    let activation = match v1::Activation::try_from(n.activation) {
                        Ok(v1::Activation::Linear) => Activation::Linear,
                        Ok(v1::Activation::Tanh) => Activation::Tanh,
                        Ok(v1::Activation::Sigmoid) => Activation::Sigmoid,
                        _ => {
                            return Err(invalid(
                                "genome.genes",
                                format!(
                                    "gene {i} has activation {}, not one we know",
                                    n.activation
                                ),
                            ));
                        }
                    };
                    Gene::Neuron {
                        id: n.id,
                        inputs: n.inputs,
                        activation,
                        weight,
                    }
                }
                Some(Kind::Input(input)) => Gene::Input {
                    index: input.index,
                    weight,
                },
                Some(Kind::Bias(_)) => Gene::Bias { weight },
                Some(Kind::Forward(j)) => Gene::Forward {
                    source: j.source,
                    weight,
                },
                Some(Kind::Recurrent(j)) => Gene::Recurrent {
                    source: j.source,
                    weight,
                },
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Genome::new(
        genome.inputs as usize,
        genome.outputs as usize,
        genes,
    )?)
}

/// Exploitation settings on the wire; an unset CMA-ES population or child sigma0 is sent as 0.
pub fn settings_to_wire(s: &ExploitSettings) -> v1::ExploitSettings {
    v1::ExploitSettings {
        strategy: match s.strategy {
            Strategy::Cmaes => v1::Strategy::Cmaes,
            Strategy::Es => v1::Strategy::Es,
        }
        .into(),
        runs: s.runs as u32,
        cmaes: Some(v1::CmaesSettings {
            sigma0: s.cmaes.sigma0,
            max_fevals: s.cmaes.max_fevals,
            population: s.cmaes.population.unwrap_or(0) as u32,
            tol_fun: s.cmaes.tol_fun,
            tol_x: s.cmaes.tol_x,
            max_condition: s.cmaes.max_condition,
            child_sigma0: s.cmaes.child_sigma0.unwrap_or(0.0),
            fevals_per_weight: s.cmaes.fevals_per_weight,
            inherit_search: s.cmaes.inherit_search,
        }),
        es: Some(v1::EsSettings {
            sigma0: s.es.sigma0,
            population_factor: s.es.population_factor as u32,
            generations: s.es.generations,
            sigma_floor: s.es.sigma_floor,
        }),
        trace: s.trace,
    }
}

/// Exploitation settings from the wire, checked by the same rules as a config file.
pub fn settings_from_wire(s: &v1::ExploitSettings) -> Result<ExploitSettings, WireError> {
    let strategy = match v1::Strategy::try_from(s.strategy) {
        Ok(v1::Strategy::Cmaes) => Strategy::Cmaes,
        Ok(v1::Strategy::Es) => Strategy::Es,
        _ => {
            return Err(invalid(
                "settings.strategy",
                format!("{} is not a strategy", s.strategy),
            ));
        }
    };
    let cmaes = s.cmaes.as_ref().ok_or(WireError::Missing {
        field: "settings.cmaes",
    })?;
    let es = s.es.as_ref().ok_or(WireError::Missing {
        field: "settings.es",
    })?;
    let settings = ExploitSettings {
        strategy,
        runs: s.runs as usize,
        cmaes: CmaesConfig {
            sigma0: cmaes.sigma0,
            // Exactly 0.0 is "absent"; anything else (a negative or NaN too) is checked below.
            child_sigma0: (cmaes.child_sigma0 != 0.0).then_some(cmaes.child_sigma0),
            max_fevals: cmaes.max_fevals,
            fevals_per_weight: cmaes.fevals_per_weight,
            population: (cmaes.population != 0).then_some(cmaes.population as usize),
            tol_fun: cmaes.tol_fun,
            tol_x: cmaes.tol_x,
            max_condition: cmaes.max_condition,
            inherit_search: cmaes.inherit_search,
            // The master's alone: it shapes a child's start, which travels as Job.start.
            inherit_step_floor: false,
        },
        es: EsConfig {
            sigma0: es.sigma0,
            population_factor: es.population_factor as usize,
            generations: es.generations,
            sigma_floor: es.sigma_floor,
        },
        trace: s.trace,
    };
    let as_config = RunConfig {
        strategy: settings.strategy,
        runs_per_individual: settings.runs,
        cmaes: settings.cmaes.clone(),
        es: settings.es.clone(),
        ..RunConfig::default()
    };
    as_config
        .validate()
        .map_err(|e| invalid("settings", e.to_string()))?;
    Ok(settings)
}

const TERMINATIONS: [(Termination, v1::Termination); 10] = [
    (Termination::MaxFevals, v1::Termination::MaxFevals),
    (Termination::MaxIterations, v1::Termination::MaxIterations),
    (Termination::TargetF, v1::Termination::TargetF),
    (Termination::TolFun, v1::Termination::TolFun),
    (Termination::TolX, v1::Termination::TolX),
    (Termination::SigmaCollapse, v1::Termination::SigmaCollapse),
    (Termination::ConditionCov, v1::Termination::ConditionCov),
    (Termination::NoEffectAxis, v1::Termination::NoEffectAxis),
    (Termination::NoEffectCoord, v1::Termination::NoEffectCoord),
    (Termination::Solved, v1::Termination::Solved),
];

/// A run's result on the wire, with its termination, success tests and trace.
pub fn result_to_wire(r: &RunResult) -> v1::RunResult {
    let termination = TERMINATIONS
        .iter()
        .find(|(t, _)| *t == r.termination)
        .map(|(_, w)| *w)
        .expect("every termination has a wire value");
    v1::RunResult {
        run: r.run,
        weights: r.weights.clone(),
        error: r.error,
        fevals: r.fevals,
        iterations: r.iterations,
        termination: termination.into(),
        lambda: r.lambda,
        solved: r.solved.map(|s| v1::Solved {
            iteration: s.iteration,
            index: s.index,
            test: s.test.map(|t| v1::SuccessTest {
                long_test_steps: t.long_test_steps,
                generalization: t.generalization,
                passed: t.passed,
                steps: t.steps,
            }),
        }),
        long_tests: r.tests.long,
        generalization_tests: r.tests.generalization,
        test_steps: r.tests.steps,
        best_iteration: r.best_iteration,
        best_index: r.best_index,
        trace: r
            .trace
            .iter()
            .map(|p| v1::TracePoint {
                fevals: p.fevals,
                error: p.error,
                weights: p.weights.clone(),
            })
            .collect(),
        search: r.search.as_ref().map(search_to_wire),
    }
}

fn search_to_wire(s: &SearchState) -> v1::SearchState {
    v1::SearchState {
        sigma: s.sigma,
        covariance: s.covariance.clone(),
    }
}

/// A search distribution from the wire, checked against the `n` weights it is for.
fn search_from_wire(
    s: &v1::SearchState,
    n: usize,
    field: &'static str,
) -> Result<SearchState, WireError> {
    let state = SearchState {
        sigma: s.sigma,
        covariance: s.covariance.clone(),
    };
    state.check(n).map_err(|reason| invalid(field, reason))?;
    Ok(state)
}

/// A run's result from the wire. Only the shape is checked here; whether its weights fit
/// the job and its error is true is the master's verification.
pub fn result_from_wire(r: &v1::RunResult) -> Result<RunResult, WireError> {
    let termination = TERMINATIONS
        .iter()
        .find(|(_, w)| *w as i32 == r.termination)
        .map(|(t, _)| *t)
        .ok_or_else(|| {
            invalid(
                "result.termination",
                format!("{} is not a reason", r.termination),
            )
        })?;
    let solved = r.solved.as_ref().map(|s| Solved {
        iteration: s.iteration,
        index: s.index,
        test: s.test.map(|t| SuccessTest {
            long_test_steps: t.long_test_steps,
            generalization: t.generalization,
            passed: t.passed,
            steps: t.steps,
        }),
    });
    if solved.is_some() != (termination == Termination::Solved) {
        return Err(invalid(
            "result.solved",
            "a solved run, and only a solved run, ends with termination SOLVED",
        ));
    }
    if let Some(s) = &solved {
        if s.test.is_some_and(|t| !t.passed) {
            return Err(invalid(
                "result.solved.test",
                "the solving test did not pass",
            ));
        }
        if s.index >= r.lambda.max(1) {
            return Err(invalid(
                "result.solved.index",
                format!("candidate {} of an iteration of {}", s.index, r.lambda),
            ));
        }
    }
    if r.fevals == 0 {
        return Err(invalid(
            "result.fevals",
            "a run evaluates at least its start",
        ));
    }
    Ok(RunResult {
        run: r.run,
        weights: r.weights.clone(),
        error: r.error,
        fevals: r.fevals,
        iterations: r.iterations,
        termination,
        lambda: r.lambda,
        solved,
        tests: TestCounts {
            long: r.long_tests,
            generalization: r.generalization_tests,
            steps: r.test_steps,
        },
        best_iteration: r.best_iteration,
        best_index: r.best_index,
        trace: r
            .trace
            .iter()
            .map(|p| TracePoint {
                fevals: p.fevals,
                error: p.error,
                weights: p.weights.clone(),
            })
            .collect(),
        search: r
            .search
            .as_ref()
            .map(|s| search_from_wire(s, r.weights.len(), "result.search"))
            .transpose()?,
    })
}

/// A job on the wire: the engine's job plus its dispatch identity.
pub fn job_to_wire(job_id: u64, attempt: u32, job: &ExploitJob) -> v1::Job {
    v1::Job {
        job_id,
        attempt,
        generation: job.generation,
        individual_id: job.individual,
        genome: Some(genome_to_wire(&job.genome)),
        settings: Some(settings_to_wire(&job.settings)),
        seed: job.run_seed,
        parent_id: job.parent,
        start: job.start.as_ref().map(search_to_wire),
    }
}

/// A job from the wire, checked; with its job id and attempt.
pub fn job_from_wire(job: &v1::Job, max_genes: usize) -> Result<(u64, u32, ExploitJob), WireError> {
    let genome = job.genome.as_ref().ok_or(WireError::Missing {
        field: "job.genome",
    })?;
    let settings = job.settings.as_ref().ok_or(WireError::Missing {
        field: "job.settings",
    })?;
    let genome = genome_from_wire(genome, max_genes)?;
    let start = job
        .start
        .as_ref()
        .map(|s| search_from_wire(s, genome.weight_count(), "job.start"))
        .transpose()?;
    let exploit = ExploitJob {
        generation: job.generation,
        individual: job.individual_id,
        parent: job.parent_id,
        genome,
        settings: settings_from_wire(settings)?,
        run_seed: job.seed,
        start,
    };
    Ok((job.job_id, job.attempt, exploit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use eant_common::genome::MAX_GENES;

    /// A genome with every kind of gene: an MLP with biases, mutated until it also has
    /// forward and recurrent jumpers.
    fn sample_genome() -> Genome {
        use eant_common::genome::MutationSettings;
        use rand::SeedableRng;
        let settings = MutationSettings {
            add_recurrent_jumper: true,
            ..MutationSettings::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut genome = Genome::one_hidden_layer(4, 3, 2).unwrap();
        for _ in 0..50 {
            let has = |f: fn(&Gene) -> bool| genome.genes().iter().any(f);
            if has(|g| matches!(g, Gene::Forward { .. }))
                && has(|g| matches!(g, Gene::Recurrent { .. }))
            {
                return genome;
            }
            genome = genome.mutate(1.0, &settings, &mut rng).unwrap().0;
        }
        panic!("no jumpers after 50 mutations");
    }

    #[test]
    fn jobs_and_results_round_trip() {
        let job = ExploitJob {
            generation: 3,
            individual: 17,
            parent: None,
            genome: sample_genome(),
            settings: ExploitSettings::from_config(&RunConfig {
                strategy: Strategy::Es,
                ..RunConfig::default()
            }),
            run_seed: 99,
            start: None,
        };
        let wire = job_to_wire(5, 2, &job);
        assert_eq!(
            job_from_wire(&wire, MAX_GENES).unwrap(),
            (5, 2, job.clone())
        );
        // The optional CMA-ES keys cross too, set and unset.
        let mut tuned = job;
        tuned.parent = Some(4);
        tuned.settings.cmaes.child_sigma0 = Some(0.01);
        tuned.settings.cmaes.fevals_per_weight = 300;
        tuned.settings.trace = true;
        tuned.settings.strategy = Strategy::Cmaes;
        tuned.settings.cmaes.inherit_search = true;
        let n = tuned.genome.weight_count();
        let mut start = SearchState::isotropic(n, 0.003);
        start.covariance[1] = -0.25;
        tuned.start = Some(start);
        let wire = job_to_wire(6, 0, &tuned);
        assert_eq!(
            job_from_wire(&wire, MAX_GENES).unwrap(),
            (6, 0, tuned.clone())
        );
        // A start that does not fit the genome is named.
        let mut short = wire.clone();
        short.start.as_mut().unwrap().covariance.pop();
        let err = job_from_wire(&short, MAX_GENES).unwrap_err().to_string();
        assert!(err.contains("job.start"), "{err}");
        for (termination, _) in TERMINATIONS {
            let solved = (termination == Termination::Solved).then_some(Solved {
                iteration: 700,
                index: 13,
                test: Some(SuccessTest {
                    long_test_steps: 100_000,
                    generalization: Some(251),
                    passed: true,
                    steps: 725_000,
                }),
            });
            let result = RunResult {
                run: 2,
                weights: vec![0.25, -1.5, f64::MIN_POSITIVE],
                error: 191.3,
                fevals: 10_000,
                iterations: 700,
                termination,
                lambda: 14,
                solved,
                tests: TestCounts {
                    long: 9,
                    generalization: 2,
                    steps: 1_234_567,
                },
                best_iteration: 700,
                best_index: 13,
                trace: vec![
                    TracePoint {
                        fevals: 1,
                        error: 300.5,
                        weights: vec![0.0, -1.0, 2.0],
                    },
                    TracePoint {
                        fevals: 10_000,
                        error: 191.3,
                        weights: vec![0.25, -1.5, f64::MIN_POSITIVE],
                    },
                ],
                search: Some(SearchState {
                    sigma: 0.5,
                    covariance: vec![1.0, 0.5, 2.0, 0.0, 0.1, 3.0],
                }),
            };
            assert_eq!(result_from_wire(&result_to_wire(&result)).unwrap(), result);
            let mut wire = result_to_wire(&result);
            wire.search.as_mut().unwrap().sigma = f64::NAN;
            let err = result_from_wire(&wire).unwrap_err().to_string();
            assert!(err.contains("result.search"), "{err}");
        }
    }

    #[test]
    fn a_solved_claim_must_be_consistent() {
        let solved = v1::RunResult {
            run: 0,
            weights: vec![1.0],
            error: 0.0,
            // The start, 3 iterations of 10, then candidates 0..=9 of iteration 4.
            fevals: 41,
            iterations: 4,
            termination: v1::Termination::Solved as i32,
            lambda: 10,
            solved: Some(v1::Solved {
                iteration: 4,
                index: 9,
                test: None,
            }),
            long_tests: 0,
            generalization_tests: 0,
            trace: Vec::new(),
            best_iteration: 4,
            best_index: 9,
            test_steps: 0,
            search: None,
        };
        assert!(result_from_wire(&solved).is_ok());
        let said = |r: v1::RunResult| result_from_wire(&r).unwrap_err().to_string();
        let unsolved_termination = v1::RunResult {
            termination: v1::Termination::TolFun as i32,
            ..solved.clone()
        };
        assert!(said(unsolved_termination).contains("result.solved"));
        let no_claim = v1::RunResult {
            solved: None,
            ..solved.clone()
        };
        assert!(said(no_claim).contains("result.solved"));
        let past_the_iteration = v1::RunResult {
            solved: Some(v1::Solved {
                iteration: 4,
                index: 10,
                test: None,
            }),
            ..solved.clone()
        };
        assert!(said(past_the_iteration).contains("result.solved.index"));
        let failed_test = v1::RunResult {
            solved: Some(v1::Solved {
                iteration: 4,
                index: 0,
                test: Some(v1::SuccessTest {
                    long_test_steps: 512,
                    generalization: None,
                    passed: false,
                    steps: 0,
                }),
            }),
            ..solved.clone()
        };
        assert!(said(failed_test).contains("result.solved.test"));
        let nothing = v1::RunResult {
            fevals: 0,
            ..solved
        };
        assert!(said(nothing).contains("result.fevals"));
    }

    #[test]
    fn malformed_messages_are_errors_naming_the_field() {
        let good = job_to_wire(
            1,
            0,
            &ExploitJob {
                generation: 0,
                individual: 0,
                parent: None,
                genome: sample_genome(),
                settings: ExploitSettings::from_config(&RunConfig::default()),
                run_seed: 1,
                start: None,
            },
        );
        let said = |job: v1::Job| job_from_wire(&job, MAX_GENES).unwrap_err().to_string();
        assert!(
            said(v1::Job {
                genome: None,
                ..good.clone()
            })
            .contains("job.genome is missing")
        );
        let mut big = good.clone();
        let cap = big.genome.as_ref().unwrap().genes.len() - 1;
        let err = job_from_wire(&big, cap).unwrap_err().to_string();
        assert!(err.contains("more than the cap"), "{err}");
        big.genome.as_mut().unwrap().genes[0].kind = None;
        assert!(said(big).contains("gene 0 has no kind"));
        let mut broken = good.clone();
        broken.genome.as_mut().unwrap().genes.pop();
        assert!(said(broken).contains("breaks the encoding"));
        let mut strategy = good.clone();
        strategy.settings.as_mut().unwrap().strategy = 7;
        assert!(said(strategy).contains("settings.strategy"));
        let mut runs = good.clone();
        runs.settings.as_mut().unwrap().runs = 0;
        assert!(said(runs).contains("runs_per_individual"));
        let mut child_sigma = good.clone();
        child_sigma
            .settings
            .as_mut()
            .unwrap()
            .cmaes
            .as_mut()
            .unwrap()
            .child_sigma0 = -0.01;
        assert!(said(child_sigma).contains("cmaes.child_sigma0"));
        let mut sigma = good;
        sigma
            .settings
            .as_mut()
            .unwrap()
            .cmaes
            .as_mut()
            .unwrap()
            .sigma0 = f64::NAN;
        assert!(said(sigma).contains("cmaes.sigma0"));
        let bad_reason = v1::RunResult {
            termination: 42,
            ..Default::default()
        };
        assert!(
            result_from_wire(&bad_reason)
                .unwrap_err()
                .to_string()
                .contains("result.termination")
        );
    }
}

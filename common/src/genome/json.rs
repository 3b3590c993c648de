//! The JSON format `eant-genome/1`: strict (unknown fields, unknown formats and
//! inconsistent counts are errors) and exact (weights round-trip bit for bit).

use serde::{Deserialize, Serialize};

use super::{Activation, Gene, Genome, GenomeError, NeuronId};

/// The format tag every genome document carries.
pub const FORMAT: &str = "eant-genome/1";

/// Why a JSON document is not a genome.
#[derive(Debug, thiserror::Error)]
pub enum JsonError {
    /// The text is not JSON, or not of the document's shape (unknown or missing fields,
    /// wrong types).
    #[error("not valid genome JSON: {0}")]
    Syntax(#[from] serde_json::Error),
    /// The document has no format tag.
    #[error("the document has no \"format\" field; expected \"{FORMAT}\"")]
    MissingFormat,
    /// The document's format tag is not [`FORMAT`].
    #[error("unknown genome format \"{found}\"; this build reads \"{FORMAT}\"")]
    UnknownFormat {
        /// The tag found (a tag that is not a string, as its JSON text).
        found: String,
    },
    /// A gene names no kind or more than one, or lacks its weight (or a bias has both).
    #[error("gene {gene}: {problem}")]
    Gene {
        /// The gene's index in the document, from 0.
        gene: usize,
        /// What is wrong with it.
        problem: String,
    },
    /// The genes break a rule of the encoding (too many genes among them).
    #[error("invalid genome: {0}")]
    Invalid(#[from] GenomeError),
}

#[derive(Deserialize)]
struct Header {
    format: Option<serde_json::Value>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GenomeDoc {
    format: String,
    inputs: usize,
    outputs: usize,
    genes: Vec<GeneDoc>,
}

#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct GeneDoc {
    #[serde(skip_serializing_if = "Option::is_none")]
    neuron: Option<NeuronDoc>,
    #[serde(skip_serializing_if = "Option::is_none")]
    input: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bias: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    forward: Option<NeuronId>,
    #[serde(skip_serializing_if = "Option::is_none")]
    recurrent: Option<NeuronId>,
    #[serde(skip_serializing_if = "Option::is_none")]
    weight: Option<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NeuronDoc {
    id: NeuronId,
    inputs: u32,
    activation: Activation,
}

impl GeneDoc {
    fn from_gene(gene: &Gene) -> Self {
        match *gene {
            Gene::Neuron {
                id,
                inputs,
                activation,
                weight,
            } => GeneDoc {
                neuron: Some(NeuronDoc {
                    id,
                    inputs,
                    activation,
                }),
                weight: Some(weight),
                ..Default::default()
            },
            Gene::Input { index, weight } => GeneDoc {
                input: Some(index),
                weight: Some(weight),
                ..Default::default()
            },
            Gene::Bias { weight } => GeneDoc {
                bias: Some(weight),
                ..Default::default()
            },
            Gene::Forward { source, weight } => GeneDoc {
                forward: Some(source),
                weight: Some(weight),
                ..Default::default()
            },
            Gene::Recurrent { source, weight } => GeneDoc {
                recurrent: Some(source),
                weight: Some(weight),
                ..Default::default()
            },
        }
    }

    fn into_gene(self, gene: usize) -> Result<Gene, JsonError> {
        let problem = |problem: String| JsonError::Gene { gene, problem };
        let kinds = [
            ("neuron", self.neuron.is_some()),
            ("input", self.input.is_some()),
            ("bias", self.bias.is_some()),
            ("forward", self.forward.is_some()),
            ("recurrent", self.recurrent.is_some()),
        ];
        let present: Vec<&str> = kinds.iter().filter(|k| k.1).map(|k| k.0).collect();
        if present.len() != 1 {
            return Err(problem(format!(
                "a gene names exactly one kind of neuron, input, bias, forward, recurrent; found {}",
                if present.is_empty() {
                    "none".to_string()
                } else {
                    present.join(" and ")
                }
            )));
        }
        if let Some(weight) = self.bias {
            if self.weight.is_some() {
                return Err(problem(
                    "a bias gene carries its weight as \"bias\"; \"weight\" is not allowed".into(),
                ));
            }
            return Ok(Gene::Bias { weight });
        }
        let weight = self
            .weight
            .ok_or_else(|| problem(format!("the {} gene has no \"weight\"", present[0])))?;
        Ok(if let Some(n) = self.neuron {
            Gene::Neuron {
                id: n.id,
                inputs: n.inputs,
                activation: n.activation,
                weight,
            }
        } else if let Some(index) = self.input {
            Gene::Input { index, weight }
        } else if let Some(source) = self.forward {
            Gene::Forward { source, weight }
        } else if let Some(source) = self.recurrent {
            Gene::Recurrent { source, weight }
        } else {
            return Err(problem("no gene kind".into()));
        })
    }
}

impl Genome {
    /// Parses and validates a genome document.
    pub fn from_json(text: &str) -> Result<Genome, JsonError> {
        // The tag is checked first, so that a document of another format is reported as
        // such rather than by whichever of its fields this format lacks.
        let header: Header = serde_json::from_str(text)?;
        match header.format {
            None => return Err(JsonError::MissingFormat),
            Some(serde_json::Value::String(s)) if s == FORMAT => {}
            Some(other) => {
                let found = match other {
                    serde_json::Value::String(s) => s,
                    v => v.to_string(),
                };
                return Err(JsonError::UnknownFormat { found });
            }
        }
        let doc: GenomeDoc = serde_json::from_str(text)?;
        if doc.genes.len() > super::MAX_GENES {
            return Err(GenomeError::TooManyGenes {
                count: doc.genes.len(),
                max: super::MAX_GENES,
            }
            .into());
        }
        let genes = doc
            .genes
            .into_iter()
            .enumerate()
            .map(|(i, g)| g.into_gene(i))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Genome::new(doc.inputs, doc.outputs, genes)?)
    }

    /// The genome as a document, one gene per line.
    pub fn to_json(&self) -> String {
        let mut out = format!(
            "{{\n  \"format\": \"{FORMAT}\",\n  \"inputs\": {},\n  \"outputs\": {},\n  \"genes\": [",
            self.inputs, self.outputs
        );
        for (i, gene) in self.genes.iter().enumerate() {
            out.push_str(if i == 0 { "\n    " } else { ",\n    " });
            // Plain structs of numbers and fixed strings always serialise.
            let line = serde_json::to_string(&GeneDoc::from_gene(gene))
                .expect("a gene document always serialises");
            out.push_str(&line);
        }
        out.push_str("\n  ]\n}\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::genome::Rule;

    const EXAMPLE: &str = r#"{ "format": "eant-genome/1", "inputs": 5, "outputs": 1,
      "genes": [
        {"neuron": {"id": 0, "inputs": 3, "activation": "linear"}, "weight": 1.0},
        {"input": 0, "weight": 0.25},
        {"forward": 3, "weight": -0.5},
        {"neuron": {"id": 3, "inputs": 2, "activation": "tanh"}, "weight": 0.7},
        {"input": 4, "weight": 1.5},
        {"bias": 0.1}
      ] }"#;

    fn parse_err(text: &str) -> JsonError {
        Genome::from_json(text).expect_err("document must be refused")
    }

    fn rule_of(err: JsonError) -> Rule {
        match err {
            JsonError::Invalid(e) => e.rule(),
            other => panic!("expected a rule violation, got {other}"),
        }
    }

    #[test]
    fn design_example_parses_and_round_trips() {
        let g = Genome::from_json(EXAMPLE).unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(
            g.genes()[2],
            Gene::Forward {
                source: 3,
                weight: -0.5
            }
        );
        assert_eq!(g.genes()[5], Gene::Bias { weight: 0.1 });
        let again = Genome::from_json(&g.to_json()).unwrap();
        assert_eq!(again, g);
    }

    #[test]
    fn weights_round_trip_bit_for_bit() {
        let mut g = Genome::minimal(3, 1).unwrap();
        let awkward = [0.1 + 0.2, -1.0 / 3.0, 5e-324];
        g.set_weights(&awkward).unwrap();
        let back = Genome::from_json(&g.to_json()).unwrap();
        let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(back.weights()), bits(awkward.to_vec()));
    }

    #[test]
    fn truncated_document_is_a_syntax_error() {
        let cut = &EXAMPLE[..EXAMPLE.len() / 2];
        assert!(matches!(parse_err(cut), JsonError::Syntax(_)));
    }

    #[test]
    fn wrong_or_missing_format_tag_is_refused() {
        let other = EXAMPLE.replace("eant-genome/1", "eant-genome/2");
        let err = parse_err(&other);
        assert!(matches!(&err, JsonError::UnknownFormat { found } if found == "eant-genome/2"));
        assert!(err.to_string().contains("eant-genome/2"));
        let none = EXAMPLE.replace("\"format\": \"eant-genome/1\",", "");
        assert!(matches!(parse_err(&none), JsonError::MissingFormat));
    }

    #[test]
    fn unknown_fields_are_refused_at_every_level() {
        for doc in [
            EXAMPLE.replace("\"outputs\": 1,", "\"outputs\": 1, \"extra\": 2,"),
            EXAMPLE.replace("{\"bias\": 0.1}", "{\"bias\": 0.1, \"colour\": 1}"),
            EXAMPLE.replace(
                "\"activation\": \"tanh\"",
                "\"activation\": \"tanh\", \"x\": 1",
            ),
        ] {
            let err = parse_err(&doc);
            assert!(err.to_string().contains("unknown field"), "{err}");
        }
    }

    #[test]
    fn unknown_activation_is_refused() {
        let doc = EXAMPLE.replace("\"tanh\"", "\"relu\"");
        assert!(parse_err(&doc).to_string().contains("relu"));
    }

    #[test]
    fn a_gene_must_name_exactly_one_kind_and_its_weight() {
        let two = EXAMPLE.replace("{\"input\": 4,", "{\"input\": 4, \"forward\": 3,");
        let err = parse_err(&two);
        assert!(matches!(err, JsonError::Gene { gene: 4, .. }), "{err}");
        assert!(err.to_string().contains("input and forward"));
        let none = EXAMPLE.replace("{\"input\": 4, \"weight\": 1.5}", "{\"weight\": 1.5}");
        assert!(matches!(parse_err(&none), JsonError::Gene { gene: 4, .. }));
        let no_weight = EXAMPLE.replace("{\"input\": 4, \"weight\": 1.5}", "{\"input\": 4}");
        let err = parse_err(&no_weight);
        assert!(
            err.to_string()
                .contains("gene 4: the input gene has no \"weight\"")
        );
        let bias_weight = EXAMPLE.replace("{\"bias\": 0.1}", "{\"bias\": 0.1, \"weight\": 1}");
        assert!(matches!(
            parse_err(&bias_weight),
            JsonError::Gene { gene: 5, .. }
        ));
    }

    #[test]
    fn jumper_to_a_missing_neuron_is_refused() {
        let doc = EXAMPLE.replace("{\"forward\": 3,", "{\"forward\": 9,");
        let err = parse_err(&doc);
        assert!(err.to_string().contains("gene 2"), "{err}");
        assert_eq!(rule_of(err), Rule::SourceExists);
    }

    #[test]
    fn neuron_with_too_few_children_is_refused() {
        let doc = EXAMPLE.replace("\"id\": 3, \"inputs\": 2", "\"id\": 3, \"inputs\": 3");
        let err = parse_err(&doc);
        assert!(err.to_string().contains("gene 3"), "{err}");
        assert_eq!(rule_of(err), Rule::ChildCount);
    }

    #[test]
    fn wrong_counts_are_refused() {
        let doc = EXAMPLE.replace("\"outputs\": 1", "\"outputs\": 3");
        assert_eq!(rule_of(parse_err(&doc)), Rule::OutputCount);
        let doc = EXAMPLE.replace("\"inputs\": 5", "\"inputs\": 4");
        assert_eq!(rule_of(parse_err(&doc)), Rule::InputInRange);
        let doc = EXAMPLE.replace("\"inputs\": 5", "\"inputs\": -1");
        assert!(matches!(parse_err(&doc), JsonError::Syntax(_)));
    }

    #[test]
    fn nan_and_overflowing_weights_are_refused() {
        for bad in ["NaN", "\"NaN\"", "1e999", "null"] {
            let doc = EXAMPLE.replace("\"weight\": 0.25", &format!("\"weight\": {bad}"));
            let err = parse_err(&doc);
            assert!(
                matches!(err, JsonError::Syntax(_) | JsonError::Gene { .. }),
                "{bad}: {err}"
            );
        }
    }
}

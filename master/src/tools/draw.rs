//! A genome's network drawn (`eant-master show`, and the dashboard's champion): the
//! inputs and the bias on the left, hidden neurons in layers by their longest path from
//! the inputs, the outputs on the right. Tree connections, forward jumpers and recurrent
//! jumpers are styled apart; an edge's colour is its weight's sign and its width the
//! weight's size. As SVG (self-contained, no script) or as Graphviz DOT.

use std::collections::BTreeMap;
use std::fmt::Write;

use eant_common::genome::{Activation, Gene, Genome, NeuronId};

/// What a node of the drawing stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeKind {
    /// Network input `index`.
    Input(u32),
    /// The constant 1 that bias genes scale.
    Bias,
    /// A neuron that is no output.
    Hidden,
    /// Output `o`.
    Output(usize),
}

/// How a connection reaches its neuron.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeKind {
    /// A child subtree: an input, a bias or a neuron below it in the genome.
    Direct,
    /// A forward jumper: a deeper neuron's value at this step.
    Forward,
    /// A recurrent jumper: a neuron's value at the previous step.
    Recurrent,
}

impl EdgeKind {
    fn name(self) -> &'static str {
        match self {
            EdgeKind::Direct => "direct",
            EdgeKind::Forward => "forward",
            EdgeKind::Recurrent => "recurrent",
        }
    }
}

/// One node, placed in a column (layer) and a row.
#[derive(Clone, Debug)]
pub struct Node {
    /// A stable name: `x3` (input 3), `bias`, `n7` (neuron id 7).
    pub key: String,
    /// What it stands for.
    pub kind: NodeKind,
    /// A neuron's transfer function.
    pub activation: Option<Activation>,
    /// Its layer: 0 for inputs and the bias, the last for outputs.
    pub column: usize,
    /// Its place in the layer, from the top.
    pub row: usize,
}

/// One weighted connection: one optimisable weight of the genome.
#[derive(Clone, Debug)]
pub struct Edge {
    /// The node read.
    pub from: usize,
    /// The neuron fed.
    pub to: usize,
    /// The weight on the value read.
    pub weight: f64,
    /// How it is connected.
    pub kind: EdgeKind,
}

/// A network laid out for drawing.
#[derive(Clone, Debug)]
pub struct Drawing {
    /// Inputs, bias, hidden neurons and outputs.
    pub nodes: Vec<Node>,
    /// One per non-output gene, in genome order.
    pub edges: Vec<Edge>,
    /// Layers, inputs and outputs included.
    pub columns: usize,
}

const COLUMN_GAP: f64 = 150.0;
const ROW_GAP: f64 = 40.0;
const RADIUS: f64 = 13.0;
const MARGIN: f64 = 50.0;
const LEGEND: f64 = 56.0;
const MIN_WIDTH: f64 = 600.0;

impl Drawing {
    /// Lays out `genome`: every gene but the outputs' own becomes an edge.
    pub fn of(genome: &Genome) -> Self {
        let genes = genome.genes();
        let layout = genome.layout();
        // Each neuron's layer: one past the deepest source it reads at this step. Every
        // such source lies deeper in the genome's tree, so deepest-first visits them first.
        let mut by_depth: Vec<usize> = genome.neuron_indices().collect();
        by_depth.sort_by_key(|&g| std::cmp::Reverse(layout.depth(g)));
        let mut level = vec![0usize; genes.len()];
        for &g in &by_depth {
            let mut deepest = 0;
            for child in layout.children(g) {
                let source = match genes[child] {
                    Gene::Neuron { .. } => level[child],
                    Gene::Forward { source, .. } => layout.index_of(source).map_or(0, |s| level[s]),
                    _ => 0,
                };
                deepest = deepest.max(source);
            }
            level[g] = deepest + 1;
        }
        let roots = layout.roots();
        let last = roots.iter().map(|&r| level[r]).max().unwrap_or(1).max(1);

        let mut nodes = Vec::new();
        let mut rows = vec![0usize; last + 1];
        let mut place = |nodes: &mut Vec<Node>, key, kind, activation, column: usize| {
            nodes.push(Node {
                key,
                kind,
                activation,
                column,
                row: rows[column],
            });
            rows[column] += 1;
            nodes.len() - 1
        };
        let mut inputs: BTreeMap<u32, usize> = BTreeMap::new();
        let uses_bias = genes.iter().any(|g| matches!(g, Gene::Bias { .. }));
        for index in 0..genome.inputs() as u32 {
            let node = place(
                &mut nodes,
                format!("x{index}"),
                NodeKind::Input(index),
                None,
                0,
            );
            inputs.insert(index, node);
        }
        let bias = uses_bias.then(|| place(&mut nodes, "bias".into(), NodeKind::Bias, None, 0));
        let mut neurons: BTreeMap<NeuronId, usize> = BTreeMap::new();
        // Outputs in output order, then hidden neurons by layer in genome order.
        for (o, &root) in roots.iter().enumerate() {
            if let Gene::Neuron { id, activation, .. } = genes[root] {
                let node = place(
                    &mut nodes,
                    format!("n{id}"),
                    NodeKind::Output(o),
                    Some(activation),
                    last,
                );
                neurons.insert(id, node);
            }
        }
        for column in 1..last {
            for g in genome.neuron_indices() {
                if let Gene::Neuron { id, activation, .. } = genes[g]
                    && level[g] == column
                    && layout.parent(g).is_some()
                {
                    let node = place(
                        &mut nodes,
                        format!("n{id}"),
                        NodeKind::Hidden,
                        Some(activation),
                        column,
                    );
                    neurons.insert(id, node);
                }
            }
        }
        let neuron = |id: NeuronId| neurons[&id];
        let mut edges = Vec::with_capacity(genome.weight_count());
        for (g, gene) in genes.iter().enumerate() {
            let Some(parent) = layout.parent(g) else {
                continue;
            };
            let Some(to) = genes[parent].neuron_id().map(neuron) else {
                continue;
            };
            let (from, kind) = match *gene {
                Gene::Neuron { id, .. } => (neuron(id), EdgeKind::Direct),
                Gene::Input { index, .. } => (inputs[&index], EdgeKind::Direct),
                Gene::Bias { .. } => (bias.expect("a bias gene has its node"), EdgeKind::Direct),
                Gene::Forward { source, .. } => (neuron(source), EdgeKind::Forward),
                Gene::Recurrent { source, .. } => (neuron(source), EdgeKind::Recurrent),
            };
            edges.push(Edge {
                from,
                to,
                weight: gene.weight(),
                kind,
            });
        }
        Drawing {
            nodes,
            edges,
            columns: last + 1,
        }
    }

    fn label(node: &Node) -> String {
        match node.kind {
            NodeKind::Input(i) => format!("in {i}"),
            NodeKind::Bias => "1".into(),
            NodeKind::Hidden => node.key.clone(),
            NodeKind::Output(o) => format!("out {o}"),
        }
    }

    fn class(node: &Node) -> &'static str {
        match node.kind {
            NodeKind::Input(_) => "input",
            NodeKind::Bias => "bias",
            NodeKind::Hidden => "hidden",
            NodeKind::Output(_) => "output",
        }
    }

    fn largest_weight(&self) -> f64 {
        self.edges
            .iter()
            .map(|e| e.weight.abs())
            .fold(0.0, f64::max)
    }

    /// A width from 0.6 to 4 by the weight's size against the largest.
    fn width(weight: f64, largest: f64) -> f64 {
        if largest > 0.0 {
            0.6 + 3.4 * weight.abs() / largest
        } else {
            0.6
        }
    }

    fn colour(weight: f64) -> &'static str {
        if weight > 0.0 {
            "#1f5fbf"
        } else if weight < 0.0 {
            "#c62828"
        } else {
            "#9e9e9e"
        }
    }

    fn sign(weight: f64) -> &'static str {
        if weight > 0.0 {
            "positive"
        } else if weight < 0.0 {
            "negative"
        } else {
            "zero"
        }
    }

    fn fill(node: &Node) -> &'static str {
        match node.kind {
            NodeKind::Input(_) | NodeKind::Bias => "#eeeeee",
            NodeKind::Hidden => "#fff3c4",
            NodeKind::Output(_) => "#d7ecd9",
        }
    }

    /// Each node's centre, in node order: layers left to right, each centred on the
    /// tallest one, the whole centred when the legend makes the drawing wider.
    fn positions(&self) -> Vec<(f64, f64)> {
        let mut in_column = vec![0usize; self.columns];
        for node in &self.nodes {
            in_column[node.column] += 1;
        }
        let tallest = in_column.iter().copied().max().unwrap_or(1);
        let natural = 2.0 * MARGIN + (self.columns - 1) as f64 * COLUMN_GAP;
        let shift = (MIN_WIDTH - natural).max(0.0) / 2.0;
        self.nodes
            .iter()
            .map(|node| {
                let offset = (tallest - in_column[node.column]) as f64 * ROW_GAP / 2.0;
                (
                    shift + MARGIN + node.column as f64 * COLUMN_GAP,
                    MARGIN + offset + node.row as f64 * ROW_GAP,
                )
            })
            .collect()
    }

    fn tallest(&self) -> usize {
        (0..self.columns)
            .map(|c| self.nodes.iter().filter(|n| n.column == c).count())
            .max()
            .unwrap_or(1)
    }

    /// The drawing as a standalone SVG document. Nodes carry `data-node`, edges
    /// `data-from`, `data-to`, `data-weight` and classes by kind and sign, so that a page
    /// or a test can read what is drawn.
    pub fn svg(&self) -> String {
        // Wide enough for the legend's one row.
        let width = (2.0 * MARGIN + (self.columns - 1) as f64 * COLUMN_GAP).max(MIN_WIDTH);
        let height = 2.0 * MARGIN + (self.tallest() - 1) as f64 * ROW_GAP + LEGEND;
        let positions = self.positions();
        let largest = self.largest_weight();
        let mut svg = String::new();
        let _ = writeln!(
            svg,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"network\" width=\"{width:.0}\" \
             height=\"{height:.0}\" viewBox=\"0 0 {width:.0} {height:.0}\" \
             font-family=\"sans-serif\" font-size=\"10\">"
        );
        let _ = writeln!(
            svg,
            "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n<g class=\"edges\" fill=\"none\">"
        );
        for edge in &self.edges {
            let (x1, y1) = positions[edge.from];
            let (x2, y2) = positions[edge.to];
            let path = match edge.kind {
                EdgeKind::Recurrent if edge.from == edge.to => format!(
                    "M{:.1},{:.1} C{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}",
                    x1 - 6.0,
                    y1 - RADIUS + 2.0,
                    x1 - 22.0,
                    y1 - 48.0,
                    x1 + 22.0,
                    y1 - 48.0,
                    x1 + 6.0,
                    y1 - RADIUS + 2.0
                ),
                // Back to an earlier layer (or its own): an arc above the straight line.
                EdgeKind::Recurrent => {
                    let lift = 30.0 + 0.15 * (x1 - x2).abs();
                    format!(
                        "M{:.1},{:.1} Q{:.1},{:.1} {:.1},{:.1}",
                        x1,
                        y1 - RADIUS,
                        (x1 + x2) / 2.0,
                        y1.min(y2) - lift,
                        x2,
                        y2 - RADIUS
                    )
                }
                _ => format!(
                    "M{:.1},{:.1} L{:.1},{:.1}",
                    x1 + RADIUS,
                    y1,
                    x2 - RADIUS,
                    y2
                ),
            };
            let dash = match edge.kind {
                EdgeKind::Direct => "",
                EdgeKind::Forward => " stroke-dasharray=\"6 3\"",
                EdgeKind::Recurrent => " stroke-dasharray=\"2 3\"",
            };
            let _ = writeln!(
                svg,
                "<path class=\"edge {} {}\" data-from=\"{}\" data-to=\"{}\" data-weight=\"{}\" \
                 d=\"{path}\" stroke=\"{}\" stroke-width=\"{:.2}\" stroke-opacity=\"0.8\"{dash}>\
                 <title>{} → {}: {:+.4} ({})</title></path>",
                edge.kind.name(),
                Self::sign(edge.weight),
                self.nodes[edge.from].key,
                self.nodes[edge.to].key,
                edge.weight,
                Self::colour(edge.weight),
                Self::width(edge.weight, largest),
                Self::label(&self.nodes[edge.from]),
                Self::label(&self.nodes[edge.to]),
                edge.weight,
                edge.kind.name()
            );
        }
        svg.push_str("</g>\n<g class=\"nodes\">\n");
        for (node, &(x, y)) in self.nodes.iter().zip(&positions) {
            let fill = Self::fill(node);
            let activation = node.activation.map_or(String::new(), |a| {
                format!(" data-activation=\"{}\"", a.name())
            });
            let _ = writeln!(
                svg,
                "<g class=\"node {}\" data-node=\"{}\"{activation}><circle cx=\"{x:.1}\" \
                 cy=\"{y:.1}\" r=\"{RADIUS}\" fill=\"{fill}\" stroke=\"#424242\"/>\
                 <text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\
                 <title>{}{}</title></g>",
                Self::class(node),
                node.key,
                y + 3.5,
                Self::label(node),
                Self::label(node),
                node.activation
                    .map_or(String::new(), |a| format!(", {}", a.name())),
            );
        }
        svg.push_str("</g>\n");
        let y = height - LEGEND + 22.0;
        let legend = [
            ("direct", "", "#424242"),
            ("forward jumper", " stroke-dasharray=\"6 3\"", "#424242"),
            ("recurrent jumper", " stroke-dasharray=\"2 3\"", "#424242"),
            ("positive weight", "", "#1f5fbf"),
            ("negative weight", "", "#c62828"),
        ];
        let _ = writeln!(svg, "<g class=\"legend\">");
        for (i, (name, dash, colour)) in legend.iter().enumerate() {
            let x = 12.0 + i as f64 * ((width - 24.0) / legend.len() as f64);
            let _ = writeln!(
                svg,
                "<path d=\"M{x:.1},{y:.1} h24\" stroke=\"{colour}\" stroke-width=\"2\"{dash}/>\
                 <text x=\"{:.1}\" y=\"{:.1}\">{name}</text>",
                x + 28.0,
                y + 3.5
            );
        }
        let _ = writeln!(
            svg,
            "<text x=\"12\" y=\"{:.1}\" fill=\"#616161\">width: the weight's size; \
             {} neurons, {} weights</text>",
            y + 22.0,
            self.nodes
                .iter()
                .filter(|n| matches!(n.kind, NodeKind::Hidden | NodeKind::Output(_)))
                .count(),
            self.edges.len()
        );
        svg.push_str("</g>\n</svg>\n");
        svg
    }

    /// The drawing as Graphviz DOT: layers as ranks, left to right.
    pub fn dot(&self) -> String {
        let largest = self.largest_weight();
        let mut dot = String::from(
            "digraph network {\n  rankdir=LR;\n  splines=true;\n  node [shape=circle, \
             fontname=\"sans-serif\", fontsize=10, style=filled];\n",
        );
        for column in 0..self.columns {
            let _ = write!(dot, "  {{ rank=same;");
            for node in self.nodes.iter().filter(|n| n.column == column) {
                let _ = write!(
                    dot,
                    " {} [label=\"{}\", fillcolor=\"{}\"];",
                    node.key,
                    Self::label(node),
                    Self::fill(node)
                );
            }
            dot.push_str(" }\n");
        }
        for edge in &self.edges {
            let style = match edge.kind {
                EdgeKind::Direct => "solid",
                EdgeKind::Forward => "dashed",
                EdgeKind::Recurrent => "dotted",
            };
            let constraint = if edge.kind == EdgeKind::Recurrent {
                ", constraint=false"
            } else {
                ""
            };
            let _ = writeln!(
                dot,
                "  {} -> {} [color=\"{}\", penwidth={:.2}, style={style}, tooltip=\"{:+.4}\"{constraint}];",
                self.nodes[edge.from].key,
                self.nodes[edge.to].key,
                Self::colour(edge.weight),
                Self::width(edge.weight, largest),
                edge.weight
            );
        }
        dot.push_str("}\n");
        dot
    }

    /// A few lines on what is drawn: the layers and the connections by kind.
    pub fn summary(&self) -> String {
        let mut text = String::new();
        for column in 0..self.columns {
            let names: Vec<String> = self
                .nodes
                .iter()
                .filter(|n| n.column == column)
                .map(Self::label)
                .collect();
            let what = if column == 0 {
                "inputs"
            } else if column + 1 == self.columns {
                "outputs"
            } else {
                "hidden"
            };
            let _ = writeln!(text, "layer {column} ({what}): {}", names.join(", "));
        }
        let count = |kind| self.edges.iter().filter(|e| e.kind == kind).count();
        let _ = writeln!(
            text,
            "connections: {} direct, {} forward jumpers, {} recurrent jumpers; {} positive, {} negative",
            count(EdgeKind::Direct),
            count(EdgeKind::Forward),
            count(EdgeKind::Recurrent),
            self.edges.iter().filter(|e| e.weight > 0.0).count(),
            self.edges.iter().filter(|e| e.weight < 0.0).count(),
        );
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn neuron(id: NeuronId, inputs: u32, activation: Activation, weight: f64) -> Gene {
        Gene::Neuron {
            id,
            inputs,
            activation,
            weight,
        }
    }

    /// Output 0 over a hidden tanh neuron 2 (fed by input 0 and a bias) and a recurrent
    /// jumper from itself; output 1 over input 1 and a forward jumper from neuron 2.
    fn sample() -> Genome {
        let genes = vec![
            neuron(0, 2, Activation::Linear, 0.0),
            neuron(2, 2, Activation::Tanh, 0.5),
            Gene::Input {
                index: 0,
                weight: -1.5,
            },
            Gene::Bias { weight: 0.25 },
            Gene::Recurrent {
                source: 0,
                weight: 0.1,
            },
            neuron(1, 2, Activation::Linear, 0.0),
            Gene::Input {
                index: 1,
                weight: 2.0,
            },
            Gene::Forward {
                source: 2,
                weight: -0.75,
            },
        ];
        Genome::new(2, 2, genes).unwrap()
    }

    #[test]
    fn nodes_sit_in_layers_and_every_weight_is_one_edge() {
        let genome = sample();
        let drawing = Drawing::of(&genome);
        assert_eq!(drawing.columns, 3);
        let column = |key: &str| drawing.nodes.iter().find(|n| n.key == key).unwrap().column;
        assert_eq!(
            [column("x0"), column("x1"), column("bias"), column("n2")],
            [0, 0, 0, 1]
        );
        assert_eq!([column("n0"), column("n1")], [2, 2]);
        assert_eq!(drawing.edges.len(), genome.weight_count());
        let kinds: Vec<(String, String, EdgeKind, f64)> = drawing
            .edges
            .iter()
            .map(|e| {
                (
                    drawing.nodes[e.from].key.clone(),
                    drawing.nodes[e.to].key.clone(),
                    e.kind,
                    e.weight,
                )
            })
            .collect();
        assert!(kinds.contains(&("n2".into(), "n0".into(), EdgeKind::Direct, 0.5)));
        assert!(kinds.contains(&("n0".into(), "n0".into(), EdgeKind::Recurrent, 0.1)));
        assert!(kinds.contains(&("n2".into(), "n1".into(), EdgeKind::Forward, -0.75)));
        assert!(kinds.contains(&("bias".into(), "n2".into(), EdgeKind::Direct, 0.25)));
    }

    #[test]
    fn the_svg_styles_kinds_and_signs_apart_and_scales_widths() {
        let svg = Drawing::of(&sample()).svg();
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert_eq!(svg.matches("<path class=\"edge ").count(), 6);
        assert_eq!(svg.matches("class=\"edge recurrent positive\"").count(), 1);
        assert_eq!(svg.matches("class=\"edge forward negative\"").count(), 1);
        assert_eq!(svg.matches("class=\"node hidden\"").count(), 1);
        assert_eq!(svg.matches("class=\"node output\"").count(), 2);
        // The largest weight (2.0) is the widest line, the smallest (0.1) near the least.
        assert!(svg.contains("data-weight=\"2\" d=\"M"));
        let width_of = |weight: &str| {
            let at = svg.find(&format!("data-weight=\"{weight}\"")).unwrap();
            let rest = &svg[at..];
            let w = rest.find("stroke-width=\"").unwrap() + "stroke-width=\"".len();
            rest[w..w + 4].parse::<f64>().unwrap()
        };
        assert_eq!(width_of("2"), 4.0);
        assert!(width_of("0.1") < 1.0);
        assert!(svg.contains("#c62828") && svg.contains("#1f5fbf"));
        assert!(!svg.contains("<script"));
    }

    #[test]
    fn the_dot_has_ranks_and_styles() {
        let dot = Drawing::of(&sample()).dot();
        assert!(dot.starts_with("digraph network {"));
        assert_eq!(dot.matches(" -> ").count(), 6);
        assert!(dot.contains("n0 -> n0 [color=\"#1f5fbf\""), "{dot}");
        assert!(dot.contains("style=dotted") && dot.contains("style=dashed"));
        assert_eq!(dot.matches("rank=same").count(), 3);
        assert!(dot.trim_end().ends_with('}'));
    }

    #[test]
    fn the_minimal_genome_is_two_layers() {
        let genome = Genome::minimal(10, 3).unwrap();
        let drawing = Drawing::of(&genome);
        assert_eq!(drawing.columns, 2);
        assert_eq!(drawing.edges.len(), 30);
        assert!(drawing.nodes.iter().all(|n| n.kind != NodeKind::Bias));
        assert!(
            drawing
                .summary()
                .contains("layer 1 (outputs): out 0, out 1, out 2")
        );
        // Every weight 0: grey, thinnest.
        assert!(drawing.svg().contains("class=\"edge direct zero\""));
    }
}

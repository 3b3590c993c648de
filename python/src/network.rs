//! A network as Python sees it: a genome's compiled structure with one weight vector,
//! called on an observation. `Network` steps one lane (one environment);
//! `NetworkBatch` steps independent lanes together (a vectorised environment).

use std::sync::Arc;

use eant_common::genome::Genome;
use eant_common::network::{CompiledNetwork, Workspace};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::error::EantError;

/// A genome's structure and weights, ready to call.
pub struct Compiled {
    pub genome: Genome,
    pub net: CompiledNetwork,
}

impl Compiled {
    pub fn new(genome: Genome) -> Arc<Self> {
        let net = CompiledNetwork::new(&genome);
        Arc::new(Compiled { genome, net })
    }
}

/// A controller: `network(obs)` gives the outputs for one observation as a numpy array;
/// a recurrent network keeps its state between calls until `reset()`.
#[pyclass(module = "eant")]
pub struct Network {
    structure: Arc<Compiled>,
    weights: Vec<f64>,
    workspace: Workspace,
    inputs: Vec<f64>,
}

impl Network {
    /// The structure with these weights (their count already checked by the caller's
    /// evaluator or genome).
    pub fn with_weights(structure: Arc<Compiled>, weights: &[f64]) -> PyResult<Self> {
        let mut workspace = Workspace::new(&structure.net, 1);
        structure
            .net
            .prepare(weights, &mut workspace)
            .map_err(|e| EantError::new_err(e.to_string()))?;
        let inputs = vec![0.0; structure.net.inputs()];
        Ok(Network {
            structure,
            weights: weights.to_vec(),
            workspace,
            inputs,
        })
    }

    /// A genome's own weights.
    pub fn of_genome(genome: Genome) -> PyResult<Self> {
        let weights = genome.weights();
        Network::with_weights(Compiled::new(genome), &weights)
    }
}

/// Reads one observation of `n` numbers into `out`: a float64 or float32 numpy array,
/// or any sequence of numbers.
fn read_vector(obs: &Bound<'_, PyAny>, out: &mut [f64]) -> PyResult<()> {
    let n = out.len();
    let wrong = |found: usize| {
        PyValueError::new_err(format!(
            "the network reads {n} inputs; the observation has {found}"
        ))
    };
    if let Ok(array) = obs.extract::<PyReadonlyArray1<'_, f64>>() {
        let view = array.as_array();
        if view.len() != n {
            return Err(wrong(view.len()));
        }
        out.iter_mut().zip(view.iter()).for_each(|(o, v)| *o = *v);
        return Ok(());
    }
    if let Ok(array) = obs.extract::<PyReadonlyArray1<'_, f32>>() {
        let view = array.as_array();
        if view.len() != n {
            return Err(wrong(view.len()));
        }
        out.iter_mut()
            .zip(view.iter())
            .for_each(|(o, v)| *o = f64::from(*v));
        return Ok(());
    }
    let values: Vec<f64> = obs.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "an observation is a 1-D array or a sequence of {n} numbers, not {}",
            obs.get_type()
                .name()
                .map_or_else(|_| "this".to_string(), |s| s.to_string())
        ))
    })?;
    if values.len() != n {
        return Err(wrong(values.len()));
    }
    out.copy_from_slice(&values);
    Ok(())
}

#[pymethods]
impl Network {
    /// The outputs for one observation (float64 or float32 array, or a sequence).
    fn __call__<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        read_vector(obs, &mut self.inputs)?;
        let net = &self.structure.net;
        self.workspace
            .set_inputs(&self.inputs)
            .and_then(|()| net.evaluate_prepared(&mut self.workspace))
            .map_err(|e| EantError::new_err(e.to_string()))?;
        let outputs: Vec<f64> = (0..net.outputs())
            .map(|o| net.output(&self.workspace, o)[0])
            .collect();
        Ok(PyArray1::from_vec(py, outputs))
    }

    /// Forgets the recurrent state: call it at the start of each episode.
    fn reset(&mut self) {
        self.workspace.reset();
    }

    /// `lanes` copies of this network stepped together, each with its own state.
    fn batch(&self, lanes: usize) -> PyResult<NetworkBatch> {
        if lanes == 0 {
            return Err(PyValueError::new_err("a batch needs at least one lane"));
        }
        let mut workspace = Workspace::new(&self.structure.net, lanes);
        self.structure
            .net
            .prepare(&self.weights, &mut workspace)
            .map_err(|e| EantError::new_err(e.to_string()))?;
        Ok(NetworkBatch {
            structure: Arc::clone(&self.structure),
            workspace,
            inputs: vec![0.0; self.structure.net.inputs() * lanes],
        })
    }

    /// Inputs the network reads.
    #[getter]
    fn inputs(&self) -> usize {
        self.structure.net.inputs()
    }

    /// Outputs the network gives.
    #[getter]
    fn outputs(&self) -> usize {
        self.structure.net.outputs()
    }

    /// Whether the network has recurrent connections (state between calls).
    #[getter]
    fn recurrent(&self) -> bool {
        self.structure.net.is_recurrent()
    }

    /// The weights, in the genome's order.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.weights)
    }

    /// Hidden and output neurons.
    #[getter]
    fn neurons(&self) -> usize {
        self.structure.net.neuron_count()
    }

    /// The genome with these weights, in the project's JSON format (`eant-genome/1`).
    fn to_json(&self) -> PyResult<String> {
        let genome = self
            .structure
            .genome
            .with_weights(&self.weights)
            .map_err(|e| EantError::new_err(e.to_string()))?;
        Ok(genome.to_json())
    }

    fn __repr__(&self) -> String {
        format!(
            "Network(inputs={}, outputs={}, neurons={}, weights={}, recurrent={})",
            self.structure.net.inputs(),
            self.structure.net.outputs(),
            self.structure.net.neuron_count(),
            self.weights.len(),
            if self.structure.net.is_recurrent() {
                "True"
            } else {
                "False"
            }
        )
    }
}

/// Independent lanes of one network: `batch(obs)` takes a `(lanes, inputs)` array and
/// gives `(lanes, outputs)`; each lane keeps its own recurrent state.
#[pyclass(module = "eant")]
pub struct NetworkBatch {
    structure: Arc<Compiled>,
    workspace: Workspace,
    /// Input-major, as the workspace takes them.
    inputs: Vec<f64>,
}

#[pymethods]
impl NetworkBatch {
    fn __call__<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let lanes = self.workspace.lanes();
        let n = self.structure.net.inputs();
        let array: PyReadonlyArray2<'_, f64> = match obs.extract() {
            Ok(array) => array,
            Err(_) => {
                let numpy = py.import("numpy")?;
                numpy
                    .call_method1("asarray", (obs, "float64"))?
                    .extract()
                    .map_err(|_| {
                        PyTypeError::new_err("a batch of observations is a 2-D array of numbers")
                    })?
            }
        };
        let view = array.as_array();
        if view.shape() != [lanes, n] {
            return Err(PyValueError::new_err(format!(
                "the batch takes a ({lanes}, {n}) array of observations, not {:?}",
                view.shape()
            )));
        }
        for ((lane, k), v) in view.indexed_iter() {
            self.inputs[k * lanes + lane] = *v;
        }
        let net = &self.structure.net;
        self.workspace
            .set_inputs(&self.inputs)
            .and_then(|()| net.evaluate_prepared(&mut self.workspace))
            .map_err(|e| EantError::new_err(e.to_string()))?;
        let outputs = net.outputs();
        let mut rows = vec![0.0; lanes * outputs];
        for o in 0..outputs {
            for (lane, v) in net.output(&self.workspace, o).iter().enumerate() {
                rows[lane * outputs + o] = *v;
            }
        }
        PyArray1::from_vec(py, rows).reshape([lanes, outputs])
    }

    /// Forgets the recurrent state of every lane, or of `lane` alone (an environment of
    /// a vectorised set that started a new episode).
    #[pyo3(signature = (lane=None))]
    fn reset(&mut self, lane: Option<usize>) -> PyResult<()> {
        match lane {
            None => self.workspace.reset(),
            Some(lane) if lane < self.workspace.lanes() => self.workspace.reset_lane(lane),
            Some(lane) => {
                return Err(PyValueError::new_err(format!(
                    "lane {lane} of a batch of {}",
                    self.workspace.lanes()
                )));
            }
        }
        Ok(())
    }

    /// The number of lanes.
    #[getter]
    fn lanes(&self) -> usize {
        self.workspace.lanes()
    }
}

/// The network of a genome file (`champion.json`, `solution.json`), for deployment
/// without a master.
#[pyfunction]
pub fn load(path: std::path::PathBuf) -> PyResult<Network> {
    let text = std::fs::read_to_string(&path).map_err(|e| {
        pyo3::exceptions::PyOSError::new_err(format!("cannot read {}: {e}", path.display()))
    })?;
    let genome = Genome::from_json(&text)
        .map_err(|e| EantError::new_err(format!("{}: {e}", path.display())))?;
    Network::of_genome(genome)
}

/// The network of a genome in JSON text.
#[pyfunction]
pub fn from_json(text: &str) -> PyResult<Network> {
    let genome = Genome::from_json(text).map_err(|e| EantError::new_err(e.to_string()))?;
    Network::of_genome(genome)
}

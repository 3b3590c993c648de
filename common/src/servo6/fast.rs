//! The fitness evaluator of the 6-DOF task. As in 3-DOF, the inputs and each marker's
//! position in every start camera frame are computed once per task; per evaluation the
//! compiled network runs over all poses at once, and each pose is scored in the camera
//! frame: after the displacement (R_ω, t) the markers are X' = R_ωᵀ(X_c − t), with no
//! world-frame transform. Agrees with the normative path to 1e-9 relative.

use super::motion::{self, Twist};
use super::{OUTPUTS, Servo6Task, twist_of};
use crate::genome::Genome;
use crate::network::{CompiledNetwork, Workspace};
use crate::servo::{
    D_TOUCH, F, HALF_H, HALF_W, INPUTS, MARKERS, P_INV, P_TOUCH, StartPose, Z_STAR, sim,
};
use crate::task::{Evaluator, TaskError, check_finite};

/// The per-task tables, one entry per pose.
#[derive(Clone, Debug)]
pub(super) struct FastTables {
    /// Input-major network inputs: `inputs[k * poses + i]`.
    inputs: Vec<f64>,
    /// Each marker in each start camera frame.
    x_c: Vec<[[f64; 3]; 4]>,
    /// c[2] and R's last row: the touch test needs c'[2] = c[2] + R[2]·t.
    c_z: Vec<f64>,
    r_z: Vec<[f64; 3]>,
    /// Each pose's error without a move, from the normative path.
    start_errors: Vec<f64>,
}

impl FastTables {
    pub(super) fn new(starts: &[StartPose], y_star: &[[f64; 2]; 4]) -> Self {
        let n = starts.len();
        let mut inputs = vec![0.0; INPUTS * n];
        for (i, s) in starts.iter().enumerate() {
            for (k, &x) in s.observation.x.iter().enumerate() {
                inputs[k * n + i] = x;
            }
        }
        FastTables {
            inputs,
            x_c: starts
                .iter()
                .map(|s| std::array::from_fn(|j| sim::to_camera(&s.pose.c, &s.pose.r, &MARKERS[j])))
                .collect(),
            c_z: starts.iter().map(|s| s.pose.c[2]).collect(),
            r_z: starts.iter().map(|s| s.pose.r[2]).collect(),
            start_errors: starts
                .iter()
                .map(|s| sim::pose_error(&s.pose.c, &s.pose.r, y_star).error)
                .collect(),
        }
    }
}

/// One genome's structure against the 6-DOF task, for any number of weight vectors.
pub struct FastEvaluator<'t> {
    task: &'t Servo6Task,
    network: CompiledNetwork,
    workspace: Workspace,
    outputs: [Vec<f64>; OUTPUTS],
}

impl<'t> FastEvaluator<'t> {
    /// `genome`'s structure compiled against `task`, one lane per pose.
    pub fn new(task: &'t Servo6Task, genome: &Genome) -> Result<Self, TaskError> {
        let network = CompiledNetwork::new(genome);
        let n = task.fast.c_z.len();
        let mut workspace = Workspace::new(&network, n);
        workspace.set_inputs(&task.fast.inputs)?;
        Ok(FastEvaluator {
            task,
            network,
            workspace,
            outputs: std::array::from_fn(|_| vec![0.0; n]),
        })
    }
}

/// e_i after `twist` from a start whose markers are at `x_c` in its camera frame.
fn score_pose(
    twist: &Twist,
    x_c: &[[f64; 3]; 4],
    c_z: f64,
    r_z: &[f64; 3],
    y_star: &[[f64; 2]; 4],
) -> f64 {
    let (rotation, t) = motion::exp(twist);
    let mut error = 0.0;
    for (marker, ys) in x_c.iter().zip(y_star) {
        let d = [marker[0] - t[0], marker[1] - t[1], marker[2] - t[2]];
        // X' = R_ωᵀ d.
        let p: [f64; 3] = std::array::from_fn(|k| {
            rotation[0][k] * d[0] + rotation[1][k] * d[1] + rotation[2][k] * d[2]
        });
        let inverse_z = 1.0 / p[2];
        let (u, v) = ((F * p[0]) * inverse_z, (F * p[1]) * inverse_z);
        let visible = p[2] > 0.0 && u.abs() <= HALF_W && v.abs() <= HALF_H;
        error += if visible {
            let (du, dv) = (ys[0] - u, ys[1] - v);
            du * du + dv * dv
        } else {
            P_INV
        };
    }
    let c_z_after = c_z + (r_z[0] * t[0] + r_z[1] * t[1] + r_z[2] * t[2]);
    if Z_STAR - c_z_after < D_TOUCH {
        error += P_TOUCH;
    }
    error
}

impl Evaluator for FastEvaluator<'_> {
    fn param_count(&self) -> usize {
        self.network.param_count()
    }

    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        check_finite(params)?;
        let tables = &self.task.fast;
        self.workspace.reset();
        self.network.evaluate(params, &mut self.workspace)?;
        for (k, outputs) in self.outputs.iter_mut().enumerate() {
            outputs.copy_from_slice(self.network.output(&self.workspace, k));
        }
        let mut total = 0.0;
        let mut o = [0.0; OUTPUTS];
        for i in 0..tables.c_z.len() {
            for (k, outputs) in self.outputs.iter().enumerate() {
                o[k] = outputs[i];
            }
            // A pose that does not move keeps its start image, whose error is known exactly.
            let e = if o.iter().all(|&x| x == 0.0) {
                tables.start_errors[i]
            } else {
                score_pose(
                    &twist_of(&o),
                    &tables.x_c[i],
                    tables.c_z[i],
                    &tables.r_z[i],
                    &self.task.y_star,
                )
            };
            total += e;
        }
        Ok(total)
    }
}

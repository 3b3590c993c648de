//! The fitness evaluator of the hot loop. The inputs never change, so they are computed
//! once per task; per evaluation the compiled network runs over all poses at once, and
//! each pose is scored in the camera frame: since R' = R, the markers after the move are
//! X_c' = X_c − m (vs_spec, "Fast evaluation"). Agrees with the normative path to 1e-9.

use super::{D_TOUCH, F, HALF_H, HALF_W, OUTPUT_SCALE, P_INV, P_TOUCH, ServoTask, Z_STAR, sim};
use crate::genome::Genome;
use crate::network::{CompiledNetwork, Workspace};
use crate::task::{Evaluator, TaskError, check_finite};

/// What each pose contributes, precomputed.
#[derive(Clone, Debug)]
pub(super) struct PoseConstants {
    /// Marker j in the start camera frame.
    x_c: [[f64; 3]; 4],
    /// c[2] and R's last row: the touch test needs c'[2] = c[2] + R[2]·m.
    c_z: f64,
    r_z: [f64; 3],
}

/// The per-task tables of the fast path.
#[derive(Clone, Debug)]
pub(super) struct FastTables {
    /// Input-major network inputs: `inputs[k * poses + i]`.
    inputs: Vec<f64>,
    poses: Vec<PoseConstants>,
}

impl FastTables {
    pub(super) fn new(starts: &[super::StartPose]) -> Self {
        let n = starts.len();
        let mut inputs = vec![0.0; super::INPUTS * n];
        for (i, s) in starts.iter().enumerate() {
            for (k, &x) in s.observation.x.iter().enumerate() {
                inputs[k * n + i] = x;
            }
        }
        let poses = starts
            .iter()
            .map(|s| PoseConstants {
                x_c: std::array::from_fn(|j| {
                    sim::to_camera(&s.pose.c, &s.pose.r, &super::MARKERS[j])
                }),
                c_z: s.pose.c[2],
                r_z: s.pose.r[2],
            })
            .collect();
        FastTables { inputs, poses }
    }
}

/// One genome's structure against the task, for any number of weight vectors.
pub struct FastEvaluator<'t> {
    task: &'t ServoTask,
    network: CompiledNetwork,
    workspace: Workspace,
}

impl<'t> FastEvaluator<'t> {
    pub fn new(task: &'t ServoTask, genome: &Genome) -> Result<Self, TaskError> {
        let network = CompiledNetwork::new(genome);
        let n = task.fast.poses.len();
        let mut workspace = Workspace::new(&network, n);
        // The inputs never change: loaded once per evaluator.
        workspace.set_inputs(&task.fast.inputs)?;
        Ok(FastEvaluator {
            workspace,
            network,
            task,
        })
    }
}

impl Evaluator for FastEvaluator<'_> {
    fn param_count(&self) -> usize {
        self.network.param_count()
    }

    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        check_finite(params)?;
        let tables = &self.task.fast;
        // Each pose is a fresh one-step episode.
        self.workspace.reset();
        self.network.evaluate(params, &mut self.workspace)?;
        let ys = self.task.y_star;
        let outputs = [0, 1, 2].map(|o| self.network.output(&self.workspace, o));
        // The spec's operation order where it costs little (the division form of the
        // projection, the sequential sum), so that a zero move reproduces the normative
        // error exactly.
        let mut total = 0.0;
        for (i, pose) in tables.poses.iter().enumerate() {
            let m = [
                OUTPUT_SCALE * outputs[0][i],
                OUTPUT_SCALE * outputs[1][i],
                OUTPUT_SCALE * outputs[2][i],
            ];
            let mut error = 0.0;
            for (x_c, y_star) in pose.x_c.iter().zip(&ys) {
                let (x, y, z) = (x_c[0] - m[0], x_c[1] - m[1], x_c[2] - m[2]);
                let (u, v) = ((F * x) / z, (F * y) / z);
                let visible = z > 0.0 && u.abs() <= HALF_W && v.abs() <= HALF_H;
                let (du, dv) = (y_star[0] - u, y_star[1] - v);
                error += if visible { du * du + dv * dv } else { P_INV };
            }
            let c_z = pose.c_z + (pose.r_z[0] * m[0] + pose.r_z[1] * m[1] + pose.r_z[2] * m[2]);
            if Z_STAR - c_z < D_TOUCH {
                error += P_TOUCH;
            }
            total += error;
        }
        Ok(total)
    }
}

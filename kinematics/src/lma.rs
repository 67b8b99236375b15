//! A generic numerical IK peer for the benchmarks: Levenberg–Marquardt on the full 6-DOF
//! forward kinematics, following KDL's `ChainIkSolverPos_LMA` (Aertbelien 2012) with its
//! defaults: eps 1e-5 on the weighted error, at most 500 iterations, eps_joints 1e-15, task
//! weights (1, 1, 1, 0.01, 0.01, 0.01), τ = 10, SVD of the weighted Jacobian each iteration.
//!
//! It knows nothing of the wrist's structure: it finds one solution near its seed. The
//! benchmarks run it seeded from the previous pose's solution (a tracking loop) and cold from
//! the zero-offset guess, beside the Position/Orientation Iteration on the same poses.

use nalgebra::Vector6;

use crate::dls::pose_error;
use crate::jacobian::jacobian;
use crate::manipulator::Manipulator;
use crate::pose::Pose;
use crate::Joints;

/// The peer's parameters (KDL's defaults by [`Default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmaOptions {
    /// Convergence threshold on the weighted error norm.
    pub eps: f64,
    /// Iteration bound.
    pub max_iterations: u32,
    /// Stop when the joint increment's ∞-norm falls below this.
    pub eps_joints: f64,
    /// Task-space weights `[x, y, z, rx, ry, rz]`.
    pub weights: [f64; 6],
}

impl Default for LmaOptions {
    fn default() -> Self {
        Self { eps: 1e-5, max_iterations: 500, eps_joints: 1e-15, weights: [1.0, 1.0, 1.0, 0.01, 0.01, 0.01] }
    }
}

/// What the peer returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmaResult {
    /// The joints reached.
    pub joints: Joints,
    /// Whether the weighted error fell below eps.
    pub converged: bool,
    /// Iterations used.
    pub iterations: u32,
    /// Position error at the end, metres.
    pub position_error: f64,
}

/// Solves `target` from `seed` by KDL's LMA algorithm.
pub fn solve(m: &Manipulator, target: &Pose, seed: &Joints, o: &LmaOptions) -> LmaResult {
    let l = Vector6::from(o.weights);
    let weighted_error = |q: &Joints| pose_error(&m.forward(q), target).component_mul(&l);
    let mut q = *seed;
    let mut delta = weighted_error(&q);
    let mut delta_norm = delta.norm();
    let finish = |q: Joints, converged, iterations| LmaResult {
        joints: q,
        converged,
        iterations,
        position_error: (m.forward(&q).position - target.position).norm(),
    };
    if delta_norm < o.eps {
        return finish(q, true, 0);
    }
    let weigh = |q: &Joints| {
        let mut j = jacobian(m, q);
        for r in 0..6 {
            j.row_mut(r).scale_mut(l[r]);
        }
        j
    };
    let mut jac = weigh(&q);
    let (mut v, tau) = (2.0, 10.0);
    let mut lambda = tau;
    for i in 0..o.max_iterations {
        let svd = jac.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            return finish(q, false, i);
        };
        let s = svd.singular_values;
        let mut tmp = u.transpose() * delta;
        for k in 0..6 {
            tmp[k] *= s[k] / (s[k] * s[k] + lambda);
        }
        let diffq: Joints = vt.transpose() * tmp;
        let grad: Joints = jac.transpose() * delta;
        if diffq.amax() < o.eps_joints || grad.dot(&grad) < o.eps_joints * o.eps_joints {
            return finish(q, false, i);
        }
        let q_new = q + diffq;
        let delta_new = weighted_error(&q_new);
        let delta_new_norm = delta_new.norm();
        let rho =
            (delta_norm * delta_norm - delta_new_norm * delta_new_norm) / diffq.dot(&(lambda * diffq + grad));
        if rho > 0.0 {
            q = q_new;
            delta = delta_new;
            delta_norm = delta_new_norm;
            if delta_norm < o.eps {
                return finish(q, true, i + 1);
            }
            jac = weigh(&q);
            let t = 2.0 * rho - 1.0;
            lambda *= (1.0 / 3.0f64).max(1.0 - t * t * t);
            v = 2.0;
        } else {
            lambda *= v;
            v *= 2.0;
        }
    }
    finish(q, false, o.max_iterations)
}

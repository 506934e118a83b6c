//! What a linearized solver needs from the model's links.
//!
//! A vertical link (holder, dropper, registration spring) is exactly affine in the
//! coordinates: its elongation is `δ(q) = δ₀ + Gᵀq` with a constant gradient `G` (minus the
//! bottom point's vertical shape-function vector, plus the top point's), and its tension is
//! `N = P + k·δ + c·Gᵀv` while taut. The only nonlinearity is the slack switch of a link with
//! `slack = true` (no force at all while `P + k·δ ≤ 0`). A linearized solver can therefore
//! treat every link exactly: a rank-one term `N·G` that is either present or not.
//! [`Model::link_linearizations`] exposes the data of that rank-one term for every link.

use super::Model;

/// One link as an affine rank-one force: `δ(q) = offset + Σ_k gradient[k]·q[dofs[k]]`,
/// tension `N = preload + stiffness·δ + damping·δ̇` while taut, and the force `N·G` on the
/// coordinates (sign of an internal force, as in [`Model::force`]). A coordinate may
/// appear twice in `dofs` (a link between two points of one element); sums are meant.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkLinearization {
    /// Global coordinates of the bottom element (8) and, for a link between two wire
    /// points, of the top element (8 more).
    pub dofs: Vec<usize>,
    /// `∂δ/∂q` on `dofs`.
    pub gradient: Vec<f64>,
    /// `δ` at `q = 0`, m.
    pub offset: f64,
    /// Stiffness k, N/m.
    pub stiffness: f64,
    /// Damping c, N·s/m.
    pub damping: f64,
    /// Tension at zero elongation, scaled by the current load factor, N.
    pub preload: f64,
    /// Whether the link goes slack in compression.
    pub slack: bool,
}

impl LinkLinearization {
    /// Elongation δ at `q`, m.
    pub fn elongation(&self, q: &[f64]) -> f64 {
        self.offset
            + self
                .dofs
                .iter()
                .zip(&self.gradient)
                .map(|(&j, &g)| g * q[j])
                .sum::<f64>()
    }

    /// Whether the link carries force with elongation `delta` (the model's own test:
    /// a slack-able link is slack when `preload + k·δ ≤ 0`).
    pub fn is_taut(&self, delta: f64) -> bool {
        !(self.slack && self.preload + self.stiffness * delta <= 0.0)
    }
}

impl Model {
    /// The affine rank-one description of every link, in the order of
    /// [`Model::link_spec`] (module docs).
    pub fn link_linearizations(&self) -> Vec<LinkLinearization> {
        self.links
            .iter()
            .map(|l| {
                let mut dofs: Vec<usize> = (l.bottom.first_dof..l.bottom.first_dof + 8).collect();
                let mut gradient: Vec<f64> = l.g_bottom.iter().map(|g| -g).collect();
                let mut offset = l.z_bottom0;
                if let Some(t) = &l.top {
                    dofs.extend(t.first_dof..t.first_dof + 8);
                    gradient.extend(l.g_top.iter().copied());
                    offset -= l.z_top0;
                }
                LinkLinearization {
                    dofs,
                    gradient,
                    offset,
                    stiffness: l.spec.stiffness,
                    damping: l.spec.damping,
                    preload: self.load_factor * l.spec.preload,
                    slack: l.spec.slack,
                }
            })
            .collect()
    }
}

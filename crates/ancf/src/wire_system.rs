//! A wire [`Model`] on its own, as a [`DynamicSystem`] for the solvers (the coupled
//! pantograph–wire system in the `panto` crate wraps the model in the same way).

use crate::model::Model;
use crate::sparse::SparsityPattern;
use crate::system::DynamicSystem;
use crate::Result;

/// A wire model with its own sparsity pattern and mass matrix.
pub struct WireSystem {
    /// The wire model.
    pub model: Model,
    pattern: SparsityPattern,
    mass: Vec<f64>,
}

impl WireSystem {
    /// Builds the pattern from the model's entries and assembles the mass matrix.
    pub fn new(mut model: Model) -> Result<Self> {
        let pattern =
            SparsityPattern::from_entries(model.n_dofs(), &model.pattern_entries_with(0)?)?;
        model.attach_pattern(&pattern)?;
        let mut mass = vec![0.0; pattern.nnz()];
        model.add_mass(&mut mass)?;
        Ok(Self {
            model,
            pattern,
            mass,
        })
    }

    /// Total energy: kinetic plus potential (see [`Model::potential_energy`]), J.
    pub fn energy(&self, q: &[f64], v: &[f64]) -> f64 {
        self.model.kinetic_energy(v) + self.model.potential_energy(q)
    }
}

impl DynamicSystem for WireSystem {
    fn n_dofs(&self) -> usize {
        self.model.n_dofs()
    }
    fn pattern(&self) -> &SparsityPattern {
        &self.pattern
    }
    fn ordering_candidate(&self) -> Option<Vec<usize>> {
        Some(self.model.dofs_by_position())
    }
    fn increment_weights(&self) -> Option<Vec<f64>> {
        Some(self.model.increment_weights())
    }
    fn mass_values(&self) -> &[f64] {
        &self.mass
    }
    fn fixed_dofs(&self) -> &[usize] {
        self.model.fixed_dofs()
    }
    fn force(&mut self, _t: f64, q: &[f64], v: &[f64], f: &mut [f64]) -> Result<()> {
        self.model.force(q, v, f)
    }
    fn add_force_jacobian(
        &mut self,
        _t: f64,
        q: &[f64],
        v: &[f64],
        ck: f64,
        cv: f64,
        values: &mut [f64],
    ) -> Result<()> {
        self.model.add_force_jacobian(q, v, ck, cv, values)
    }
    fn force_scale(&self) -> f64 {
        self.model.force_scale()
    }
    fn force_round_off(&self) -> f64 {
        self.model.force_round_off()
    }
    fn set_load_factor(&mut self, lambda: f64) {
        self.model.set_load_factor(lambda);
    }
}

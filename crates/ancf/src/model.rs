//! Wire models: tensioned ANCF wires with supports, vertical spring-damper links (holders,
//! droppers, registration springs), point masses and point loads, assembled on a fixed
//! sparse pattern.
//!
//! # Tension
//! A wire is tensioned the way real contact lines are: by a **balance weight**. Its
//! stress-free length is the span shortened by the strain `T/(EA)`, the mesh starts in that
//! uniformly stretched state, one end is anchored, and the other end ([`WireEnd::Tensioned`])
//! carries the constant horizontal force `T`. The static solution therefore has the wire
//! tension `T` at the tensioned end exactly; gravity and holder forces change it only by the
//! tiny horizontal components of the sag.
//!
//! # Degrees of freedom
//! Each node has `[x, z, ∂x/∂s, ∂z/∂s]`; wire `w` occupies the contiguous block starting at
//! its offset, node `i` at `offset + 4 i`. Element `i` of a wire uses the 8 contiguous
//! coordinates starting at `offset + 4 i`. A caller that couples more bodies (a pantograph)
//! appends its own coordinates after [`Model::n_dofs`] and builds the pattern from
//! [`Model::pattern_entries`] plus its own entries, then calls [`Model::attach_pattern`].

pub mod linearize;
use crate::element::{CableElement, CableSection, Mat8, Vec8};
use crate::error::try_with_capacity;
use crate::sparse::SparsityPattern;
use crate::{AncfError, Result};
use nalgebra::Vector2;

/// How a wire end is held.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WireEnd {
    /// All four nodal coordinates fixed (a clamped beam end).
    Clamped,
    /// Position fixed (x and z), slope free: an anchored wire end.
    Pinned,
    /// Height fixed; horizontal position free with the constant outward force `T`
    /// (balance-weight tensioner).
    Tensioned,
    /// Nothing fixed.
    Free,
}

/// Everything that defines one wire.
#[derive(Clone, Debug)]
pub struct WireSpec {
    /// Name used in messages, e.g. `contact_wire`.
    pub name: String,
    /// x of the first node in the tensioned reference configuration, m.
    pub x_start: f64,
    /// x of the last node in the tensioned reference configuration, m.
    pub x_end: f64,
    /// Initial height z of the straight wire, m.
    pub height: f64,
    /// Cross-section properties.
    pub section: CableSection,
    /// Tension T, N (≥ 0). Sets the pre-strain T/(EA) and the end force of a tensioned end.
    pub tension: f64,
    /// Target element length, m; each segment between break points gets
    /// `ceil(length / element_length)` equal elements.
    pub element_length: f64,
    /// Air-drag coefficient per unit length `0.5·ρ_f·C_D·d`, kg/m³·m = kg/m² (0 = no drag).
    pub drag_coefficient: f64,
    /// Gravitational acceleration, m/s² (acts in −z).
    pub gravity: f64,
    /// Intermediate supports: x positions where z is fixed. Ends are set by `left`/`right`.
    pub supports: Vec<f64>,
    /// Extra x positions that must be nodes (holders, droppers), m.
    pub nodes_at: Vec<f64>,
    /// Condition at `x_start`.
    pub left: WireEnd,
    /// Condition at `x_end`.
    pub right: WireEnd,
}

impl WireSpec {
    fn validate(&self) -> Result<()> {
        let n = &self.name;
        let finite_pos = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(AncfError::invalid(
                    &format!("{n}.{name}"),
                    v,
                    "a finite number > 0",
                ))
            }
        };
        self.section.validate()?;
        if !(self.x_start.is_finite() && self.x_end.is_finite() && self.x_end > self.x_start) {
            return Err(AncfError::invalid(
                &format!("{n}.x_end"),
                self.x_end,
                &format!("finite and greater than x_start = {}", self.x_start),
            ));
        }
        finite_pos("element_length", self.element_length)?;
        if !(self.tension.is_finite() && self.tension >= 0.0) {
            return Err(AncfError::invalid(
                &format!("{n}.tension"),
                self.tension,
                "a finite number >= 0",
            ));
        }
        if !(self.drag_coefficient.is_finite() && self.drag_coefficient >= 0.0) {
            return Err(AncfError::invalid(
                &format!("{n}.drag_coefficient"),
                self.drag_coefficient,
                "a finite number >= 0",
            ));
        }
        if !(self.gravity.is_finite() && self.gravity >= 0.0) {
            return Err(AncfError::invalid(
                &format!("{n}.gravity"),
                self.gravity,
                "a finite number >= 0",
            ));
        }
        if !self.height.is_finite() {
            return Err(AncfError::invalid(
                &format!("{n}.height"),
                self.height,
                "finite",
            ));
        }
        for &x in self.supports.iter().chain(&self.nodes_at) {
            if !(x.is_finite() && x >= self.x_start && x <= self.x_end) {
                return Err(AncfError::invalid(
                    &format!("{n}.supports"),
                    x,
                    &format!("within [{}, {}]", self.x_start, self.x_end),
                ));
            }
        }
        if self.tension > 0.0 && self.tension >= 0.5 * self.section.axial_stiffness {
            return Err(AncfError::invalid(
                &format!("{n}.tension"),
                self.tension,
                "well below the axial stiffness EA",
            ));
        }
        Ok(())
    }
}

/// A material point of a wire, named by its x in the tensioned reference configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WirePoint {
    /// Index of the wire in the model.
    pub wire: usize,
    /// x in the reference configuration, m.
    pub x: f64,
}

/// The upper end of a vertical link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinkTop {
    /// A fixed anchor.
    Anchor,
    /// A point of another (or the same) wire.
    Wire(WirePoint),
}

/// A vertical spring-damper between a wire point (below) and an anchor or another wire
/// point (above): a holder, a dropper, a registration spring.
///
/// Its tension is `N = preload + k·δ + c·δ̇`, where `δ` is the elongation measured from
/// the reference configuration (`δ = (z_top − z_top,0) − (z_bottom − z_bottom,0)`). It pulls the
/// bottom point up and the top point down by `N`. With `slack = true` it carries no
/// compression: when `preload + k·δ ≤ 0` the whole force, damper included, is zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkSpec {
    /// The lower point.
    pub bottom: WirePoint,
    /// The upper point or anchor.
    pub top: LinkTop,
    /// Stiffness k, N/m (≥ 0).
    pub stiffness: f64,
    /// Damping c, N·s/m (≥ 0).
    pub damping: f64,
    /// Tension at zero elongation, N (for a holder: the weight it carries).
    pub preload: f64,
    /// Whether the link goes slack in compression.
    pub slack: bool,
}

/// A located material point: element, local coordinate and its first coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Located {
    /// Wire index.
    pub wire: usize,
    /// Element index within the wire.
    pub element: usize,
    /// Local coordinate ξ ∈ [0, 1].
    pub xi: f64,
    /// Global index of the element's first coordinate (its 8 coordinates are contiguous).
    pub first_dof: usize,
}

struct Wire {
    spec: WireSpec,
    offset: usize,
    node_x: Vec<f64>,
    elements: Vec<CableElement>,
    /// Reference lengths of the elements (the batched force kernel's input).
    lengths: Vec<f64>,
    masses: Vec<Mat8>,
    gravity: Vec<Vec8>,
    /// Rayleigh damping of the wire (see [`Model::set_rayleigh_damping`]).
    rayleigh: Option<Rayleigh>,
}

/// Rayleigh damping of one wire: `C = α·M + β·K₀` element by element, with `K₀` the
/// elements' tangent stiffness at the state given to [`Model::set_rayleigh_damping`].
struct Rayleigh {
    alpha: f64,
    beta: f64,
    /// `C_e` of every element (point masses on the wire included in their element's block).
    matrices: Vec<Mat8>,
}

impl Wire {
    fn n_nodes(&self) -> usize {
        self.node_x.len()
    }
}

struct Link {
    spec: LinkSpec,
    bottom: Located,
    top: Option<Located>,
    g_bottom: Vec8,
    g_top: Vec8,
    z_bottom0: f64,
    z_top0: f64,
}

struct PointMass {
    at: Located,
    mass: f64,
    matrix: Mat8,
    weight: Vec8,
}

struct PointLoad {
    at: Located,
    force: Vec8,
}

/// Positions of the model's blocks in the values array of the attached pattern.
struct Layout {
    nnz: usize,
    elements: Vec<Vec<[usize; 64]>>,
    links: Vec<Vec<usize>>,
    masses: Vec<[usize; 64]>,
}

/// A set of wires with their supports, links, point masses and loads.
pub struct Model {
    wires: Vec<Wire>,
    links: Vec<Link>,
    point_masses: Vec<PointMass>,
    point_loads: Vec<PointLoad>,
    end_forces: Vec<(usize, f64)>,
    fixed: Vec<usize>,
    n_dofs: usize,
    q0: Vec<f64>,
    /// A starting guess set by [`Model::set_initial_coordinates`] (`None`: `q0`).
    q_start: Option<Vec<f64>>,
    load_factor: f64,
    layout: Option<Layout>,
}

fn push_block(entries: &mut Vec<(usize, usize)>, dofs: &[usize]) {
    for &c in dofs {
        for &r in dofs {
            entries.push((r, c));
        }
    }
}

impl Model {
    /// Builds the wires (meshes, stress-free lengths, fixed coordinates, end forces).
    pub fn new(specs: Vec<WireSpec>) -> Result<Self> {
        if specs.is_empty() {
            return Err(AncfError::InvalidModel(
                "a model needs at least one wire".into(),
            ));
        }
        let mut wires = Vec::with_capacity(specs.len());
        let mut fixed = Vec::new();
        let mut end_forces = Vec::new();
        let mut q0 = Vec::new();
        let mut offset = 0;
        for spec in specs {
            spec.validate()?;
            let ea = spec.section.axial_stiffness;
            let strain0 = spec.tension / ea;
            // Break points: ends, supports and requested nodes.
            let mut breaks: Vec<f64> = vec![spec.x_start, spec.x_end];
            breaks.extend(spec.supports.iter().copied());
            breaks.extend(spec.nodes_at.iter().copied());
            breaks.sort_by(f64::total_cmp);
            let tol = 1e-9 * (spec.x_end - spec.x_start);
            breaks.dedup_by(|a, b| (*a - *b).abs() <= tol);
            // Elements per segment, counted before anything is allocated for them: a mesh
            // too large for the memory is an error, not an abort.
            let per_segment = |len: f64| ((len / spec.element_length) - 1e-9).ceil().max(1.0);
            let n_elements_f: f64 = breaks.windows(2).map(|w| per_segment(w[1] - w[0])).sum();
            if n_elements_f.is_nan() || n_elements_f >= (usize::MAX / 1024) as f64 {
                return Err(AncfError::OutOfMemory {
                    what: format!("the {} mesh ({n_elements_f:.3e} elements)", spec.name),
                    bytes: usize::MAX,
                });
            }
            let n_elements = n_elements_f as usize;
            let what = format!("the {} mesh ({n_elements} elements)", spec.name);
            let mut node_x = try_with_capacity(n_elements + 1, &what)?;
            node_x.push(breaks[0]);
            for w in breaks.windows(2) {
                let len = w[1] - w[0];
                let n = per_segment(len) as usize;
                for k in 1..=n {
                    node_x.push(w[0] + len * (k as f64) / (n as f64));
                }
            }
            let mut elements = try_with_capacity(node_x.len() - 1, &what)?;
            let mut masses = try_with_capacity(node_x.len() - 1, &what)?;
            let mut gravity = try_with_capacity(node_x.len() - 1, &what)?;
            q0.try_reserve_exact(4 * node_x.len())
                .map_err(|_| AncfError::OutOfMemory {
                    what: what.clone(),
                    bytes: 32 * node_x.len(),
                })?;
            let rho_a = spec.section.mass_per_length;
            for w in node_x.windows(2) {
                let el = CableElement::new((w[1] - w[0]) / (1.0 + strain0))?;
                masses.push(el.mass_matrix(rho_a));
                gravity.push(el.distributed_load(Vector2::new(0.0, -rho_a * spec.gravity)));
                elements.push(el);
            }
            for &x in &node_x {
                q0.extend_from_slice(&[x, spec.height, 1.0 + strain0, 0.0]);
            }
            let last = offset + 4 * (node_x.len() - 1);
            for (end, base, sign) in [(spec.left, offset, -1.0), (spec.right, last, 1.0)] {
                match end {
                    WireEnd::Clamped => {
                        fixed.extend_from_slice(&[base, base + 1, base + 2, base + 3])
                    }
                    WireEnd::Pinned => fixed.extend_from_slice(&[base, base + 1]),
                    WireEnd::Tensioned => {
                        fixed.push(base + 1);
                        if spec.tension > 0.0 {
                            end_forces.push((base, sign * spec.tension));
                        }
                    }
                    WireEnd::Free => {}
                }
            }
            for &xs in &spec.supports {
                let node = nearest_node(&node_x, xs);
                fixed.push(offset + 4 * node + 1);
            }
            let n_nodes = node_x.len();
            let lengths = elements.iter().map(CableElement::length).collect();
            wires.push(Wire {
                spec,
                offset,
                node_x,
                elements,
                lengths,
                masses,
                gravity,
                rayleigh: None,
            });
            offset += 4 * n_nodes;
        }
        fixed.sort_unstable();
        fixed.dedup();
        Ok(Self {
            wires,
            links: Vec::new(),
            point_masses: Vec::new(),
            point_loads: Vec::new(),
            end_forces,
            fixed,
            n_dofs: offset,
            q0,
            q_start: None,
            load_factor: 1.0,
            layout: None,
        })
    }

    /// Number of wire coordinates.
    pub fn n_dofs(&self) -> usize {
        self.n_dofs
    }

    /// Number of wires.
    pub fn n_wires(&self) -> usize {
        self.wires.len()
    }

    /// The initial coordinates: the straight, uniformly stretched reference configuration,
    /// unless replaced by [`Model::set_initial_coordinates`].
    pub fn initial_coordinates(&self) -> &[f64] {
        self.q_start.as_deref().unwrap_or(&self.q0)
    }

    /// The straight, uniformly stretched reference configuration, from which link
    /// elongations are measured (unaffected by [`Model::set_initial_coordinates`]).
    pub fn reference_coordinates(&self) -> &[f64] {
        &self.q0
    }

    /// Replaces the starting guess returned by [`Model::initial_coordinates`] (e.g. with a
    /// solved static state). The reference geometry of links, the zero of the potential
    /// energy and links added later are unaffected: they use
    /// [`Model::reference_coordinates`].
    ///
    /// # Errors
    /// [`AncfError::InvalidModel`] if `q` has the wrong length or a non-finite entry.
    pub fn set_initial_coordinates(&mut self, q: &[f64]) -> Result<()> {
        if q.len() != self.n_dofs {
            return Err(AncfError::InvalidModel(format!(
                "initial coordinates have {} entries, the model {}",
                q.len(),
                self.n_dofs
            )));
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(AncfError::InvalidModel(format!(
                "initial coordinate {i} is not finite ({})",
                q[i]
            )));
        }
        self.q_start = Some(q.to_vec());
        Ok(())
    }

    /// Fixed coordinates (sorted).
    pub fn fixed_dofs(&self) -> &[usize] {
        &self.fixed
    }

    /// The wire's specification.
    pub fn wire_spec(&self, wire: usize) -> Option<&WireSpec> {
        self.wires.get(wire).map(|w| &w.spec)
    }

    /// Reference x of the nodes of a wire.
    pub fn node_positions(&self, wire: usize) -> Option<&[f64]> {
        self.wires.get(wire).map(|w| w.node_x.as_slice())
    }

    /// The coordinates ordered by the reference x of their nodes (`order[new] = old`):
    /// the nodes of all wires sorted by x, wires in index order at equal x, each node's four
    /// coordinates together. An ordering candidate for the band solvers: wires whose nodes
    /// share their x (a catenary's messenger and contact wire, joined by droppers) are
    /// interleaved node by node, which bounds the half-bandwidth by the widest coupling along
    /// x: 11, as an element couples node k of its wire with node k + 1, eight positions on
    /// (a dropper at a node couples two heights four positions apart), whatever the
    /// graph's level structure (reverse Cuthill–McKee gives 18 to 19 on the EN 50318
    /// catenary because the stub of one wire before its first dropper folds back into the
    /// levels of the other).
    pub fn dofs_by_position(&self) -> Vec<usize> {
        let mut nodes: Vec<(f64, usize, usize)> = self
            .wires
            .iter()
            .enumerate()
            .flat_map(|(w, wire)| {
                wire.node_x
                    .iter()
                    .enumerate()
                    .map(move |(k, &x)| (x, w, wire.offset + 4 * k))
            })
            .collect();
        nodes.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut order = Vec::with_capacity(self.n_dofs);
        let mut seen = vec![false; self.n_dofs];
        for &(_, _, first) in &nodes {
            let last = (first + 4).min(self.n_dofs);
            for (dof, s) in seen.iter_mut().enumerate().take(last).skip(first) {
                if !*s {
                    *s = true;
                    order.push(dof);
                }
            }
        }
        order.extend((0..self.n_dofs).filter(|&d| !seen[d]));
        order
    }

    /// Weights of the coordinates in a Newton increment test, m per unit: 1 for the
    /// positions `x`, `z` of a node, and for its slopes `∂x/∂s`, `∂z/∂s` a quarter of the
    /// longer of its elements. A slope increment `δ` at a node moves the position field of
    /// its elements by at most `h/4·δ` (the cubic Hermite shape function of a slope is
    /// `h·ξ(1 − ξ)²`, and the two slopes of an element together reach `h·ξ(1 − ξ) ≤ h/4`),
    /// so the weighted maximum norm of an increment bounds the largest displacement of the
    /// wire it makes within a factor of 2 (`‖Δr‖∞ ≤ ‖Δq_pos‖∞ + h/4·‖Δq_slope‖∞`).
    pub fn increment_weights(&self) -> Vec<f64> {
        let mut w = vec![1.0; self.n_dofs];
        for wire in &self.wires {
            let nn = wire.node_x.len();
            for k in 0..nn {
                let left = if k > 0 {
                    wire.node_x[k] - wire.node_x[k - 1]
                } else {
                    0.0
                };
                let right = if k + 1 < nn {
                    wire.node_x[k + 1] - wire.node_x[k]
                } else {
                    0.0
                };
                let h = left.max(right);
                for d in [2, 3] {
                    if let Some(x) = w.get_mut(wire.offset + 4 * k + d) {
                        *x = 0.25 * h;
                    }
                }
            }
        }
        w
    }

    /// Index of the first coordinate of a wire.
    pub fn wire_offset(&self, wire: usize) -> Option<usize> {
        self.wires.get(wire).map(|w| w.offset)
    }

    /// Number of elements of a wire.
    pub fn n_elements(&self, wire: usize) -> usize {
        self.wires.get(wire).map_or(0, |w| w.elements.len())
    }

    /// An element of a wire.
    pub fn element(&self, wire: usize, element: usize) -> Option<&CableElement> {
        self.wires.get(wire).and_then(|w| w.elements.get(element))
    }

    /// Global coordinate index of the vertical position of the node nearest to `x`.
    pub fn vertical_dof_near(&self, wire: usize, x: f64) -> Option<usize> {
        let w = self.wires.get(wire)?;
        Some(w.offset + 4 * nearest_node(&w.node_x, x) + 1)
    }

    /// Locates a material point by its reference x.
    pub fn locate(&self, point: WirePoint) -> Result<Located> {
        let w = self
            .wires
            .get(point.wire)
            .ok_or_else(|| AncfError::InvalidModel(format!("no wire with index {}", point.wire)))?;
        let xs = &w.node_x;
        let (x0, x1) = (xs[0], xs[xs.len() - 1]);
        let tol = 1e-9 * (x1 - x0);
        if !(point.x >= x0 - tol && point.x <= x1 + tol) {
            return Err(AncfError::invalid(
                &format!("{}.point", w.spec.name),
                point.x,
                &format!("within [{x0}, {x1}]"),
            ));
        }
        let i = match xs.partition_point(|&x| x <= point.x) {
            0 => 0,
            k => (k - 1).min(xs.len() - 2),
        };
        let xi = ((point.x - xs[i]) / (xs[i + 1] - xs[i])).clamp(0.0, 1.0);
        Ok(Located {
            wire: point.wire,
            element: i,
            xi,
            first_dof: w.offset + 4 * i,
        })
    }

    fn vertical_gradient(&self, at: &Located) -> Vec8 {
        let s = self.wires[at.wire].elements[at.element].shape(at.xi);
        let mut g = Vec8::zeros();
        for k in 0..4 {
            g[2 * k + 1] = s[k];
        }
        g
    }

    /// Adds a vertical spring-damper link; returns its index.
    pub fn add_link(&mut self, spec: LinkSpec) -> Result<usize> {
        for (name, v) in [("stiffness", spec.stiffness), ("damping", spec.damping)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(AncfError::invalid(
                    &format!("link.{name}"),
                    v,
                    "a finite number >= 0",
                ));
            }
        }
        if !spec.preload.is_finite() {
            return Err(AncfError::invalid("link.preload", spec.preload, "finite"));
        }
        let bottom = self.locate(spec.bottom)?;
        let g_bottom = self.vertical_gradient(&bottom);
        let z_bottom0 = g_bottom.dot(&self.element_vector(&self.q0, &bottom));
        let (top, g_top, z_top0) = match spec.top {
            LinkTop::Anchor => (None, Vec8::zeros(), 0.0),
            LinkTop::Wire(p) => {
                let at = self.locate(p)?;
                let g = self.vertical_gradient(&at);
                let z = g.dot(&self.element_vector(&self.q0, &at));
                (Some(at), g, z)
            }
        };
        self.links.push(Link {
            spec,
            bottom,
            top,
            g_bottom,
            g_top,
            z_bottom0,
            z_top0,
        });
        self.layout = None;
        Ok(self.links.len() - 1)
    }

    /// Adds a lumped mass at a material point (clamps, steady arms); it also carries weight.
    pub fn add_point_mass(&mut self, at: WirePoint, mass: f64) -> Result<()> {
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(AncfError::invalid(
                "point_mass.mass",
                mass,
                "a finite number >= 0",
            ));
        }
        let loc = self.locate(at)?;
        let el = &self.wires[loc.wire].elements[loc.element];
        let s = el.shape(loc.xi);
        let mut m = Mat8::zeros();
        for a in 0..4 {
            for b in 0..4 {
                let v = mass * s[a] * s[b];
                m[(2 * a, 2 * b)] = v;
                m[(2 * a + 1, 2 * b + 1)] = v;
            }
        }
        let weight = el.point_load(
            loc.xi,
            Vector2::new(0.0, -mass * self.wires[loc.wire].spec.gravity),
        );
        self.point_masses.push(PointMass {
            at: loc,
            mass,
            matrix: m,
            weight,
        });
        Ok(())
    }

    /// Adds a constant applied force (scaled by the load factor in statics).
    pub fn add_point_load(&mut self, at: WirePoint, force: Vector2<f64>) -> Result<()> {
        let loc = self.locate(at)?;
        let f = self.wires[loc.wire].elements[loc.element].point_load(loc.xi, force);
        self.point_loads.push(PointLoad { at: loc, force: f });
        Ok(())
    }

    /// Number of links.
    pub fn n_links(&self) -> usize {
        self.links.len()
    }

    /// The specification of a link (with its current preload).
    pub fn link_spec(&self, link: usize) -> Option<&LinkSpec> {
        self.links.get(link).map(|l| &l.spec)
    }

    /// Sets a link's preload (its tension at the reference geometry), N; the pattern and the
    /// reference geometry are unchanged.
    ///
    /// # Errors
    /// [`AncfError::InvalidModel`] for a missing link, [`AncfError::InvalidParameter`]
    /// (`link.preload`) for a non-finite value.
    pub fn set_link_preload(&mut self, link: usize, preload: f64) -> Result<()> {
        if !preload.is_finite() {
            return Err(AncfError::invalid("link.preload", preload, "finite"));
        }
        let n = self.links.len();
        let l = self.links.get_mut(link).ok_or_else(|| {
            AncfError::InvalidModel(format!("no link {link} (the model has {n})"))
        })?;
        l.spec.preload = preload;
        Ok(())
    }

    /// Gives wire `wire` Rayleigh damping `C = α·M + β·K₀`: `M` its consistent mass matrix
    /// plus the point masses on it, `K₀` its elements' tangent stiffness ∂f/∂q at the state
    /// `q` (normally the static state of the line under its own weight), with `v = 0`
    /// (elastic and geometric stiffness; links, drag and the Kelvin–Voigt rate terms are not
    /// in it). The matrices are computed here, once, and stay constant afterwards: the
    /// damping force is `C·v` and its velocity Jacobian `C`, in [`Model::force`] and
    /// [`Model::add_force_jacobian`], without allocation.
    ///
    /// For a mode `φ` of the wire alone (`K₀φ = ω²Mφ`) the damping ratio is
    /// `ζ = α/(2ω) + β·ω/2` ([`rayleigh_coefficients`] inverts this for two modes). Modes
    /// that also stretch links (holders, droppers) get less than that from the wire's β, as
    /// `K₀` has no link stiffness; the links have their own dampers. Call it after adding the
    /// point masses of the wire; `α = β = 0` removes the damping.
    ///
    /// # Errors
    /// [`AncfError::InvalidModel`] for a missing wire or a state of the wrong length;
    /// [`AncfError::InvalidParameter`] (`<wire>.rayleigh_alpha`, `<wire>.rayleigh_beta`) for
    /// a negative or non-finite coefficient.
    pub fn set_rayleigh_damping(
        &mut self,
        wire: usize,
        alpha: f64,
        beta: f64,
        q: &[f64],
    ) -> Result<()> {
        let n_wires = self.wires.len();
        let w = self.wires.get(wire).ok_or_else(|| {
            AncfError::InvalidModel(format!("no wire {wire} (the model has {n_wires})"))
        })?;
        for (name, v) in [("rayleigh_alpha", alpha), ("rayleigh_beta", beta)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(AncfError::invalid(
                    &format!("{}.{name}", w.spec.name),
                    v,
                    "a finite number >= 0",
                ));
            }
        }
        if q.len() != self.n_dofs {
            return Err(AncfError::InvalidModel(format!(
                "the damping state has {} entries, the model {}",
                q.len(),
                self.n_dofs
            )));
        }
        if alpha == 0.0 && beta == 0.0 {
            self.wires[wire].rayleigh = None;
            return Ok(());
        }
        let rest = [0.0; 8];
        let mut matrices = Vec::with_capacity(w.elements.len());
        for (i, el) in w.elements.iter().enumerate() {
            let o = w.offset + 4 * i;
            let e: &[f64; 8] = q[o..o + 8]
                .try_into()
                .map_err(|_| AncfError::InvalidModel("state vector too short".into()))?;
            let mut k = Mat8::zeros();
            el.add_scaled_jacobian(&w.spec.section, 0.0, 1.0, 0.0, e, &rest, &mut k);
            matrices.push(w.masses[i] * alpha + k * beta);
        }
        for pm in self.point_masses.iter().filter(|p| p.at.wire == wire) {
            matrices[pm.at.element] += pm.matrix * alpha;
        }
        self.wires[wire].rayleigh = Some(Rayleigh {
            alpha,
            beta,
            matrices,
        });
        Ok(())
    }

    /// The Rayleigh coefficients `(α, β)` of a wire (`None`: no Rayleigh damping).
    pub fn rayleigh_damping(&self, wire: usize) -> Option<(f64, f64)> {
        self.wires
            .get(wire)
            .and_then(|w| w.rayleigh.as_ref())
            .map(|r| (r.alpha, r.beta))
    }

    /// Sum of the lumped point masses, kg.
    pub fn point_mass_total(&self) -> f64 {
        self.point_masses.iter().map(|p| p.mass).sum()
    }

    /// The 8 coordinates of the element holding `at`.
    pub fn element_vector(&self, q: &[f64], at: &Located) -> Vec8 {
        Vec8::from_column_slice(&q[at.first_dof..at.first_dof + 8])
    }

    /// Vertical position of a located point.
    pub fn height(&self, q: &[f64], at: &Located) -> f64 {
        self.vertical_gradient(at).dot(&self.element_vector(q, at))
    }

    /// Elongation δ and tension N of a link in state (q, v).
    pub fn link_state(&self, link: usize, q: &[f64], v: &[f64]) -> Option<(f64, f64)> {
        let l = self.links.get(link)?;
        let (d, dd) = self.link_elongation(l, q, v);
        Some((d, self.link_force(l, d, dd).0))
    }

    fn link_elongation(&self, l: &Link, q: &[f64], v: &[f64]) -> (f64, f64) {
        let eb = self.element_vector(q, &l.bottom);
        let vb = self.element_vector(v, &l.bottom);
        let (mut d, mut dd) = (-(l.g_bottom.dot(&eb) - l.z_bottom0), -l.g_bottom.dot(&vb));
        if let Some(top) = &l.top {
            d += l.g_top.dot(&self.element_vector(q, top)) - l.z_top0;
            dd += l.g_top.dot(&self.element_vector(v, top));
        }
        (d, dd)
    }

    /// (N, active) for a link with elongation d and rate dd.
    fn link_force(&self, l: &Link, d: f64, dd: f64) -> (f64, bool) {
        let spring = self.load_factor * l.spec.preload + l.spec.stiffness * d;
        if l.spec.slack && spring <= 0.0 {
            (0.0, false)
        } else {
            (spring + l.spec.damping * dd, true)
        }
    }

    /// Pattern entries of the wire model (element blocks, link couplings).
    pub fn pattern_entries(&self) -> Vec<(usize, usize)> {
        self.pattern_entries_with(0).unwrap_or_default()
    }

    /// [`Model::pattern_entries`] in a vector with room for `extra` further entries (a
    /// caller's couplings), reserved up front.
    ///
    /// # Errors
    /// [`AncfError::OutOfMemory`] if the entries cannot be allocated.
    pub fn pattern_entries_with(&self, extra: usize) -> Result<Vec<(usize, usize)>> {
        let elements: usize = self.wires.iter().map(|w| w.elements.len()).sum();
        let link_entries: usize = self
            .links
            .iter()
            .map(|l| if l.top.is_some() { 256 } else { 64 })
            .sum();
        let len = elements
            .saturating_mul(64)
            .saturating_add(link_entries)
            .saturating_add(extra);
        let mut entries = try_with_capacity(len, "the sparsity pattern's entries")?;
        for w in &self.wires {
            for i in 0..w.elements.len() {
                let dofs: Vec<usize> = (w.offset + 4 * i..w.offset + 4 * i + 8).collect();
                push_block(&mut entries, &dofs);
            }
        }
        for l in &self.links {
            push_block(&mut entries, &self.link_dofs(l));
        }
        Ok(entries)
    }

    /// The coordinates a link couples, with `G = ∂δ/∂q` on each: those of its elements on
    /// which its vertical gradient is not zero. A link at a node (the catenary's droppers,
    /// the mesh has a node at each) moves with that node's height alone, so it couples two
    /// coordinates, not the sixteen of its two elements; a wider block would only widen the
    /// band with zeros (the nonlinear LU's half-bandwidth on a catenary: 15 with the whole
    /// elements, 11 with the gradient's support).
    fn link_gradient(&self, l: &Link) -> Vec<(usize, f64)> {
        let mut out: Vec<(usize, f64)> = (0..8)
            .filter(|&k| l.g_bottom[k] != 0.0)
            .map(|k| (l.bottom.first_dof + k, -l.g_bottom[k]))
            .collect();
        if let Some(t) = &l.top {
            out.extend(
                (0..8)
                    .filter(|&k| l.g_top[k] != 0.0)
                    .map(|k| (t.first_dof + k, l.g_top[k])),
            );
        }
        out
    }

    fn link_dofs(&self, l: &Link) -> Vec<usize> {
        self.link_gradient(l).into_iter().map(|(d, _)| d).collect()
    }

    /// Computes the positions of the model's blocks in `pattern`, which must contain
    /// [`Model::pattern_entries`]. Call again whenever the pattern changes.
    pub fn attach_pattern(&mut self, pattern: &SparsityPattern) -> Result<()> {
        let find = |r: usize, c: usize| -> Result<usize> {
            pattern
                .find(r, c)
                .ok_or_else(|| AncfError::InvalidModel(format!("pattern lacks entry ({r}, {c})")))
        };
        let mut elements = Vec::with_capacity(self.wires.len());
        for w in &self.wires {
            let mut pos = try_with_capacity(w.elements.len(), "the element layout")?;
            for i in 0..w.elements.len() {
                let base = w.offset + 4 * i;
                let mut p = [0usize; 64];
                for c in 0..8 {
                    for r in 0..8 {
                        p[8 * c + r] = find(base + r, base + c)?;
                    }
                }
                pos.push(p);
            }
            elements.push(pos);
        }
        let mut links = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let dofs = self.link_dofs(l);
            let mut p = Vec::with_capacity(dofs.len() * dofs.len());
            for &c in &dofs {
                for &r in &dofs {
                    p.push(find(r, c)?);
                }
            }
            links.push(p);
        }
        let mut masses = Vec::with_capacity(self.point_masses.len());
        for pm in &self.point_masses {
            let base = pm.at.first_dof;
            let mut p = [0usize; 64];
            for c in 0..8 {
                for r in 0..8 {
                    p[8 * c + r] = find(base + r, base + c)?;
                }
            }
            masses.push(p);
        }
        self.layout = Some(Layout {
            nnz: pattern.nnz(),
            elements,
            links,
            masses,
        });
        Ok(())
    }

    fn layout(&self, nnz: usize) -> Result<&Layout> {
        match &self.layout {
            Some(l) if l.nnz == nnz => Ok(l),
            _ => Err(AncfError::InvalidModel(
                "the model is not attached to this sparsity pattern (call attach_pattern)".into(),
            )),
        }
    }

    /// Adds the mass matrix into `values` (on the attached pattern).
    pub fn add_mass(&self, values: &mut [f64]) -> Result<()> {
        let layout = self.layout(values.len())?;
        for (w, pos) in self.wires.iter().zip(&layout.elements) {
            for (m, p) in w.masses.iter().zip(pos) {
                for (k, &idx) in p.iter().enumerate() {
                    values[idx] += m[(k % 8, k / 8)];
                }
            }
        }
        for (pm, p) in self.point_masses.iter().zip(&layout.masses) {
            for (k, &idx) in p.iter().enumerate() {
                values[idx] += pm.matrix[(k % 8, k / 8)];
            }
        }
        Ok(())
    }

    /// Sets the factor that scales gravity, link preloads and point loads.
    pub fn set_load_factor(&mut self, lambda: f64) {
        self.load_factor = lambda;
    }

    /// Writes the wire part of `f(q, v)` into `f[..n_dofs]` (the rest of `f` is untouched).
    pub fn force(&self, q: &[f64], v: &[f64], f: &mut [f64]) -> Result<()> {
        f[..self.n_dofs].iter_mut().for_each(|x| *x = 0.0);
        let lf = self.load_factor;
        for w in &self.wires {
            for (i, g) in w.gravity.iter().enumerate() {
                let o = w.offset + 4 * i;
                for (fk, gk) in f[o..o + 8].iter_mut().zip(g.iter()) {
                    *fk -= lf * gk;
                }
            }
            let range = w.offset..w.offset + 4 * w.n_nodes();
            let short = || AncfError::InvalidModel("state vector shorter than the model".into());
            crate::element_batch::add_wire_forces(
                &w.spec.section,
                w.spec.drag_coefficient,
                &w.lengths,
                q.get(range.clone()).ok_or_else(short)?,
                v.get(range.clone()).ok_or_else(short)?,
                f.get_mut(range.clone()).ok_or_else(short)?,
            )?;
            if let Some(r) = &w.rayleigh {
                let vw = v.get(range.clone()).ok_or_else(short)?;
                let fw = f.get_mut(range).ok_or_else(short)?;
                for (i, c) in r.matrices.iter().enumerate() {
                    let ve = &vw[4 * i..4 * i + 8];
                    let fe = &mut fw[4 * i..4 * i + 8];
                    for (col, &vc) in ve.iter().enumerate() {
                        if vc != 0.0 {
                            for (row, fr) in fe.iter_mut().enumerate() {
                                *fr += c[(row, col)] * vc;
                            }
                        }
                    }
                }
            }
        }
        for pm in &self.point_masses {
            for k in 0..8 {
                f[pm.at.first_dof + k] -= lf * pm.weight[k];
            }
        }
        for pl in &self.point_loads {
            for k in 0..8 {
                f[pl.at.first_dof + k] -= lf * pl.force[k];
            }
        }
        for &(dof, force) in &self.end_forces {
            f[dof] -= force;
        }
        for l in &self.links {
            let (d, dd) = self.link_elongation(l, q, v);
            let (n, _) = self.link_force(l, d, dd);
            if n != 0.0 {
                for k in 0..8 {
                    f[l.bottom.first_dof + k] -= n * l.g_bottom[k];
                }
                if let Some(t) = &l.top {
                    for k in 0..8 {
                        f[t.first_dof + k] += n * l.g_top[k];
                    }
                }
            }
        }
        Ok(())
    }

    /// Adds `ck·∂f/∂q + cv·∂f/∂v` of the wire part into `values` (on the attached pattern).
    pub fn add_force_jacobian(
        &self,
        q: &[f64],
        v: &[f64],
        ck: f64,
        cv: f64,
        values: &mut [f64],
    ) -> Result<()> {
        let layout = self.layout(values.len())?;
        let mut ke = Mat8::zeros();
        for (w, pos) in self.wires.iter().zip(&layout.elements) {
            let sec = &w.spec.section;
            let drag = w.spec.drag_coefficient;
            for (i, el) in w.elements.iter().enumerate() {
                let o = w.offset + 4 * i;
                let e: &[f64; 8] = q
                    .get(o..o + 8)
                    .and_then(|x| x.try_into().ok())
                    .ok_or_else(|| AncfError::InvalidModel("state vector too short".into()))?;
                let ed: &[f64; 8] = v
                    .get(o..o + 8)
                    .and_then(|x| x.try_into().ok())
                    .ok_or_else(|| AncfError::InvalidModel("velocity vector too short".into()))?;
                ke.fill(0.0);
                el.add_scaled_jacobian(sec, drag, ck, cv, e, ed, &mut ke);
                if let (Some(r), true) = (&w.rayleigh, cv != 0.0) {
                    ke += r.matrices[i] * cv;
                }
                let p = &pos[i];
                for c in 0..8 {
                    for r in 0..8 {
                        values[p[8 * c + r]] += ke[(r, c)];
                    }
                }
            }
        }
        for (l, p) in self.links.iter().zip(&layout.links) {
            let (d, dd) = self.link_elongation(l, q, v);
            let (_, active) = self.link_force(l, d, dd);
            if !active {
                continue;
            }
            let coef = ck * l.spec.stiffness + cv * l.spec.damping;
            if coef == 0.0 {
                continue;
            }
            // G = ∂δ/∂q (−g_bottom on the bottom element, +g_top on the top one) on the
            // coordinates of its support, in the order of the pattern's block. The link
            // force on the coordinates is f = N·G, so ∂f/∂q = k·G·Gᵀ and ∂f/∂v = c·G·Gᵀ.
            let (bottom, top) = (&l.g_bottom, &l.g_top);
            let grad = bottom.iter().filter(|g| **g != 0.0).map(|g| -g).chain(
                l.top
                    .iter()
                    .flat_map(|_| top.iter().filter(|g| **g != 0.0).copied()),
            );
            let n = grad.clone().count();
            for (c, gc) in grad.clone().enumerate() {
                for (r, gr) in grad.clone().enumerate() {
                    values[p[n * c + r]] += coef * gr * gc;
                }
            }
        }
        Ok(())
    }

    /// Kinetic energy ½ vᵀ M v of the wires and point masses, J.
    pub fn kinetic_energy(&self, v: &[f64]) -> f64 {
        let mut t = 0.0;
        for w in &self.wires {
            for (i, m) in w.masses.iter().enumerate() {
                let o = w.offset + 4 * i;
                let ve = Vec8::from_column_slice(&v[o..o + 8]);
                t += 0.5 * ve.dot(&(m * ve));
            }
        }
        for pm in &self.point_masses {
            let ve = self.element_vector(v, &pm.at);
            t += 0.5 * ve.dot(&(pm.matrix * ve));
        }
        t
    }

    /// Potential energy: strain energy, minus the work potential of gravity, point loads and
    /// end forces, plus ½kδ² + preload·δ of the links that are not slack, J.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let lf = self.load_factor;
        let mut u = 0.0;
        for w in &self.wires {
            for (i, el) in w.elements.iter().enumerate() {
                let o = w.offset + 4 * i;
                let e = Vec8::from_column_slice(&q[o..o + 8]);
                u += el.strain_energy(&w.spec.section, &e);
                let e0 = Vec8::from_column_slice(&self.q0[o..o + 8]);
                u -= lf * w.gravity[i].dot(&(e - e0));
            }
        }
        for pm in &self.point_masses {
            let d = self.element_vector(q, &pm.at) - self.element_vector(&self.q0, &pm.at);
            u -= lf * pm.weight.dot(&d);
        }
        for pl in &self.point_loads {
            let d = self.element_vector(q, &pl.at) - self.element_vector(&self.q0, &pl.at);
            u -= lf * pl.force.dot(&d);
        }
        for &(dof, force) in &self.end_forces {
            u -= force * (q[dof] - self.q0[dof]);
        }
        let zero = vec![0.0; q.len()];
        for l in &self.links {
            let (d, _) = self.link_elongation(l, q, &zero);
            let (_, active) = self.link_force(l, d, 0.0);
            if active {
                u += 0.5 * l.spec.stiffness * d * d + lf * l.spec.preload * d;
            }
        }
        u
    }

    /// Axial force N = EA·ε at local coordinate `xi` of an element, N.
    pub fn axial_force(&self, q: &[f64], wire: usize, element: usize, xi: f64) -> Option<f64> {
        let w = self.wires.get(wire)?;
        let el = w.elements.get(element)?;
        let o = w.offset + 4 * element;
        let e = Vec8::from_column_slice(&q[o..o + 8]);
        Some(w.spec.section.axial_stiffness * el.axial_strain(&e, xi))
    }

    /// A residual scale for the Newton test: the largest of the tensions, the total weight and
    /// the applied point loads, N.
    pub fn force_scale(&self) -> f64 {
        let mut s: f64 = 1.0;
        for w in &self.wires {
            s = s.max(w.spec.tension);
            let len = w.node_x[w.n_nodes() - 1] - w.node_x[0];
            s = s.max(w.spec.section.mass_per_length * w.spec.gravity * len);
        }
        let applied: f64 = self.point_loads.iter().map(|p| p.force.abs().sum()).sum();
        s.max(applied)
    }
    /// Round-off error of the element forces, N: absolute coordinates carry an error of about
    /// `ε_mach·|x|`, which an element turns into an axial-force error of about
    /// `EA·ε_mach·|x|/L` (1.6e-5 N for the paper's wire at x = 1 km with 0.25 m elements).
    pub fn force_round_off(&self) -> f64 {
        let mut e: f64 = 0.0;
        for w in &self.wires {
            let x_max = w.node_x.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
            let l_min = w.lengths.iter().fold(f64::INFINITY, |m, &l| m.min(l));
            if l_min.is_finite() && l_min > 0.0 {
                e = e.max(w.spec.section.axial_stiffness * f64::EPSILON * x_max / l_min);
            }
        }
        e
    }
}

/// Rayleigh coefficients `(α, β)` that give the damping ratio `zeta1` at `f1` Hz and `zeta2`
/// at `f2` Hz: the solution of `ζᵢ = α/(2ωᵢ) + β·ωᵢ/2` with `ωᵢ = 2π·fᵢ`,
///
/// ```text
/// β = 2·(ζ₂ω₂ − ζ₁ω₁)/(ω₂² − ω₁²),   α = 2·ω₁ω₂·(ζ₁ω₂ − ζ₂ω₁)/(ω₂² − ω₁²)
/// ```
///
/// Between the two frequencies the ratio is below the larger of the two, outside them it
/// grows (as 1/ω below, as ω above).
///
/// # Errors
/// [`AncfError::InvalidParameter`] naming `zeta1`, `zeta2` (finite, in [0, 1)), `f1`, `f2`
/// (finite, > 0, different), or `zeta1`/`zeta2` when the pair needs a negative
/// coefficient (ζ falling faster than 1/ω or rising faster than ω between the frequencies).
pub fn rayleigh_coefficients(zeta1: f64, f1: f64, zeta2: f64, f2: f64) -> Result<(f64, f64)> {
    for (name, z) in [("zeta1", zeta1), ("zeta2", zeta2)] {
        if !(z.is_finite() && (0.0..1.0).contains(&z)) {
            return Err(AncfError::invalid(name, z, "a damping ratio in [0, 1)"));
        }
    }
    for (name, f) in [("f1", f1), ("f2", f2)] {
        if !(f.is_finite() && f > 0.0) {
            return Err(AncfError::invalid(name, f, "a frequency > 0 Hz"));
        }
    }
    if (f2 - f1).abs() <= 1e-12 * f1.max(f2) {
        return Err(AncfError::invalid(
            "f2",
            f2,
            &format!("a frequency different from f1 = {f1} Hz"),
        ));
    }
    let (w1, w2) = (
        2.0 * std::f64::consts::PI * f1,
        2.0 * std::f64::consts::PI * f2,
    );
    let den = w2 * w2 - w1 * w1;
    let beta = 2.0 * (zeta2 * w2 - zeta1 * w1) / den;
    let alpha = 2.0 * w1 * w2 * (zeta1 * w2 - zeta2 * w1) / den;
    // Round-off around an exactly proportional pair (ζ ∝ ω or ζ ∝ 1/ω) must not fail.
    let tiny = 1e-12 * (zeta1.max(zeta2) + f64::MIN_POSITIVE);
    let alpha = if alpha < 0.0 && alpha > -tiny * w1.min(w2) {
        0.0
    } else {
        alpha
    };
    let beta = if beta < 0.0 && beta > -tiny / w1.max(w2) {
        0.0
    } else {
        beta
    };
    if alpha < 0.0 || beta < 0.0 {
        let (coef, value) = if alpha < 0.0 {
            ("alpha", alpha)
        } else {
            ("beta", beta)
        };
        return Err(AncfError::invalid(
            if f1 < f2 { "zeta2" } else { "zeta1" },
            if f1 < f2 { zeta2 } else { zeta1 },
            &format!(
                "a damping ratio that keeps both coefficients >= 0 (this pair gives {coef} = \
                 {value:.4e}): between f1 and f2 the ratio may change at most in proportion \
                 to the frequency (beta only) or to its inverse (alpha only)"
            ),
        ));
    }
    Ok((alpha, beta))
}

fn nearest_node(node_x: &[f64], x: f64) -> usize {
    let mut best = 0;
    let mut dist = f64::INFINITY;
    for (i, &xi) in node_x.iter().enumerate() {
        let d = (xi - x).abs();
        if d < dist {
            dist = d;
            best = i;
        }
    }
    best
}

//! The compiler's product and the engine's only input.
//!
//! A [`Program`] holds the network's configuration and, per loss term, a [`TermProgram`]: the
//! term's tape (which carries its level: points, or groups for integral terms), the sites
//! where it reads the network (the term's own points, or explicit coordinates such as
//! `h(x_front, t)`) with the jets each needs, and where each tape leaf finds its column in the
//! network's output. Everything the engine would otherwise have to learn from the spec is
//! decided here, and anything it could not compute is a [`CompileError`] here.

use super::jets::{JetSet, JetSetError, sorted_set};
use super::network::{NetConfig, net_config};
use super::tape::{Tape, lower_term};
use crate::expr::Id;
use crate::expr::eval::PointEval;
use crate::lang::Model;
use crate::lang::model::PointSet;

/// What the engine runs: the network and every loss term of a model, in the model's order.
#[derive(Clone, Debug)]
pub struct Program {
    /// The network's shape, input box and nonlinearity.
    pub net: NetConfig,
    /// One program per loss term.
    pub terms: Vec<TermProgram>,
}

/// One term (or one field, for evaluation) compiled for the engine.
#[derive(Clone, Debug)]
pub struct TermProgram {
    /// The term's name (or the field's), for messages.
    pub name: String,
    /// The term's tape.
    pub tape: Tape,
    /// The sites where the term reads the network, site 0 (its own points) first if read.
    pub sites: Vec<SiteProgram>,
    /// For each tape leaf, in the tape's order: where its column is.
    pub leaves: Vec<LeafSlot>,
    /// Coordinates of the domain (the width of a site's coordinate evaluation).
    pub n_coords: usize,
}

/// One place where a term evaluates the network.
#[derive(Clone, Debug)]
pub struct SiteProgram {
    /// The graph's site index (0: the term's own points).
    pub site: usize,
    /// The jets the network computes there.
    pub jets: JetSet,
    /// For an explicit site, its coordinates as functions of the term's point (coordinates,
    /// data columns, window); `None` at the term's own points.
    pub coords: Option<PointEval>,
}

/// Where a tape leaf's column is in the network's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LeafSlot {
    /// Index into [`TermProgram::sites`].
    pub site: usize,
    /// Network output.
    pub output: usize,
    /// Jet component within the site's [`SiteProgram::jets`].
    pub comp: usize,
}

/// What the compiler cannot turn into a program the engine runs.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CompileError {
    /// A term needs jets the network does not compute.
    #[error("`{term}`: {source}")]
    Jets {
        /// The term or field.
        term: String,
        /// Why its jets are refused.
        source: JetSetError,
    },
    /// An explicit site's coordinates read the network or an integral.
    #[error(
        "`{term}`: the coordinates of a network evaluation must not read network outputs or integrals"
    )]
    SiteCoords {
        /// The term or field.
        term: String,
    },
}

impl Program {
    /// Compiles every loss term of a checked model.
    pub fn from_model(m: &Model) -> Result<Program, CompileError> {
        let terms = (0..m.losses.len())
            .map(|k| TermProgram::for_term(m, k))
            .collect::<Result<_, _>>()?;
        Ok(Program {
            net: net_config(m),
            terms,
        })
    }
}

impl TermProgram {
    /// Loss term `k` of the model.
    pub fn for_term(m: &Model, k: usize) -> Result<TermProgram, CompileError> {
        let t = &m.losses[k];
        let integral = matches!(t.points, PointSet::Slices { .. });
        let tape = lower_term(&m.graph, t.body, t.weight, t.gate, integral);
        TermProgram::from_tape(m, &t.name, tape)
    }

    /// Any expression of the model's graph at a term's own points (a field such as `h`, or a
    /// monitor), weight 1: the engine's body values are the field's values.
    pub fn for_field(m: &Model, name: &str, field: Id) -> Result<TermProgram, CompileError> {
        let mut g = m.graph.clone();
        let one = g.constant(1.0);
        let tape = lower_term(&g, field, one, None, false);
        TermProgram::from_tape(m, name, tape)
    }

    fn from_tape(m: &Model, name: &str, tape: Tape) -> Result<TermProgram, CompileError> {
        let mut site_ids: Vec<usize> = tape.leaves.iter().map(|l| l.site as usize).collect();
        site_ids.sort();
        site_ids.dedup();
        let mut sites = Vec::with_capacity(site_ids.len());
        for s in site_ids {
            let comps = (tape.leaves.iter())
                .filter(|l| l.site as usize == s)
                .map(|l| l.deriv)
                .collect();
            let jets = sorted_set(comps).map_err(|source| CompileError::Jets {
                term: name.into(),
                source,
            })?;
            let coords = match s {
                0 => None,
                _ => Some(
                    PointEval::new(&m.graph, &m.graph.sites[s].coords)
                        .map_err(|_| CompileError::SiteCoords { term: name.into() })?,
                ),
            };
            sites.push(SiteProgram {
                site: s,
                jets,
                coords,
            });
        }
        let leaves = (tape.leaves.iter())
            .map(|l| {
                let site = (sites.iter())
                    .position(|s| s.site == l.site as usize)
                    .expect("every leaf's site was collected above");
                let comp = (sites[site].jets.index_of(l.deriv))
                    .expect("every leaf's component is in its site's set");
                LeafSlot {
                    site,
                    output: l.output as usize,
                    comp,
                }
            })
            .collect();
        Ok(TermProgram {
            name: name.into(),
            tape,
            sites,
            leaves,
            n_coords: m.coords.len(),
        })
    }
}

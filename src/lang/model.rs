//! The checked problem: every name resolved, every expression lowered into one shared
//! [`Graph`]. Downstream stages (compile, train, fv, analysis) read only this.

use std::path::PathBuf;

use super::ast::Span;
use crate::expr::{Graph, Id};

/// A coordinate of the domain.
#[derive(Clone, Debug, PartialEq)]
pub struct Coord {
    /// Name (`x`, `t`).
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// Network activation functions the engine implements.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Activation {
    /// tanh
    Tanh,
    /// sin
    Sin,
    /// softplus (β = 1)
    Softplus,
    /// swish (SiLU): z · sigmoid(z)
    Swish,
    /// GELU in its tanh form: z/2 · (1 + tanh(√(2/π) (z + 0.044715 z³)))
    Gelu,
}

impl Activation {
    /// Spec name.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Sin => "sin",
            Activation::Softplus => "softplus",
            Activation::Swish => "swish",
            Activation::Gelu => "gelu",
        }
    }
}

/// What the first hidden layer sees of the (normalised) coordinates x̂.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Features {
    /// x̂ itself.
    #[default]
    Plain,
    /// Random Fourier features (Tancik et al. 2020): [sin(B x̂), cos(B x̂)] with a fixed
    /// `count` × n_in matrix B of N(0, scale²) entries, drawn from the seed with the weights
    /// and stored with them, never trained (its gradient is 0).
    Fourier {
        /// Rows of B (the features are twice as many).
        count: usize,
        /// Standard deviation of B's entries, in units of the normalised box [-1, 1].
        scale: f64,
    },
}

/// How hidden layer h's output a_h is made from its activation s_h = σ(W_h a_{h-1} + b_h).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Connections {
    /// a_h = s_h.
    #[default]
    Plain,
    /// a_h = s_h + a_{h-1} for h ≥ 1 (equal widths).
    Residual,
    /// The modified MLP of Wang, Teng & Perdikaris (2021): two encoders U = σ(W_U x + b_U),
    /// V = σ(W_V x + b_V) of the network's input x gate every layer,
    /// a_h = s_h ⊙ U + (1 − s_h) ⊙ V (equal widths).
    Modified,
}

impl Connections {
    /// The spec's word for it.
    pub fn word(self) -> &'static str {
        match self {
            Connections::Plain => "plain",
            Connections::Residual => "residual",
            Connections::Modified => "modified",
        }
    }
}

/// Weight initialisation schemes.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Init {
    /// Xavier/Glorot uniform weights, zero biases.
    Xavier,
}

/// The network of the spec.
#[derive(Clone, Debug, PartialEq)]
pub struct NetworkSpec {
    /// Coordinate index of each input.
    pub inputs: Vec<usize>,
    /// Raw output names.
    pub outputs: Vec<String>,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Activation.
    pub activation: Activation,
    /// Input embedding.
    pub features: Features,
    /// Connections between hidden layers.
    pub connections: Connections,
    /// Initialisation.
    pub init: Init,
}

impl NetworkSpec {
    /// Number of trained parameters (the layers' and encoders' weights and biases; the
    /// Fourier matrix is fixed and not counted).
    pub fn n_params(&self) -> usize {
        let embedded = match self.features {
            Features::Plain => self.inputs.len(),
            Features::Fourier { count, .. } => 2 * count,
        };
        let mut dims = vec![embedded];
        dims.extend(&self.hidden);
        dims.push(self.outputs.len());
        let layers: usize = dims.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        let encoders = match self.connections {
            Connections::Modified => 2 * (embedded + 1) * self.hidden.first().copied().unwrap_or(0),
            _ => 0,
        };
        layers + encoders
    }
}

/// A named residual `lhs - rhs`.
#[derive(Clone, Debug)]
pub struct Equation {
    /// Name.
    pub name: String,
    /// The residual, expanded in network leaves.
    pub residual: Id,
    /// Where it was defined.
    pub span: Span,
}

/// A declared observation table.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// Name in the spec.
    pub name: String,
    /// Path as written in the spec.
    pub path_text: String,
    /// Path resolved against the spec's directory.
    pub path: PathBuf,
    /// Column names (declared, or read from the header).
    pub columns: Vec<String>,
    /// The table, if the file exists and parsed.
    pub table: Option<super::data::Table>,
    /// Where it was declared.
    pub span: Span,
}

/// A selection of rows of a dataset by the values of one column.
#[derive(Clone, Debug, PartialEq)]
pub struct RowSelect {
    /// Dataset index.
    pub dataset: usize,
    /// `Some((column, values))` selects the rows whose column equals one of the values;
    /// `None` selects every row.
    pub by: Option<(String, Vec<f64>)>,
    /// Where it was written.
    pub span: Span,
}

/// Where a loss term's points come from.
#[derive(Clone, Debug, PartialEq)]
pub enum PointSet {
    /// Uniform points in the domain (time limited to the window).
    Interior {
        /// Count.
        n: usize,
    },
    /// Points on the slice where coordinate `coord` equals `at`.
    Slice {
        /// The fixed coordinate.
        coord: usize,
        /// Its value.
        at: f64,
        /// Count.
        n: usize,
    },
    /// Data rows.
    Rows(RowSelect),
    /// At each selected data row, a uniform `grid`-point grid over coordinate `space`, at
    /// the row's value of the time coordinate (a column of the same name); the row's other
    /// columns are in scope at every point of its grid.
    RowsGrid {
        /// The rows.
        sel: RowSelect,
        /// Grid points per row.
        grid: usize,
        /// The gridded coordinate.
        space: usize,
        /// The time coordinate (and column).
        time: usize,
    },
    /// `times` sampled times, each with a uniform `grid`-point grid over coordinate `space`.
    Slices {
        /// Number of times.
        times: usize,
        /// One time in each of `times` equal sub-intervals of the window, instead of i.i.d.
        stratified: bool,
        /// Grid points per time.
        grid: usize,
        /// The gridded coordinate.
        space: usize,
        /// The sampled coordinate (time).
        time: usize,
    },
}

impl PointSet {
    /// Short description, e.g. `interior(12000)`.
    pub fn describe(&self, m: &Model) -> String {
        match self {
            PointSet::Interior { n } => format!("interior({n})"),
            PointSet::Slice { coord, at, n } => {
                format!(
                    "{} = {} ({n})",
                    m.coords[*coord].name,
                    crate::expr::print::fmt_num(*at)
                )
            }
            PointSet::Rows(sel) => {
                let ds = &m.datasets[sel.dataset];
                match &sel.by {
                    None => format!("rows({}) [all]", ds.name),
                    Some((col, vals)) => {
                        format!("rows({}, {col} in {} values)", ds.name, vals.len())
                    }
                }
            }
            PointSet::RowsGrid { sel, grid, .. } => {
                let rows = PointSet::Rows(sel.clone()).describe(m);
                format!("{rows} x grid({grid})")
            }
            PointSet::Slices {
                times,
                grid,
                stratified,
                ..
            } => {
                let how = if *stratified { ", stratified" } else { "" };
                format!("times({times}{how}) x grid({grid})")
            }
        }
    }
}

/// One term of the loss: `mean over points of weight * body`, over points passing `gate`.
#[derive(Clone, Debug)]
pub struct LossTerm {
    /// Name.
    pub name: String,
    /// Points.
    pub points: PointSet,
    /// Indicator selecting points/rows (e.g. `t <= window`).
    pub gate: Option<Id>,
    /// Per-point weight (coordinates, data columns, `window`).
    pub weight: Id,
    /// The body, expanded in network leaves.
    pub body: Id,
    /// Causal weights over time slabs (`causal(slabs = 16, eps = 1)`), if asked for.
    pub causal: Option<Causal>,
    /// Residual-based redraws of an interior term's points (`adaptive(every = 500, ...)`), if
    /// asked for; otherwise the points are drawn uniformly every step.
    pub adaptive: Option<Rad>,
    /// Where it was defined.
    pub span: Span,
}

/// Causal weights of a pointwise term (Wang, Sankaran & Perdikaris, "Respecting causality"):
/// its points are split by time into `slabs` equal slabs of the current window, and slab i's
/// points are weighted by exp(-eps · Σ_{j<i} L_j), L_j being slab j's mean of weight · body.
/// The weights are constants of the step: no gradient flows through them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Causal {
    /// Number of time slabs.
    pub slabs: usize,
    /// How fast a slab's weight falls with the loss before it.
    pub eps: f64,
}

/// Residual-based adaptive distribution of an interior term's points (RAD of Wu, Zhu, Tan,
/// Kartha & Lu 2023, "A comprehensive study of non-adaptive and residual-based adaptive
/// sampling for PINNs"): every `every` steps, `pool` points are drawn uniformly (time in the
/// window), the term's pointwise value ε = |weight · body · gate| is computed there with the
/// current network, and the term's n points are drawn from the pool with replacement with
/// probability ∝ ε^k / mean(ε^k) + c. They are kept until the next redraw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rad {
    /// Steps between redraws (at global steps that are multiples of it).
    pub every: u64,
    /// Uniform candidates per redraw (at least the term's count).
    pub pool: usize,
    /// Exponent of ε (> 0).
    pub k: f64,
    /// Uniform share of the density (≥ 0; large c tends to uniform sampling).
    pub c: f64,
    /// RAR-D (`add = m`): each redraw adds m points drawn by the density to the held ones,
    /// which start as n uniform points (and start again when the window moves); `None`: RAD,
    /// each redraw replaces the n points.
    pub add: Option<usize>,
}

/// Learning-rate schedule of an Adam phase.
#[derive(Clone, Debug, PartialEq)]
pub enum LrSchedule {
    /// Constant.
    Constant(f64),
    /// Cosine annealing from `from` to `to` over the phase.
    Cosine {
        /// Initial rate.
        from: f64,
        /// Final rate.
        to: f64,
    },
}

impl LrSchedule {
    /// The rate at a phase's first step.
    pub fn initial(&self) -> f64 {
        match *self {
            LrSchedule::Constant(lr) => lr,
            LrSchedule::Cosine { from, .. } => from,
        }
    }
}

/// The optimiser of a phase.
#[derive(Clone, Debug, PartialEq)]
pub enum Optimiser {
    /// Adam.
    Adam {
        /// Steps in the phase.
        steps: u64,
        /// Learning rate.
        lr: LrSchedule,
        /// Global gradient-norm clipping: a gradient longer than this is scaled down to it
        /// before Adam sees it (none when absent).
        clip: Option<f64>,
    },
    /// L-BFGS.
    Lbfgs {
        /// Maximum iterations.
        max_iter: u64,
        /// History size.
        history: usize,
        /// Strong-Wolfe line search (otherwise fixed step `lr`).
        strong_wolfe: bool,
        /// Gradient tolerance.
        tolerance_grad: f64,
        /// Loss / parameter change tolerance.
        tolerance_change: f64,
        /// Step length without line search / initial step.
        lr: f64,
    },
}

/// Curriculum windows of a phase.
#[derive(Clone, Debug, PartialEq)]
pub enum Windows {
    /// One window for the whole phase.
    Fixed(f64),
    /// Stages: (window, steps) pairs in order.
    Stages(Vec<(f64, u64)>),
}

/// One phase of the schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// Name.
    pub name: String,
    /// Optimiser.
    pub optimiser: Optimiser,
    /// Windows.
    pub windows: Windows,
    /// Active loss terms (indices); all when the spec does not say.
    pub losses: Vec<usize>,
    /// Points redrawn every step (false: one fixed batch).
    pub resample: bool,
    /// Adam steps over which the learning rate ramps linearly up to its schedule's value at
    /// the start of every stage (0: no warm-up). A window switch brings new points whose
    /// gradients Adam's second moments have not seen; the ramp keeps its first steps small.
    pub warmup: u64,
    /// Adam steps over which the window widens linearly from the previous stage's to this
    /// stage's, at the start of every stage but the first (0: the window jumps). A jump
    /// exposes the whole new interval at once, where the network has only extrapolated.
    pub ramp: u64,
    /// Term weights balanced by their gradient norms during the phase, if asked for.
    pub balance: Option<Balance>,
    /// A stage that ends once its loss stops falling (`until = plateau(...)`), its planned
    /// steps then a cap; `None`: every stage runs all its steps.
    pub until: Option<Plateau>,
    /// The network's GEMM operand precision in this phase (`precision = bf16`); `None`:
    /// the run's (`--precision`).
    pub precision: Option<OperandPrecision>,
    /// The params' learning rate as a multiple of the weights' at every step (1 unless the
    /// phase says `param_lr = r`: then r over the weights' initial rate; 0: `params = frozen`).
    pub param_rate: f64,
    /// Where it was defined.
    pub span: Span,
}

impl Phase {
    /// Whether the params stay as they are in this phase (`params = frozen`).
    pub fn params_frozen(&self) -> bool {
        self.param_rate == 0.0
    }
}

/// How a phase rounds the operands of the network's matrix products (`precision = ...`);
/// weights, optimiser state and every sum stay in the run's float type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperandPrecision {
    /// `f32`: the run's float type itself.
    Full,
    /// `bf16`: bfloat16 operands, float32 accumulation (AMX tiles or AVX-512 BF16).
    Bf16,
    /// `bf16x3`: each operand as two bfloat16 parts, three tile products.
    Bf16x3,
}

/// `until = plateau(every = n, drop = r)`: a stage of an Adam phase ends once, past its
/// window ramp, the mean total loss of its last `every` steps is not below (1 − r) times the
/// mean of the `every` steps before them. Checked every `every` steps; the stage's planned
/// steps cap it. The last stage ending so ends the phase.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Plateau {
    /// Steps per mean compared (not scaled by `--budget`, like `balance`'s `every`: a time
    /// of the optimiser's dynamics and of the sampling noise).
    pub every: u64,
    /// The relative drop of the mean that counts as still learning, in (0, 1).
    pub drop: f64,
}

/// Adaptive term weights from gradient norms (`balance = grad_norm(every = 100, alpha = 0.9)`;
/// Wang et al. 2023, the scheme of the jaxpi library): every `every` steps each active term's
/// weight is set towards mean_j ‖∇L_j‖ / ‖∇L_k‖, smoothed as λ ← alpha·λ + (1 − alpha)·new.
/// The weights multiply the terms' values in the total; history.csv keeps the raw values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Balance {
    /// Steps between updates (not scaled by `--budget`: a time of the optimiser's dynamics).
    pub every: u64,
    /// Smoothing of the weights, in [0, 1).
    pub alpha: f64,
}

/// The evaluation block.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The field whose edges are tracked (expanded in network leaves).
    pub edge_field: Option<Id>,
    /// Name of that field.
    pub edge_field_name: String,
    /// Edge threshold.
    pub threshold: f64,
    /// Edge sampling grid size.
    pub grid: usize,
    /// Held-out rows.
    pub holdout: Option<RowSelect>,
    /// Snapshot times for figures.
    pub snapshots: Vec<f64>,
    /// Exact solutions to compare fields with (`truth = exact(u = ...)`).
    pub truth: Vec<Truth>,
    /// A table of true values to compare fields with (`truth = csv("ref.csv")`).
    pub truth_table: Option<TruthTable>,
    /// Points per space coordinate where fields are compared with the truth.
    pub samples: usize,
    /// The reference solver the spec names (`reference = solver(role = value, ...)`), as
    /// written: the room of that solver decodes its roles (`fv::from_spec`).
    pub reference: Option<SolverCall>,
}

/// True values from a file, `truth = csv("ref.csv")`: a column per coordinate, then one per
/// field compared, for solutions with no closed form (a quadrature, a solver's output).
#[derive(Clone, Debug)]
pub struct TruthTable {
    /// The path as written in the spec.
    pub path_text: String,
    /// The rows.
    pub table: super::data::Table,
    /// For each coordinate of the domain, its column.
    pub coord_columns: Vec<usize>,
    /// The fields compared, in column order.
    pub fields: Vec<TruthColumn>,
}

/// One field of a [`TruthTable`].
#[derive(Clone, Debug)]
pub struct TruthColumn {
    /// The field (or network output), as the column names it.
    pub field: String,
    /// The field as the network computes it.
    pub model: Id,
    /// Its column in the table.
    pub column: usize,
}

/// One field's exact solution: `u = sin(pi * x) * exp(-pi^2 * t)` in `truth = exact(...)`.
#[derive(Clone, Debug)]
pub struct Truth {
    /// The field (or network output) compared, as written.
    pub field: String,
    /// The field as the network computes it (expanded in network leaves).
    pub model: Id,
    /// The exact solution: an expression of the coordinates and constants.
    pub exact: Id,
}

impl Evaluation {
    /// Whether fields are compared with a truth (exact solutions or a table).
    pub fn has_truth(&self) -> bool {
        !self.truth.is_empty() || self.truth_table.is_some()
    }
}

/// A call of an external solver in a spec's settings, decoded no further than the spec's own
/// names: which solver, and for each keyed role a number, a bare word or a function of one
/// argument. `spec` names no solver and no PDE; the solver's room knows its roles.
#[derive(Clone, Debug)]
pub struct SolverCall {
    /// The solver's name, as written (`savage_hutter`).
    pub solver: String,
    /// Where its name was written.
    pub solver_span: Span,
    /// The roles in source order (a role written twice appears twice; the later decides).
    pub args: Vec<SolverArg>,
    /// The spec's functions of one argument, for suggestions.
    pub functions: Vec<String>,
    /// Graph input index of the placeholder argument the function roles are lowered at.
    pub argument: u32,
    /// Where the whole call was written.
    pub span: Span,
}

/// One `role = value` of a [`SolverCall`].
#[derive(Clone, Debug)]
pub struct SolverArg {
    /// The role.
    pub key: String,
    /// Where the role was written.
    pub key_span: Span,
    /// Its value.
    pub value: SolverValue,
    /// Where the value was written.
    pub value_span: Span,
    /// The bare name the value was written as (`delta`, `zeta`, `coulomb`), if it was one.
    pub written_name: Option<String>,
}

/// The value of a solver role.
#[derive(Clone, Debug, PartialEq)]
pub enum SolverValue {
    /// A constant expression (`delta`, `2200`).
    Number(f64),
    /// A bare word that names nothing in the spec (`coulomb`).
    Word(String),
    /// A function of one argument of the spec, lowered at the call's placeholder input.
    Function(Id),
    /// A param of the spec, by graph index: the solver uses its current value.
    Param(usize),
}

/// How a monitor reduces its values over its points.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Reduce {
    /// The largest value.
    Max,
    /// The smallest value.
    Min,
    /// The mean.
    Mean,
}

impl Reduce {
    /// Spec name.
    pub fn name(self) -> &'static str {
        match self {
            Reduce::Max => "max",
            Reduce::Min => "min",
            Reduce::Mean => "mean",
        }
    }
}

/// A named scalar of the network's fields: `reduce(field)` over `times` times spread evenly
/// over the current window (from the time domain's start to the window, both included), each
/// with a uniform `grid`-point grid over the space coordinate. The points are fixed, so a
/// monitor's value moves only with the network.
#[derive(Clone, Debug)]
pub struct Monitor {
    /// Name.
    pub name: String,
    /// Reduction.
    pub reduce: Reduce,
    /// The expression reduced, expanded in network leaves.
    pub field: Id,
    /// Number of times.
    pub times: usize,
    /// Grid points per time.
    pub grid: usize,
    /// The gridded coordinate.
    pub space: usize,
    /// The time coordinate.
    pub time: usize,
    /// Where it was defined.
    pub span: Span,
}

/// What a guard condition watches.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Watched {
    /// A monitor (index into [`Model::monitors`]).
    Monitor(usize),
    /// A loss term's mean over the steps since the last check (index into
    /// [`Model::losses`]).
    Term(usize),
}

/// One comparison of a guard: `watched op bound`, or `growth(watched) op bound`.
#[derive(Clone, Debug, PartialEq)]
pub struct GuardCondition {
    /// What is compared.
    pub watched: Watched,
    /// Compare the value's ratio to its value at the last check that passed, not the value.
    pub growth: bool,
    /// `<`, `<=`, `>` or `>=`.
    pub op: crate::expr::CmpOp,
    /// The bound.
    pub bound: f64,
    /// The comparison as written, for messages (`wet >= 0.05`).
    pub text: String,
}

impl GuardCondition {
    /// Whether `value` satisfies the condition (NaN never does).
    pub fn holds(&self, value: f64) -> bool {
        use crate::expr::CmpOp;
        match self.op {
            CmpOp::Lt => value < self.bound,
            CmpOp::Le => value <= self.bound,
            CmpOp::Gt => value > self.bound,
            CmpOp::Ge => value >= self.bound,
            CmpOp::Eq | CmpOp::Ne => unreachable!("rejected by the checker"),
        }
    }
}

/// A guard on the Adam phases: every `every` steps of a stage, and at its end, all
/// conditions must hold; otherwise the run goes back to the last state where they held, with
/// the learning rate scaled by `backoff` (compounding with each consecutive retry) and rising
/// linearly back to its schedule over `cooldown` steps, and a fresh stream of sampled points,
/// at most `retries` times per phase (or per stage of a phase, with `per = stage`); after
/// that it trains on, or ends the run (`exhausted = stop`).
#[derive(Clone, Debug, PartialEq)]
pub struct Guard {
    /// The conditions, all of which must hold.
    pub conditions: Vec<GuardCondition>,
    /// Steps between checks (not scaled by `--budget`: it is a time of the optimiser's
    /// dynamics, not of the schedule).
    pub every: u64,
    /// Rollbacks allowed per phase, or per stage (0: the guard only watches and records).
    pub retries: u32,
    /// What the retries are counted over.
    pub per: RetriesPer,
    /// Learning-rate factor after a rollback.
    pub backoff: f64,
    /// Steps the backed-off rate lasts.
    pub cooldown: u64,
    /// Later checks a state must also pass before a rollback may return to it (0: the last
    /// state that passed is good). A check can pass on a state already on its way down.
    pub confirm: u32,
    /// What a failed check does once no retries are left.
    pub exhausted: Exhausted,
    /// The phases it guards (indices into [`Model::phases`]).
    pub phases: Vec<usize>,
    /// Where it was written.
    pub span: Span,
}

/// What a guard's `retries` are counted over (`per = stage`, or the phase without it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RetriesPer {
    /// One allowance for the whole phase (the default).
    #[default]
    Phase,
    /// A fresh allowance at each curriculum stage: a budget of retries that grows with the
    /// phase's length, since `--budget` scales the stages' steps but not `retries`.
    Stage,
}

impl RetriesPer {
    /// The word a summary uses for it.
    pub fn word(self) -> &'static str {
        match self {
            RetriesPer::Phase => "phase",
            RetriesPer::Stage => "stage",
        }
    }
}

/// What a guard does at a failed check with no retries left (`exhausted = stop`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Exhausted {
    /// Record the failure and train on (the default): the evaluation tells whether the run
    /// recovered.
    #[default]
    GoOn,
    /// End the run in the state a rollback would have gone back to, skipping the phases
    /// left: no hours spent training a collapsed network, and `summary.json` says where
    /// and why the run stopped.
    Stop,
}

/// A checked spec.
#[derive(Clone, Debug)]
pub struct Model {
    /// The shared expression graph.
    pub graph: Graph,
    /// Coordinates.
    pub coords: Vec<Coord>,
    /// Index of the time coordinate, if any.
    pub time: Option<usize>,
    /// Constants, in source order.
    pub constants: Vec<(String, f64)>,
    /// Trainable constants, in the order of their graph index (source order).
    pub params: Vec<Param>,
    /// User functions (names and parameter lists), in source order.
    pub functions: Vec<(String, Vec<String>)>,
    /// The network.
    pub network: NetworkSpec,
    /// Fields (named sub-expressions), expanded in network leaves, in source order.
    pub fields: Vec<(String, Id)>,
    /// Equations.
    pub equations: Vec<Equation>,
    /// Datasets.
    pub datasets: Vec<Dataset>,
    /// Loss terms.
    pub losses: Vec<LossTerm>,
    /// Training phases.
    pub phases: Vec<Phase>,
    /// Monitors, in source order.
    pub monitors: Vec<Monitor>,
    /// The guard of the train block, if any.
    pub guard: Option<Guard>,
    /// Evaluation settings.
    pub evaluation: Evaluation,
}

/// A trainable constant (`param NAME = INITIAL in [LOW, HIGH]`). Values are in the graph's
/// units (a `deg` param's in radians); `unit` is how the spec wrote it, for reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Name.
    pub name: String,
    /// The value training starts from.
    pub init: f64,
    /// Lower bound (exclusive: the value map never reaches it).
    pub lo: f64,
    /// Upper bound (exclusive).
    pub hi: f64,
    /// The unit the spec wrote its initial value in.
    pub unit: ParamUnit,
    /// The value the rest of the pipeline uses: `init` when checked, the trained value once
    /// a run's state is loaded (see [`Model::set_param_values`]).
    pub value: f64,
    /// Where it was declared.
    pub span: Span,
}

/// How a param is reported: as the graph holds it, or in degrees.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ParamUnit {
    /// A plain number (or radians written `rad`).
    Plain,
    /// Written in `deg`: held in radians, reported in degrees.
    Deg,
}

impl ParamUnit {
    /// A value of the graph in the unit the spec wrote.
    pub fn show(self, v: f64) -> f64 {
        match self {
            ParamUnit::Plain => v,
            ParamUnit::Deg => v.to_degrees(),
        }
    }

    /// The unit's suffix in reports (`" deg"` or nothing).
    pub fn suffix(self) -> &'static str {
        match self {
            ParamUnit::Plain => "",
            ParamUnit::Deg => " deg",
        }
    }
}

impl Param {
    /// The current value in the spec's unit.
    pub fn shown(&self) -> f64 {
        self.unit.show(self.value)
    }
}

/// Why a model is not a problem in one space coordinate and time.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DomainShapeError {
    /// No coordinate is declared `time`.
    #[error("the spec has no time coordinate")]
    NoTime,
    /// Other than one space coordinate.
    #[error(
        "this needs one space coordinate and time; the spec has {space} space coordinate{}",
        if *space == 1 { "" } else { "s" }
    )]
    Space {
        /// How many it has.
        space: usize,
    },
}

impl Model {
    /// The params' current values, by graph index.
    pub fn param_values(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.value).collect()
    }

    /// Sets the params' current values (a trained run's), by graph index.
    pub fn set_param_values(&mut self, values: &[f64]) {
        debug_assert_eq!(values.len(), self.params.len());
        for (p, &v) in self.params.iter_mut().zip(values) {
            p.value = v;
        }
    }

    /// The indices (space, time) of a problem in one space coordinate plus time, or what it
    /// has instead: the evaluation, grid sampling and the reference solver need exactly that.
    pub fn space_time(&self) -> Result<(usize, usize), DomainShapeError> {
        let time = self.time.ok_or(DomainShapeError::NoTime)?;
        match self.coords.len() {
            2 => Ok((1 - time, time)),
            n => Err(DomainShapeError::Space { space: n - 1 }),
        }
    }

    /// Looks up a field by name.
    pub fn field(&self, name: &str) -> Option<Id> {
        self.fields
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, id)| id)
    }

    /// Looks up a constant by name.
    pub fn constant(&self, name: &str) -> Option<f64> {
        self.constants
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, v)| v)
    }
}

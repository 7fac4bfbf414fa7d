//! Sparse matrices and solvers, for tests and tools that work on the assembled operator.
//! Layers, each using only those before it: `par`, `lanes` → `sparse` → `operator` →
//! `coarse`, `coupled`, `factored` → `solver`.

pub(crate) mod coarse;
pub(crate) mod coupled;
pub(crate) mod factored;
pub(crate) mod lanes;
pub(crate) mod operator;
pub(crate) mod par;
pub(crate) mod solver;
pub(crate) mod sparse;

pub use crate::body::{POSITION_ROUND_OFF, SINGLE_PRECISION_MIN_TOLERANCE, SINGLE_PRECISION_TOLERANCE_FACTOR};
pub use coarse::CoarseSpace;
pub use coupled::CoupledRows;
pub use factored::{FactorKey, FactoredPreconditioner, shear_of};
pub use operator::{ExtraBlock, ShiftedOperator};
pub use solver::{CgWorkspace, CholeskyFactor, cholesky_solve, norm, pcg};
pub use sparse::{BlockCsr, DofMap};

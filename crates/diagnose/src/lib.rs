//! The discrepancy tool of issue 5: run the given model stage by stage on a
//! recording's own inputs, locate the mismatch in the signal chain, time and state,
//! explain the force residual with named physics (error-controlled forward selection
//! against decoys, profiled nonlinear parameters, block cross-validation and block
//! bootstrap), write the corrected model and show the fit improve.
//!
//! Pure logic: the `winch diagnose` command only reads files and prints.

pub mod bench;
pub mod fit;
pub mod linalg;
pub mod model;
pub mod recording;
pub mod report;
pub mod search;
pub mod stage;

pub use model::{ModelError, ModelFile, SensorChain};
pub use recording::{Recording, RecordingError};
pub use search::{diagnose, Diagnosis, Options};

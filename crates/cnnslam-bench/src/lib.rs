//! `cnnslam bench`: a suite file names sequences, methods, predictors and seeds; every
//! combination is a *cell* (one run folder and its eval JSON). This crate is the suite's model
//! without processes or threads: parsing and checking suite files, the cells in a fixed order,
//! shards of them, and the report made from finished cells. The command (`cnnslam-cli`'s
//! `bench`) renders, runs and scores the cells.

pub mod cell;
pub mod report;
pub mod suite;

pub use cell::{shard, Cell, Shard};
pub use report::{CellResult, Report, Row};
pub use suite::{Method, Predictor, Published, Sequence, SequenceSource, Suite, SuiteError};

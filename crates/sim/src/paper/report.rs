//! What the reproduction hands to whoever writes the report.

use super::numbers::PaperNumbers;
use serde::{Deserialize, Serialize};

/// One of the paper's figures, reproduced.
#[derive(Clone, Debug, PartialEq)]
pub struct FigureEntry {
    /// The paper's figure number.
    pub number: u32,
    /// Its caption.
    pub title: String,
    /// What the paper shows in it, in words and numbers.
    pub paper: String,
    /// What ours shows.
    pub ours: String,
    /// Our plot.
    pub figure: plot::Figure,
}

/// A claim the reproduction must show, and whether it does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is claimed.
    pub claim: String,
    /// What we measured, in words.
    pub measured: String,
    /// Whether the claim holds.
    pub pass: bool,
    /// Why, where it does not.
    pub note: String,
}

/// The whole reproduction.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperResults {
    /// paper.json.
    pub numbers: PaperNumbers,
    /// Figures 12-24.
    pub figures: Vec<FigureEntry>,
    /// The checks.
    pub checks: Vec<Check>,
}

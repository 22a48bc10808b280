//! Dependency-free SVG line, step and scatter plots for markdown reports.
//!
//! A [`Figure`] is a stack of [`Panel`]s sharing the figure width; each panel
//! has its own axes (nice round ticks, grid, labels), a legend, optional
//! labelled horizontal reference lines and shaded x spans.
//!
//! Series of any length are fine: lines and steps are reduced by min/max
//! bucketing to about two points per pixel column (spikes stay visible), and
//! scatter series are subsampled to at most 4000 points, so the SVG stays
//! small. Non-finite points are skipped (lines break there).
//!
//! ```
//! use plot::{Figure, Panel};
//! let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
//! let f: Vec<f64> = t.iter().map(|t| 1000.0 + 200.0 * t.sin()).collect();
//! let svg = Figure::new("Winch 1")
//!     .panel(
//!         Panel::new("Line tension", "time [s]", "tension [N]")
//!             .line("measured", &t, &f)
//!             .hline(1150.0, "limit")
//!             .span(2.0, 3.0),
//!     )
//!     .to_svg();
//! assert!(svg.starts_with("<svg") && svg.contains("Line tension"));
//! ```

#![warn(missing_docs)]

mod decimate;
mod render;
mod ticks;

use serde::{Deserialize, Serialize};

pub use ticks::{format_tick, nice_step, nice_ticks};

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Style {
    /// Straight segments between consecutive points.
    #[default]
    Line,
    /// A dot per point, no connecting lines.
    Points,
    /// Piecewise constant: each value holds until the next x ("post" step,
    /// like a zero-order hold).
    Step,
}

/// One data series of a panel.
///
/// If `x` and `y` have different lengths the extra values of the longer one
/// are ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
    /// Drawing style.
    pub style: Style,
    /// CSS colour (e.g. `"#d62728"` or `"teal"`); `None` picks the next
    /// colour of the default palette.
    pub color: Option<String>,
    /// Draw the line dashed (ignored for [`Style::Points`]).
    pub dashed: bool,
}

impl Series {
    /// A series with the given style, palette colour and solid line.
    pub fn new(label: &str, x: &[f64], y: &[f64], style: Style) -> Self {
        Series {
            label: label.to_string(),
            x: x.to_vec(),
            y: y.to_vec(),
            style,
            color: None,
            dashed: false,
        }
    }

    /// Sets an explicit CSS colour.
    pub fn color(mut self, color: &str) -> Self {
        self.color = Some(color.to_string());
        self
    }

    /// Makes the line dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// One set of axes within a [`Figure`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Panel {
    /// Title drawn above the axes.
    pub title: String,
    /// Label of the x axis.
    pub xlabel: String,
    /// Label of the y axis.
    pub ylabel: String,
    /// The data series, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Fixed y range; `None` fits the data (with 5 % margin), the
    /// reference lines included.
    pub ylim: Option<(f64, f64)>,
    /// Fixed x range; `None` fits the data.
    pub xlim: Option<(f64, f64)>,
    /// Labelled horizontal reference lines `(y, label)`.
    pub hlines: Vec<(f64, String)>,
    /// Shaded x ranges `(x0, x1)`, drawn behind the data.
    pub spans: Vec<(f64, f64)>,
}

impl Panel {
    /// An empty panel with title and axis labels.
    pub fn new(title: &str, xlabel: &str, ylabel: &str) -> Self {
        Panel {
            title: title.to_string(),
            xlabel: xlabel.to_string(),
            ylabel: ylabel.to_string(),
            ..Panel::default()
        }
    }

    /// Adds a line series.
    pub fn line(self, label: &str, x: &[f64], y: &[f64]) -> Self {
        self.series(Series::new(label, x, y, Style::Line))
    }

    /// Adds a scatter series.
    pub fn points(self, label: &str, x: &[f64], y: &[f64]) -> Self {
        self.series(Series::new(label, x, y, Style::Points))
    }

    /// Adds a step series (each value holds until the next x).
    pub fn step(self, label: &str, x: &[f64], y: &[f64]) -> Self {
        self.series(Series::new(label, x, y, Style::Step))
    }

    /// Adds a fully specified series.
    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Fixes the y range (bounds in either order; non-finite bounds are
    /// ignored at render time and the data range is used instead).
    pub fn ylim(mut self, lo: f64, hi: f64) -> Self {
        self.ylim = Some((lo, hi));
        self
    }

    /// Fixes the x range (same rules as [`Panel::ylim`]).
    pub fn xlim(mut self, lo: f64, hi: f64) -> Self {
        self.xlim = Some((lo, hi));
        self
    }

    /// Adds a labelled horizontal reference line.
    pub fn hline(mut self, y: f64, label: &str) -> Self {
        self.hlines.push((y, label.to_string()));
        self
    }

    /// Adds a shaded x range.
    pub fn span(mut self, x0: f64, x1: f64) -> Self {
        self.spans.push((x0, x1));
        self
    }
}

/// A figure: a title and panels stacked vertically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// Figure title (empty: no title row).
    pub title: String,
    /// Total width in pixels (default 900).
    pub width: u32,
    /// Height of each panel in pixels (default 260).
    pub panel_height: u32,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// An empty figure, 900 px wide with 260 px panels.
    pub fn new(title: &str) -> Self {
        Figure {
            title: title.to_string(),
            width: 900,
            panel_height: 260,
            panels: Vec::new(),
        }
    }

    /// Appends a panel below the existing ones.
    pub fn panel(mut self, p: Panel) -> Self {
        self.panels.push(p);
        self
    }

    /// Sets the figure width and the per-panel height in pixels.
    pub fn size(mut self, width: u32, panel_height: u32) -> Self {
        self.width = width;
        self.panel_height = panel_height;
        self
    }

    /// Renders the figure as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        render::figure(self)
    }

    /// Renders the figure and writes it to `path`.
    pub fn save_svg(&self, path: &std::path::Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_svg())
    }
}

/// Escapes `& < > " '` for use in XML text and attribute values.
pub fn escape_xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters other than tab/newline are not allowed in XML 1.0.
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' && c != '\r' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

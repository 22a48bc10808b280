//! SVG rendering of a [`Figure`].

use std::fmt::Write;

use crate::decimate;
use crate::ticks::{format_tick, nice_step, nice_ticks, px, pxs};
use crate::{escape_xml, Figure, Panel, Series, Style};

/// Default colour cycle (matplotlib "tab10").
const PALETTE: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];
/// Maximum number of markers drawn per scatter series.
pub(crate) const MAX_POINTS: usize = 4000;

const FONT: &str = "DejaVu Sans, Helvetica, Arial, sans-serif";
const TICK_FONT: f64 = 11.0;
const LEGEND_FONT: f64 = 11.5;
const TITLE_FONT: f64 = 13.0;
const RIGHT_MARGIN: f64 = 24.0;
const PANEL_TOP: f64 = 26.0;
const LEGEND_ROW: f64 = 16.0;
const PANEL_BOTTOM: f64 = 42.0;

/// Rough rendered width of `s` at `size` px (sans-serif averages ~0.6 em).
fn text_width(s: &str, size: f64) -> f64 {
    s.chars().count() as f64 * size * 0.6
}

/// `(lo, hi)` sorted; a zero-width range is widened so it can be mapped.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= scale * 1e-12 {
        let d = if scale > 0.0 { scale * 0.1 } else { 1.0 };
        (lo - d, hi + d)
    } else {
        (lo, hi)
    }
}

fn valid_lim(lim: Option<(f64, f64)>) -> Option<(f64, f64)> {
    lim.filter(|(a, b)| a.is_finite() && b.is_finite())
}

fn finite_pairs(s: &Series) -> impl Iterator<Item = (f64, f64)> + '_ {
    s.x.iter()
        .zip(&s.y)
        .map(|(&a, &b)| (a, b))
        .filter(|(a, b)| a.is_finite() && b.is_finite())
}

fn extend(r: &mut Option<(f64, f64)>, v: f64) {
    *r = Some(match *r {
        None => (v, v),
        Some((lo, hi)) => (lo.min(v), hi.max(v)),
    });
}

/// Axis ranges and ticks of one panel.
struct Axes {
    x: (f64, f64),
    y: (f64, f64),
    xticks: Vec<f64>,
    xstep: f64,
    yticks: Vec<f64>,
    ystep: f64,
    has_data: bool,
}

fn axes(p: &Panel, est_w: f64, est_h: f64) -> Axes {
    let has_data = p.series.iter().any(|s| finite_pairs(s).next().is_some());
    let x = match valid_lim(p.xlim) {
        Some((a, b)) => padded(a, b),
        None => {
            let mut r = None;
            for s in &p.series {
                for (a, _) in finite_pairs(s) {
                    extend(&mut r, a);
                }
            }
            if r.is_none() {
                for &(a, b) in &p.spans {
                    for v in [a, b] {
                        if v.is_finite() {
                            extend(&mut r, v);
                        }
                    }
                }
            }
            let (lo, hi) = r.unwrap_or((0.0, 1.0));
            let (lo, hi) = padded(lo, hi);
            if p.series.iter().any(|s| s.style == Style::Points) {
                let m = 0.02 * (hi - lo);
                (lo - m, hi + m)
            } else {
                (lo, hi)
            }
        }
    };
    let y = match valid_lim(p.ylim) {
        Some((a, b)) => padded(a, b),
        None => {
            let mut r = None;
            for s in &p.series {
                for (a, b) in finite_pairs(s) {
                    if a >= x.0 && a <= x.1 {
                        extend(&mut r, b);
                    }
                }
            }
            for &(v, _) in &p.hlines {
                if v.is_finite() {
                    extend(&mut r, v);
                }
            }
            let (lo, hi) = r.unwrap_or((0.0, 1.0));
            let (lo, hi) = padded(lo, hi);
            let m = 0.05 * (hi - lo);
            (lo - m, hi + m)
        }
    };
    let nx = ((est_w / 90.0) as usize).clamp(3, 10);
    let ny = ((est_h / 38.0) as usize).clamp(2, 8);
    Axes {
        x,
        y,
        xticks: nice_ticks(x.0, x.1, nx),
        xstep: nice_step(x.0, x.1, nx),
        yticks: nice_ticks(y.0, y.1, ny),
        ystep: nice_step(y.0, y.1, ny),
        has_data,
    }
}

/// A legend entry laid out: position of its swatch and the series index.
struct LegendItem {
    x: f64,
    row: usize,
    series: usize,
}

fn legend_width(s: &Series) -> f64 {
    22.0 + 5.0 + text_width(&s.label, LEGEND_FONT) + 16.0
}

/// Places legend entries: on the title row right-aligned if they fit there,
/// otherwise flowing over rows below the title. Returns the items and the
/// number of extra rows used below the title row.
fn layout_legend(p: &Panel, left: f64, right: f64) -> (Vec<LegendItem>, usize) {
    let entries: Vec<usize> = (0..p.series.len())
        .filter(|&i| !p.series[i].label.is_empty())
        .collect();
    if entries.is_empty() {
        return (Vec::new(), 0);
    }
    let total: f64 = entries.iter().map(|&i| legend_width(&p.series[i])).sum();
    let title_w = text_width(&p.title, TITLE_FONT) * 1.05 + 24.0;
    if left + title_w + total <= right {
        let mut x = right - total + 16.0;
        let items = entries
            .iter()
            .map(|&i| {
                let it = LegendItem {
                    x,
                    row: 0,
                    series: i,
                };
                x += legend_width(&p.series[i]);
                it
            })
            .collect();
        return (items, 0);
    }
    let mut items = Vec::new();
    let mut row = 1;
    let mut x = left;
    for &i in &entries {
        let w = legend_width(&p.series[i]);
        if x > left && x + w - 16.0 > right {
            row += 1;
            x = left;
        }
        items.push(LegendItem { x, row, series: i });
        x += w;
    }
    (items, row)
}

fn color_of(s: &Series, i: usize) -> String {
    match &s.color {
        Some(c) if !c.trim().is_empty() => escape_xml(c),
        _ => PALETTE[i % PALETTE.len()].to_string(),
    }
}

fn fnv1a(parts: &[&str]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for p in parts {
        for b in p.bytes().chain([0u8]) {
            h ^= b as u32;
            h = h.wrapping_mul(0x0100_0193);
        }
    }
    h
}

/// Linear map from data to pixel coordinates of one panel.
#[derive(Clone, Copy)]
struct Map {
    x0: f64,
    xs: f64,
    left: f64,
    y0: f64,
    ys: f64,
    bottom: f64,
}

impl Map {
    fn x(&self, v: f64) -> f64 {
        self.left + (v - self.x0) * self.xs
    }
    fn y(&self, v: f64) -> f64 {
        self.bottom - (v - self.y0) * self.ys
    }
}

/// Appends `x y` (pixel coordinates), returning false if identical to the
/// previous point after rounding (so the caller can skip it).
fn push_xy(d: &mut String, x: f64, y: f64, prev: &mut Option<(i64, i64)>) -> bool {
    let key = ((x * 10.0).round() as i64, (y * 10.0).round() as i64);
    if *prev == Some(key) {
        return false;
    }
    *prev = Some(key);
    px(x, d);
    d.push(' ');
    px(y, d);
    true
}

fn series_path(s: &Series, m: &Map, ax: &Axes, columns: usize) -> String {
    let mut d = String::new();
    match s.style {
        Style::Points => {
            let pts = decimate::points(&s.x, &s.y, ax.x, ax.y, MAX_POINTS);
            let mut prev = None;
            for (x, y) in pts {
                let (px_, py_) = (m.x(x), m.y(y));
                let mut tmp = String::new();
                if push_xy(&mut tmp, px_, py_, &mut prev) {
                    d.push('M');
                    d.push_str(&tmp);
                    d.push_str("h0");
                }
            }
        }
        Style::Line | Style::Step => {
            let lines = decimate::minmax(&s.x, &s.y, ax.x.0, ax.x.1, columns);
            for line in lines {
                let mut prev = None;
                let (x0, y0) = (m.x(line[0].0), m.y(line[0].1));
                d.push('M');
                push_xy(&mut d, x0, y0, &mut prev);
                if line.len() == 1 {
                    d.push_str("h0");
                    continue;
                }
                if s.style == Style::Line {
                    d.push('L');
                    let mut first = true;
                    for &(x, y) in &line[1..] {
                        let mut tmp = String::new();
                        if push_xy(&mut tmp, m.x(x), m.y(y), &mut prev) {
                            if !first {
                                d.push(' ');
                            }
                            d.push_str(&tmp);
                            first = false;
                        }
                    }
                    if first {
                        d.push_str(&pxs(m.x(line[0].0)));
                        d.push(' ');
                        d.push_str(&pxs(m.y(line[0].1)));
                    }
                } else {
                    let mut last_y = line[0].1;
                    for &(x, y) in &line[1..] {
                        d.push('H');
                        px(m.x(x), &mut d);
                        if y != last_y {
                            d.push('V');
                            px(m.y(y), &mut d);
                            last_y = y;
                        }
                    }
                }
            }
        }
    }
    d
}

fn stroke_attrs(s: &Series, color: &str) -> String {
    match s.style {
        Style::Points => format!(
            "fill=\"none\" stroke=\"{color}\" stroke-width=\"4.5\" stroke-linecap=\"round\" stroke-opacity=\"0.85\""
        ),
        Style::Line | Style::Step => format!(
            "fill=\"none\" stroke=\"{color}\" stroke-width=\"1.5\" stroke-linejoin=\"round\" stroke-linecap=\"round\"{}",
            if s.dashed { " stroke-dasharray=\"6 4\"" } else { "" }
        ),
    }
}

pub(crate) fn figure(f: &Figure) -> String {
    let width = f64::from(f.width.max(200));
    let panel_h = f64::from(f.panel_height.max(120));
    let top = if f.title.is_empty() { 8.0 } else { 36.0 };
    let height = top + panel_h * f.panels.len() as f64 + 6.0;

    // Axes first (with an estimated plot size), so the left margin can be
    // shared and fit the widest y tick label of all panels.
    let est_w = width - 100.0;
    let est_h = panel_h - PANEL_TOP - PANEL_BOTTOM;
    let all_axes: Vec<Axes> = f.panels.iter().map(|p| axes(p, est_w, est_h)).collect();
    let max_label = all_axes
        .iter()
        .flat_map(|a| {
            a.yticks
                .iter()
                .map(|&v| text_width(&format_tick(v, a.ystep), TICK_FONT))
        })
        .fold(0.0, f64::max);
    let has_ylabel = f.panels.iter().any(|p| !p.ylabel.is_empty());
    let left = (if has_ylabel { 26.0 } else { 6.0 } + max_label + 10.0).min(width * 0.4);
    let right = width - RIGHT_MARGIN;

    let ids: Vec<&str> = std::iter::once(f.title.as_str())
        .chain(f.panels.iter().map(|p| p.title.as_str()))
        .collect();
    let id = fnv1a(&ids);

    let mut o = String::with_capacity(16 * 1024);
    let _ = writeln!(
        o,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"{FONT}\">",
        w = pxs(width),
        h = pxs(height)
    );
    o.push_str(
        "<style>.ft{font-size:16px;font-weight:bold;fill:#111}\
.pt{font-size:13px;font-weight:bold;fill:#222}\
.tk{font-size:11px;fill:#333}\
.lb{font-size:12px;fill:#222}\
.lg{font-size:11.5px;fill:#222}\
.hl{font-size:10.5px;fill:#444}\
.nd{font-size:13px;fill:#999}</style>\n",
    );
    o.push_str("<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n");
    if !f.title.is_empty() {
        let _ = writeln!(
            o,
            "<text class=\"ft\" x=\"{}\" y=\"24\" text-anchor=\"middle\">{}</text>",
            pxs(width / 2.0),
            escape_xml(&f.title)
        );
    }
    for (pi, (p, ax)) in f.panels.iter().zip(&all_axes).enumerate() {
        let y_off = top + pi as f64 * panel_h;
        panel(&mut o, p, ax, pi, id, y_off, panel_h, left, right);
    }
    o.push_str("</svg>\n");
    o
}

#[allow(clippy::too_many_arguments)]
fn panel(
    o: &mut String,
    p: &Panel,
    ax: &Axes,
    pi: usize,
    id: u32,
    y_off: f64,
    panel_h: f64,
    left: f64,
    right: f64,
) {
    let (legend, rows) = layout_legend(p, left, right);
    let ptop = y_off + PANEL_TOP + rows as f64 * LEGEND_ROW;
    let bottom = (y_off + panel_h - PANEL_BOTTOM).max(ptop + 20.0);
    let (pw, ph) = ((right - left).max(10.0), bottom - ptop);
    let m = Map {
        x0: ax.x.0,
        xs: pw / (ax.x.1 - ax.x.0),
        left,
        y0: ax.y.0,
        ys: ph / (ax.y.1 - ax.y.0),
        bottom,
    };
    let clip = format!("c{id:08x}-{pi}");
    o.push_str("<g>\n");
    let _ = writeln!(
        o,
        "<clipPath id=\"{clip}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>",
        pxs(left),
        pxs(ptop),
        pxs(pw),
        pxs(ph)
    );
    let _ = writeln!(
        o,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#fcfcfc\"/>",
        pxs(left),
        pxs(ptop),
        pxs(pw),
        pxs(ph)
    );

    // Shaded spans.
    for &(a, b) in &p.spans {
        if !(a.is_finite() && b.is_finite()) {
            continue;
        }
        let (a, b) = (a.min(b).max(ax.x.0), a.max(b).min(ax.x.1));
        if b < a {
            continue;
        }
        let (xa, xb) = (m.x(a), m.x(b));
        let _ = writeln!(
            o,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#f5b841\" fill-opacity=\"0.18\"/>",
            pxs(xa),
            pxs(ptop),
            pxs((xb - xa).max(1.0)),
            pxs(ph)
        );
    }

    // Grid.
    let mut g = String::new();
    for &v in &ax.xticks {
        let x = m.x(v);
        g.push('M');
        px(x, &mut g);
        g.push(' ');
        px(ptop, &mut g);
        g.push('V');
        px(bottom, &mut g);
    }
    for &v in &ax.yticks {
        let y = m.y(v);
        g.push('M');
        px(left, &mut g);
        g.push(' ');
        px(y, &mut g);
        g.push('H');
        px(right, &mut g);
    }
    if !g.is_empty() {
        let _ = writeln!(
            o,
            "<path d=\"{g}\" stroke=\"#e3e3e3\" stroke-width=\"1\" fill=\"none\"/>"
        );
    }

    // Data.
    let columns = pw.ceil().max(1.0) as usize;
    let _ = writeln!(o, "<g clip-path=\"url(#{clip})\">");
    for (si, s) in p.series.iter().enumerate() {
        let d = series_path(s, &m, ax, columns);
        if d.is_empty() {
            continue;
        }
        let _ = writeln!(o, "<path d=\"{d}\" {}/>", stroke_attrs(s, &color_of(s, si)));
    }
    // Reference lines on top of the data.
    for (v, label) in &p.hlines {
        if !v.is_finite() || *v < ax.y.0 || *v > ax.y.1 {
            continue;
        }
        let y = m.y(*v);
        let _ = writeln!(
            o,
            "<path d=\"M{} {}H{}\" stroke=\"#555\" stroke-width=\"1.2\" stroke-dasharray=\"5 3\" fill=\"none\"/>",
            pxs(left),
            pxs(y),
            pxs(right)
        );
        if !label.is_empty() {
            let ty = if y - ptop < 14.0 { y + 12.0 } else { y - 4.0 };
            let _ = writeln!(
                o,
                "<text class=\"hl\" x=\"{}\" y=\"{}\" text-anchor=\"end\" paint-order=\"stroke\" stroke=\"#fff\" stroke-width=\"3\">{}</text>",
                pxs(right - 4.0),
                pxs(ty),
                escape_xml(label)
            );
        }
    }
    o.push_str("</g>\n");
    if !ax.has_data {
        let _ = writeln!(
            o,
            "<text class=\"nd\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">no data</text>",
            pxs(left + pw / 2.0),
            pxs(ptop + ph / 2.0 + 4.0)
        );
    }

    // Frame and tick marks.
    let _ = writeln!(
        o,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#555\" stroke-width=\"1\"/>",
        pxs(left),
        pxs(ptop),
        pxs(pw),
        pxs(ph)
    );
    let mut t = String::new();
    for &v in &ax.xticks {
        t.push('M');
        px(m.x(v), &mut t);
        t.push(' ');
        px(bottom, &mut t);
        t.push_str("v4");
    }
    for &v in &ax.yticks {
        t.push('M');
        px(left, &mut t);
        t.push(' ');
        px(m.y(v), &mut t);
        t.push_str("h-4");
    }
    if !t.is_empty() {
        let _ = writeln!(o, "<path d=\"{t}\" stroke=\"#555\" fill=\"none\"/>");
    }
    for &v in &ax.xticks {
        let _ = writeln!(
            o,
            "<text class=\"tk\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            pxs(m.x(v)),
            pxs(bottom + 16.0),
            escape_xml(&format_tick(v, ax.xstep))
        );
    }
    for &v in &ax.yticks {
        let _ = writeln!(
            o,
            "<text class=\"tk\" x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
            pxs(left - 7.0),
            pxs(m.y(v) + 4.0),
            escape_xml(&format_tick(v, ax.ystep))
        );
    }

    // Labels and title.
    if !p.xlabel.is_empty() {
        let _ = writeln!(
            o,
            "<text class=\"lb\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            pxs(left + pw / 2.0),
            pxs(bottom + 33.0),
            escape_xml(&p.xlabel)
        );
    }
    if !p.ylabel.is_empty() {
        let (x, y) = (14.0, ptop + ph / 2.0);
        let _ = writeln!(
            o,
            "<text class=\"lb\" x=\"{x}\" y=\"{y}\" text-anchor=\"middle\" transform=\"rotate(-90 {x} {y})\">{}</text>",
            escape_xml(&p.ylabel),
            x = pxs(x),
            y = pxs(y)
        );
    }
    if !p.title.is_empty() {
        let _ = writeln!(
            o,
            "<text class=\"pt\" x=\"{}\" y=\"{}\">{}</text>",
            pxs(left),
            pxs(y_off + 17.0),
            escape_xml(&p.title)
        );
    }

    // Legend.
    for it in &legend {
        let s = &p.series[it.series];
        let color = color_of(s, it.series);
        let y = y_off + 13.0 + it.row as f64 * LEGEND_ROW;
        let sw = match s.style {
            Style::Points => format!("M{} {}h0", pxs(it.x + 11.0), pxs(y)),
            _ => format!("M{} {}h22", pxs(it.x), pxs(y)),
        };
        let _ = writeln!(o, "<path d=\"{sw}\" {}/>", stroke_attrs(s, &color));
        let _ = writeln!(
            o,
            "<text class=\"lg\" x=\"{}\" y=\"{}\">{}</text>",
            pxs(it.x + 27.0),
            pxs(y + 4.0),
            escape_xml(&s.label)
        );
    }
    o.push_str("</g>\n");
}

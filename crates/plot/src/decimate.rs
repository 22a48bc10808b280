//! Reduction of long series to what a pixel grid can show.

/// A decimated series: polylines in data coordinates, split where the input
/// had non-finite values.
pub(crate) type Polylines = Vec<Vec<(f64, f64)>>;

#[derive(Clone, Copy)]
struct Pt {
    i: usize,
    x: f64,
    y: f64,
}

struct Run {
    key: i64,
    first: Pt,
    last: Pt,
    min: Pt,
    max: Pt,
}

impl Run {
    fn new(key: i64, p: Pt) -> Self {
        Run {
            key,
            first: p,
            last: p,
            min: p,
            max: p,
        }
    }
    fn add(&mut self, p: Pt) {
        self.last = p;
        if p.y < self.min.y {
            self.min = p;
        }
        if p.y > self.max.y {
            self.max = p;
        }
    }
    /// Emits the representative points in index order: first and last for
    /// off-screen runs (so lines enter and leave at the right angle), min and
    /// max otherwise (so spikes stay visible).
    fn emit(&self, offscreen: bool, out: &mut Vec<(f64, f64)>) {
        let (a, b) = if offscreen {
            (self.first, self.last)
        } else if self.min.i <= self.max.i {
            (self.min, self.max)
        } else {
            (self.max, self.min)
        };
        out.push((a.x, a.y));
        if b.i != a.i {
            out.push((b.x, b.y));
        }
    }
}

/// Min/max decimation of `(x, y)` for line and step plots.
///
/// Consecutive points falling in the same pixel column of the visible x range
/// `[x0, x1]` (split into `columns` columns; everything left or right of it
/// counts as one extra column each) are reduced to their minimum and maximum
/// y. Non-finite points break the line, except for gaps narrower than a
/// column (invisible anyway). For x increasing monotonically this gives at
/// most `2 * columns + 4` points in total; if x is not monotone and the result
/// would be larger, the series is instead reduced by min/max over `columns`
/// consecutive-index buckets, with the same bound.
pub(crate) fn minmax(x: &[f64], y: &[f64], x0: f64, x1: f64, columns: usize) -> Polylines {
    let columns = columns.max(1);
    let n = x.len().min(y.len());
    let limit = 2 * columns + 4;
    let span = x1 - x0;
    let cols = columns as f64;
    let by_column = |_: usize, xv: f64| -> (i64, bool) {
        let f = (xv - x0) / span;
        if f < 0.0 {
            (-1, true)
        } else if f > 1.0 {
            (columns as i64, true)
        } else {
            (((f * cols) as i64).min(columns as i64 - 1), false)
        }
    };
    if span.is_finite() && span > 0.0 {
        let lines = reduce(x, y, n, by_column, limit);
        if let Some(lines) = lines {
            return lines;
        }
    }
    let by_index = |i: usize, _: f64| -> (i64, bool) {
        (
            ((i as u128 * columns as u128) / n.max(1) as u128) as i64,
            false,
        )
    };
    reduce(x, y, n, by_index, usize::MAX).unwrap_or_default()
}

/// Runs the bucketing with `key`; `None` if more than `limit` points result.
fn reduce(
    x: &[f64],
    y: &[f64],
    n: usize,
    key: impl Fn(usize, f64) -> (i64, bool),
    limit: usize,
) -> Option<Polylines> {
    let mut lines: Polylines = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut run: Option<(Run, bool)> = None;
    let mut pending_break = false;
    let mut total = 0usize;
    for i in 0..n {
        let (xv, yv) = (x[i], y[i]);
        if !(xv.is_finite() && yv.is_finite()) {
            pending_break = true;
            continue;
        }
        let p = Pt { i, x: xv, y: yv };
        let (k, off) = key(i, xv);
        match &mut run {
            Some((r, _)) if r.key == k => {
                r.add(p);
                continue;
            }
            Some((r, roff)) => {
                let before = cur.len();
                r.emit(*roff, &mut cur);
                total += cur.len() - before;
                if total > limit {
                    return None;
                }
                if pending_break {
                    lines.push(std::mem::take(&mut cur));
                }
            }
            None => {}
        }
        pending_break = false;
        run = Some((Run::new(k, p), off));
    }
    if let Some((r, off)) = run {
        let before = cur.len();
        r.emit(off, &mut cur);
        total += cur.len() - before;
        if total > limit {
            return None;
        }
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines.retain(|l| !l.is_empty());
    Some(lines)
}

/// Finite points inside the view rectangle, subsampled at evenly spaced
/// indices to at most `max` points (deterministic).
pub(crate) fn points(
    x: &[f64],
    y: &[f64],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    max: usize,
) -> Vec<(f64, f64)> {
    let inside: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .map(|(&a, &b)| (a, b))
        .filter(|&(a, b)| {
            a.is_finite() && b.is_finite() && a >= x0 && a <= x1 && b >= y0 && b <= y1
        })
        .collect();
    let m = inside.len();
    if m <= max {
        return inside;
    }
    (0..max).map(|k| inside[k * m / max]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(l: &Polylines) -> usize {
        l.iter().map(Vec::len).sum()
    }

    #[test]
    fn million_points_bounded_and_spike_kept() {
        let n = 1_000_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let mut y: Vec<f64> = x.iter().map(|t| (t * 0.5).sin()).collect();
        y[654_321] = 25.0; // one-sample spike
        y[123_456] = -30.0;
        let l = minmax(&x, &y, 0.0, 1000.0, 800);
        assert_eq!(l.len(), 1);
        assert!(count(&l) <= 2 * 800, "{}", count(&l));
        assert!(count(&l) >= 800);
        assert!(l[0].contains(&(654.321, 25.0)));
        assert!(l[0].contains(&(123.456, -30.0)));
        // Order along x is preserved.
        assert!(l[0].windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn short_series_untouched() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, 3.0, 2.0, 4.0];
        let l = minmax(&x, &y, 0.0, 3.0, 800);
        assert_eq!(
            l,
            vec![vec![(0.0, 1.0), (1.0, 3.0), (2.0, 2.0), (3.0, 4.0)]]
        );
    }

    #[test]
    fn nan_breaks_line() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [1.0, 2.0, f64::NAN, 4.0, f64::INFINITY, 6.0];
        let l = minmax(&x, &y, 0.0, 5.0, 100);
        assert_eq!(
            l,
            vec![
                vec![(0.0, 1.0), (1.0, 2.0)],
                vec![(3.0, 4.0)],
                vec![(5.0, 6.0)]
            ]
        );
        let all_nan = [f64::NAN; 4];
        assert!(minmax(&x[..4], &all_nan, 0.0, 5.0, 100).is_empty());
        assert!(minmax(&[], &[], 0.0, 1.0, 100).is_empty());
    }

    #[test]
    fn offscreen_runs_keep_edge_points() {
        let x: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| v * 2.0).collect();
        let l = minmax(&x, &y, 40.0, 60.0, 400);
        let first = l[0][0];
        let second = l[0][1];
        assert_eq!(first, (0.0, 0.0));
        assert_eq!(second, (39.0, 78.0));
        assert_eq!(*l[0].last().unwrap(), (99.0, 198.0));
    }

    #[test]
    fn non_monotone_x_falls_back_to_index_buckets() {
        let n = 200_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let x: Vec<f64> = t.iter().map(|t| t.sin()).collect();
        let y: Vec<f64> = t.iter().map(|t| t.cos()).collect();
        let l = minmax(&x, &y, -1.0, 1.0, 500);
        assert!(count(&l) <= 2 * 500 + 4, "{}", count(&l));
        assert!(count(&l) > 100);
    }

    #[test]
    fn points_subsampled_deterministically() {
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut y = x.clone();
        y[5] = f64::NAN;
        let a = points(&x, &y, (0.0, n as f64), (0.0, n as f64), 4000);
        let b = points(&x, &y, (0.0, n as f64), (0.0, n as f64), 4000);
        assert_eq!(a.len(), 4000);
        assert_eq!(a, b);
        assert!(a.iter().all(|p| p.1.is_finite()));
        let few = points(&x[..10], &y[..10], (2.0, 8.0), (0.0, 100.0), 4000);
        assert_eq!(few.len(), 6); // 2,3,4,6,7,8 (5 is NaN)
    }
}

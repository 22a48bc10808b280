//! The recording: `t,theta_c,theta_s,theta_w,f,f_c` rows, from CSV or from a simulated
//! DAQ log. Parsing names the file, line, column and byte offset of any bad cell.

use std::path::Path;

/// Columns a recording must have, in the contract's order.
pub const COLUMNS: [&str; 6] = ["t", "theta_c", "theta_s", "theta_w", "f", "f_c"];

/// Fewest rows the method works on (20 cross-validation blocks of at least 25 rows).
pub const MIN_ROWS: usize = 500;

/// The largest magnitude of each column ([`COLUMNS`]) and its unit: beyond any winch
/// of a model basin (time: some three centuries, so that epoch seconds pass), and far
/// enough below overflow that the fit's sums of squares of millions of rows stay exact.
pub const LIMITS: [(f64, &str); 6] = [
    (1e10, "s"),
    (1e6, "rad"),
    (1e6, "rad"),
    (1e6, "rad"),
    (1e6, "N"),
    (1e6, "N"),
];

/// The sample interval the method works at [s]: 1 MHz to 1 Hz.
pub const DT_RANGE: [f64; 2] = [1e-6, 1.0];

/// What is wrong with value `v` of column `k` ([`COLUMNS`]), if anything.
fn cell_problem(k: usize, v: f64, text: &str) -> Option<String> {
    let (limit, unit) = LIMITS[k];
    if !v.is_finite() {
        Some(format!("`{text}` is not finite"))
    } else if v.abs() > limit {
        Some(format!(
            "`{text}` is out of range: |{}| must be at most {limit:e} {unit}",
            COLUMNS[k]
        ))
    } else {
        None
    }
}

/// A recording of one winch at a uniform rate.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    /// Time [s], strictly increasing.
    pub t: Vec<f64>,
    /// Shaft command θc [rad].
    pub theta_c: Vec<f64>,
    /// Motor shaft angle θs [rad].
    pub theta_s: Vec<f64>,
    /// Drum angle θw [rad].
    pub theta_w: Vec<f64>,
    /// Measured force f [N].
    pub f: Vec<f64>,
    /// Target force f_c [N].
    pub f_c: Vec<f64>,
}

/// Why a recording could not be read. `Display` is one line naming the place.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File name.
        file: String,
        /// OS reason.
        reason: String,
    },
    /// The header lacks a required column.
    #[error("{file}:1: header has no column `{column}` (need t,theta_c,theta_s,theta_w,f,f_c)")]
    MissingColumn {
        /// File name.
        file: String,
        /// The column.
        column: &'static str,
    },
    /// The header line is not text.
    #[error(
        "{file}:1: the header is not UTF-8 text (byte {offset}); a CSV must be UTF-8 or ASCII"
    )]
    HeaderNotText {
        /// File name.
        file: String,
        /// Byte offset of the first byte that is not UTF-8.
        offset: usize,
    },
    /// The rows' sample interval is one the method cannot work at.
    #[error("{file}: the mean sample interval is {dt:e} s; the method needs {} to {} s (a rate of 1 Hz to 1 MHz)", physics::error::Short(DT_RANGE[0]), physics::error::Short(DT_RANGE[1]))]
    BadRate {
        /// File name.
        file: String,
        /// The mean interval.
        dt: f64,
    },
    /// A cell is not a finite number, a row is short, or time does not increase.
    #[error("{file}:{line}: column `{column}` (byte {offset}): {reason}")]
    BadCell {
        /// File name.
        file: String,
        /// 1-based line.
        line: usize,
        /// The column.
        column: String,
        /// Byte offset of the cell in the file.
        offset: usize,
        /// What is wrong.
        reason: String,
    },
    /// A row of an in-memory source (a run log) is not usable.
    #[error("{file}: {row}: column `{column}`: {reason}")]
    BadRow {
        /// Source name.
        file: String,
        /// Which row (e.g. `winch 0 cycle 1234`).
        row: String,
        /// The column.
        column: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Too few rows for the method.
    #[error("{file}: {rows} data rows, the method needs at least {needed}")]
    TooFewRows {
        /// File name.
        file: String,
        /// Rows read.
        rows: usize,
        /// Rows needed.
        needed: usize,
    },
}

impl Recording {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The measured part of a simulated DAQ log.
    pub fn from_daq(d: &sim::DaqLog) -> Self {
        Recording {
            t: d.t.clone(),
            theta_c: d.theta_c.clone(),
            theta_s: d.theta_s.clone(),
            theta_w: d.theta_w.clone(),
            f: d.f.clone(),
            f_c: d.f_c.clone(),
        }
    }

    /// A recording from rows `[t, theta_c, theta_s, theta_w, f, f_c]`, each with a
    /// label for errors; checked like a CSV (finite, time increasing, enough rows).
    pub fn from_rows(rows: &[([f64; 6], String)], file: &str) -> Result<Self, RecordingError> {
        let mut r = Recording::default();
        let mut prev = f64::NEG_INFINITY;
        for (v, label) in rows {
            for (k, x) in v.iter().enumerate() {
                if let Some(reason) = cell_problem(k, *x, &x.to_string()) {
                    return Err(RecordingError::BadRow {
                        file: file.into(),
                        row: label.clone(),
                        column: COLUMNS[k],
                        reason,
                    });
                }
            }
            if v[0] <= prev {
                return Err(RecordingError::BadRow {
                    file: file.into(),
                    row: label.clone(),
                    column: "t",
                    reason: format!("time {} does not increase (previous row {prev})", v[0]),
                });
            }
            prev = v[0];
            r.t.push(v[0]);
            r.theta_c.push(v[1]);
            r.theta_s.push(v[2]);
            r.theta_w.push(v[3]);
            r.f.push(v[4]);
            r.f_c.push(v[5]);
        }
        r.checked(file)
    }

    /// The checks of the whole: enough rows, a sample interval the method works at.
    fn checked(self, file: &str) -> Result<Self, RecordingError> {
        if self.len() < MIN_ROWS {
            return Err(RecordingError::TooFewRows {
                file: file.into(),
                rows: self.len(),
                needed: MIN_ROWS,
            });
        }
        let dt = self.dt();
        if !(DT_RANGE[0]..=DT_RANGE[1]).contains(&dt) {
            return Err(RecordingError::BadRate {
                file: file.into(),
                dt,
            });
        }
        Ok(self)
    }

    /// Mean sample interval [s].
    pub fn dt(&self) -> f64 {
        let n = self.len();
        if n < 2 {
            return f64::NAN;
        }
        (self.t[n - 1] - self.t[0]) / (n - 1) as f64
    }

    /// Writes the recording as CSV with the contract's header.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.len() * 90 + 40);
        s.push_str("t,theta_c,theta_s,theta_w,f,f_c\n");
        use std::fmt::Write;
        for i in 0..self.len() {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{}",
                self.t[i],
                self.theta_c[i],
                self.theta_s[i],
                self.theta_w[i],
                self.f[i],
                self.f_c[i]
            );
        }
        s
    }

    /// Reads a CSV file.
    pub fn read_csv(path: &Path) -> Result<Self, RecordingError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| RecordingError::Io {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        Self::parse_csv(&bytes, &file)
    }

    /// Parses CSV text; `file` names it in errors. Extra columns are ignored; a UTF-8
    /// byte-order mark and CRLF line ends are accepted (byte offsets stay the file's).
    pub fn parse_csv(bytes: &[u8], file: &str) -> Result<Self, RecordingError> {
        let bom = if bytes.starts_with(b"\xEF\xBB\xBF") {
            3
        } else {
            0
        };
        let mut lines = LineIter { bytes, pos: bom };
        let (hstart, header) = lines.next().unwrap_or((bom, &[]));
        let header = std::str::from_utf8(header).map_err(|e| RecordingError::HeaderNotText {
            file: file.to_string(),
            offset: hstart + e.valid_up_to(),
        })?;
        let names: Vec<&str> = header.split(',').map(|c| c.trim()).collect();
        let mut idx = [usize::MAX; 6];
        for (k, col) in COLUMNS.iter().enumerate() {
            idx[k] = names.iter().position(|n| n == col).ok_or_else(|| {
                RecordingError::MissingColumn {
                    file: file.to_string(),
                    column: col,
                }
            })?;
        }
        let ncols = names.len();
        // which contract column (if any) each file column feeds
        let mut target = vec![usize::MAX; ncols];
        for (k, &i) in idx.iter().enumerate() {
            target[i] = k;
        }
        let last_needed = *idx.iter().max().unwrap_or(&0);
        let est = bytes.len() / 60 + 1;
        let mut cols: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(est));
        let mut prev_t = f64::NEG_INFINITY;
        for (line_no, (start, line)) in (2usize..).zip(lines) {
            if line.iter().all(|b| b.is_ascii_whitespace()) {
                continue;
            }
            let mut row = [0.0f64; 6];
            let mut c = 0usize;
            let mut cell_start = 0usize;
            let bad = |c: usize, off: usize, reason: String| RecordingError::BadCell {
                file: file.to_string(),
                line: line_no,
                column: names.get(c).map_or("?".into(), |s| s.to_string()),
                offset: start + off,
                reason,
            };
            let mut i = 0usize;
            loop {
                let end = i >= line.len() || line[i] == b',';
                if end {
                    if c < ncols && target[c] != usize::MAX {
                        let cell = &line[cell_start..i];
                        let s = std::str::from_utf8(cell).unwrap_or("\u{fffd}").trim();
                        let v: f64 = s
                            .parse()
                            .map_err(|_| bad(c, cell_start, format!("`{s}` is not a number")))?;
                        if let Some(reason) = cell_problem(target[c], v, s) {
                            return Err(bad(c, cell_start, reason));
                        }
                        row[target[c]] = v;
                    }
                    c += 1;
                    if i >= line.len() {
                        break;
                    }
                    cell_start = i + 1;
                }
                i += 1;
            }
            if c <= last_needed {
                return Err(bad(
                    c.min(ncols - 1),
                    line.len(),
                    format!("row has {c} cells, the header {ncols}"),
                ));
            }
            if row[0] <= prev_t {
                // locate the t cell for the offset
                let mut off = 0;
                let mut k = 0;
                for (j, &b) in line.iter().enumerate() {
                    if k == idx[0] {
                        off = j;
                        break;
                    }
                    if b == b',' {
                        k += 1;
                    }
                }
                return Err(bad(
                    idx[0],
                    off,
                    format!("time {} does not increase (previous row {prev_t})", row[0]),
                ));
            }
            prev_t = row[0];
            for k in 0..6 {
                cols[k].push(row[k]);
            }
        }
        let [t, theta_c, theta_s, theta_w, f, f_c] = cols;
        let rec = Recording {
            t,
            theta_c,
            theta_s,
            theta_w,
            f,
            f_c,
        };
        rec.checked(file)
    }
}

/// Lines with their byte offsets; strips `\r`.
struct LineIter<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Iterator for LineIter<'a> {
    type Item = (usize, &'a [u8]);
    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let start = self.pos;
        let rest = &self.bytes[start..];
        let len = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.pos = start + len + 1;
        let mut line = &rest[..len];
        if line.last() == Some(&b'\r') {
            line = &line[..line.len() - 1];
        }
        Some((start, line))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(rows: usize, edit: impl Fn(usize, String) -> String) -> String {
        let mut s = String::from("t,theta_c,theta_s,theta_w,f,f_c,extra\n");
        for i in 0..rows {
            let line = format!("{},1,2,3,4,5,x", i as f64 * 0.005);
            s.push_str(&edit(i, line));
            s.push('\n');
        }
        s
    }

    #[test]
    fn reads_columns_in_any_order_and_ignores_extras() {
        let mut s = String::from("f_c,f,theta_w,theta_s,theta_c,t\n");
        for i in 0..600 {
            s.push_str(&format!("5,4,3,2,1,{}\r\n", i as f64 * 0.005));
        }
        let r = Recording::parse_csv(s.as_bytes(), "a.csv").unwrap();
        assert_eq!(r.len(), 600);
        assert_eq!((r.theta_c[3], r.f_c[3], r.t[2]), (1.0, 5.0, 0.01));
        let r = Recording::parse_csv(csv(600, |_, l| l).as_bytes(), "b.csv").unwrap();
        assert_eq!(r.f[599], 4.0);
        assert!((r.dt() - 0.005).abs() < 1e-12);
    }

    #[test]
    fn rows_from_a_log_are_checked_like_a_csv() {
        let rows: Vec<([f64; 6], String)> = (0..600)
            .map(|i| {
                (
                    [i as f64 * 0.005, 1.0, 1.0, 0.0, 8.0, 8.0],
                    format!("winch 0 cycle {i}"),
                )
            })
            .collect();
        assert_eq!(Recording::from_rows(&rows, "run.log").unwrap().len(), 600);
        let mut bad = rows.clone();
        bad[17].0[2] = f64::NAN;
        let e = Recording::from_rows(&bad, "run.log")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "run.log: winch 0 cycle 17: column `theta_s`: `NaN` is not finite"
        );
        let mut back = rows.clone();
        back[40].0[0] = 0.1;
        let e = Recording::from_rows(&back, "run.log")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("run.log: winch 0 cycle 40: column `t`: time 0.1 does not increase"),
            "{e}"
        );
        assert!(Recording::from_rows(&rows[..100], "run.log").is_err());
    }

    #[test]
    fn bad_input_names_file_line_column_and_offset() {
        let e = Recording::parse_csv(b"t,theta_c,theta_s,f,f_c\n0,1,2,3,4\n", "m.csv")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "m.csv:1: header has no column `theta_w` (need t,theta_c,theta_s,theta_w,f,f_c)"
        );
        let s = csv(600, |i, l| {
            if i == 10 {
                l.replace(",4,", ",abc,")
            } else {
                l
            }
        });
        let e = Recording::parse_csv(s.as_bytes(), "n.csv").unwrap_err();
        let off = s.find("abc").unwrap();
        assert_eq!(
            e.to_string(),
            format!("n.csv:12: column `f` (byte {off}): `abc` is not a number")
        );
        let s = csv(
            600,
            |i, l| if i == 7 { l.replace(",3,", ",NaN,") } else { l },
        );
        let e = Recording::parse_csv(s.as_bytes(), "n.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("n.csv:9: column `theta_w`") && e.ends_with("`NaN` is not finite"),
            "{e}"
        );
        let s = csv(600, |i, l| {
            if i == 300 {
                l.replacen("1.5", "1.0", 1)
            } else {
                l
            }
        });
        let e = Recording::parse_csv(s.as_bytes(), "n.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("n.csv:302: column `t`") && e.contains("does not increase"),
            "{e}"
        );
        let s = csv(600, |i, l| if i == 5 { "0.1,1,2".into() } else { l });
        let e = Recording::parse_csv(s.as_bytes(), "n.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("n.csv:7:") && e.contains("row has 3 cells"),
            "{e}"
        );
        let e = Recording::parse_csv(csv(20, |_, l| l).as_bytes(), "s.csv")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "s.csv: 20 data rows, the method needs at least 500");
    }

    #[test]
    fn a_byte_order_mark_and_crlf_are_accepted_and_offsets_stay_the_files() {
        let s = csv(600, |i, l| {
            if i == 10 {
                l.replace(",4,", ",abc,")
            } else {
                l
            }
        })
        .replace('\n', "\r\n");
        let with_bom = [b"\xEF\xBB\xBF".as_slice(), s.as_bytes()].concat();
        let ok = csv(600, |_, l| l).replace('\n', "\r\n");
        let r = Recording::parse_csv(
            &[b"\xEF\xBB\xBF".as_slice(), ok.as_bytes()].concat(),
            "bom.csv",
        )
        .unwrap();
        assert_eq!(r, Recording::parse_csv(ok.as_bytes(), "plain.csv").unwrap());
        assert_eq!(r.len(), 600);
        let e = Recording::parse_csv(&with_bom, "bom.csv").unwrap_err();
        let off = 3 + s.find("abc").unwrap();
        assert_eq!(
            e.to_string(),
            format!("bom.csv:12: column `f` (byte {off}): `abc` is not a number")
        );
    }

    #[test]
    fn values_beyond_a_winchs_range_name_the_cell() {
        let s = csv(600, |i, l| {
            if i == 40 {
                l.replace(",4,", ",1e300,")
            } else {
                l
            }
        });
        let e = Recording::parse_csv(s.as_bytes(), "big.csv").unwrap_err();
        let off = s.find("1e300").unwrap();
        assert_eq!(
            e.to_string(),
            format!("big.csv:42: column `f` (byte {off}): `1e300` is out of range: |f| must be at most 1e6 N")
        );
        let s = csv(600, |i, l| {
            if i == 3 {
                l.replace(",2,", ",-inf,")
            } else {
                l
            }
        });
        let e = Recording::parse_csv(s.as_bytes(), "inf.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("inf.csv:5: column `theta_s` (byte ")
                && e.ends_with("`-inf` is not finite"),
            "{e}"
        );
        // 1e400 reads as infinity: not finite either
        let s = csv(600, |i, l| {
            if i == 0 {
                l.replacen("0,", "1e400,", 1)
            } else {
                l
            }
        });
        let e = Recording::parse_csv(s.as_bytes(), "t.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.csv:2: column `t`") && e.ends_with("`1e400` is not finite"),
            "{e}"
        );
        // the limit itself passes; an extra column is not checked
        let s = csv(600, |i, l| {
            if i == 9 {
                l.replace(",4,", ",-1e6,").replace(",x", ",1e300")
            } else {
                l
            }
        });
        assert_eq!(
            Recording::parse_csv(s.as_bytes(), "edge.csv").unwrap().f[9],
            -1e6
        );
        let mut rows: Vec<([f64; 6], String)> = (0..600)
            .map(|i| {
                (
                    [i as f64 * 0.005, 1.0, 1.0, 0.0, 8.0, 8.0],
                    format!("winch 0 cycle {i}"),
                )
            })
            .collect();
        rows[5].0[3] = 3e6;
        assert_eq!(
            Recording::from_rows(&rows, "run.wlog").unwrap_err().to_string(),
            "run.wlog: winch 0 cycle 5: column `theta_w`: `3000000` is out of range: |theta_w| must be at most 1e6 rad"
        );
    }

    #[test]
    fn a_header_that_is_not_text_and_a_rate_out_of_range_are_named() {
        let mut b = b"t,theta_c,\xFF\xFEtheta_s,theta_w,f,f_c\n".to_vec();
        b.extend_from_slice(csv(600, |_, l| l).split_once('\n').unwrap().1.as_bytes());
        assert_eq!(
            Recording::parse_csv(&b, "u16.csv").unwrap_err().to_string(),
            "u16.csv:1: the header is not UTF-8 text (byte 10); a CSV must be UTF-8 or ASCII"
        );
        let mut s = String::from("t,theta_c,theta_s,theta_w,f,f_c\n");
        for i in 0..600 {
            s.push_str(&format!("{},1,2,3,4,5\n", i as f64 * 1e-9));
        }
        assert_eq!(
            Recording::parse_csv(s.as_bytes(), "fast.csv").unwrap_err().to_string(),
            "fast.csv: the mean sample interval is 1e-9 s; the method needs 1e-6 to 1 s (a rate of 1 Hz to 1 MHz)"
        );
    }
}

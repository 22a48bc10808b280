//! End-to-end checks of the generated SVG.

use plot::{escape_xml, Figure, Panel, Series, Style};

/// Minimal XML well-formedness check: balanced, properly nested tags,
/// quoted attributes, no stray `<` or `&` in text. Returns the element count.
fn check_xml(s: &str) -> Result<usize, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut count = 0;
    let mut rest = s;
    let mut seen_root = false;
    while let Some(lt) = rest.find('<') {
        check_text(&rest[..lt])?;
        if !rest[..lt].trim().is_empty() && stack.is_empty() {
            return Err("text outside the root element".into());
        }
        rest = &rest[lt..];
        if let Some(r) = rest.strip_prefix("<!--") {
            let end = r.find("-->").ok_or("unterminated comment")?;
            rest = &r[end + 3..];
            continue;
        }
        if let Some(r) = rest.strip_prefix("<?") {
            let end = r.find("?>").ok_or("unterminated PI")?;
            rest = &r[end + 2..];
            continue;
        }
        let gt = tag_end(rest).ok_or("unterminated tag")?;
        let tag = &rest[1..gt];
        rest = &rest[gt + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack.pop().ok_or(format!("unexpected </{name}>"))?;
            if open != name.trim() {
                return Err(format!("<{open}> closed by </{name}>"));
            }
            continue;
        }
        let self_closing = tag.ends_with('/');
        let body = tag.trim_end_matches('/');
        let name_end = body.find(|c: char| c.is_whitespace()).unwrap_or(body.len());
        let name = &body[..name_end];
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_alphanumeric() || c == '-' || c == ':')
        {
            return Err(format!("bad tag name in <{tag}>"));
        }
        check_attrs(&body[name_end..])?;
        if stack.is_empty() {
            if seen_root {
                return Err("second root element".into());
            }
            seen_root = true;
        }
        count += 1;
        if !self_closing {
            stack.push(name.to_string());
        }
    }
    check_text(rest)?;
    if !rest.trim().is_empty() {
        return Err("trailing text".into());
    }
    if let Some(open) = stack.pop() {
        return Err(format!("<{open}> never closed"));
    }
    if !seen_root {
        return Err("no root element".into());
    }
    Ok(count)
}

/// Index of the `>` ending the tag at the start of `s`, skipping quoted values.
fn tag_end(s: &str) -> Option<usize> {
    let mut quote = None;
    for (i, c) in s.char_indices().skip(1) {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '>') => return Some(i),
            (None, '<') => return None,
            _ => {}
        }
    }
    None
}

fn check_attrs(mut a: &str) -> Result<(), String> {
    loop {
        a = a.trim_start();
        if a.is_empty() {
            return Ok(());
        }
        let eq = a.find('=').ok_or(format!("attribute without value: {a}"))?;
        let name = a[..eq].trim();
        if name.is_empty() || name.contains(char::is_whitespace) {
            return Err(format!("bad attribute name `{name}`"));
        }
        let v = a[eq + 1..].trim_start();
        let q = v.chars().next().ok_or("missing attribute value")?;
        if q != '"' && q != '\'' {
            return Err(format!("unquoted attribute {name}"));
        }
        let end = v[1..].find(q).ok_or("unterminated attribute")? + 1;
        let value = &v[1..end];
        if value.contains('<') {
            return Err(format!("`<` in attribute {name}"));
        }
        check_text(value)?;
        a = &v[end + 1..];
    }
}

/// Every `&` must start a known entity.
fn check_text(t: &str) -> Result<(), String> {
    if t.contains('>') && t.contains("]]>") {
        return Err("]]> in text".into());
    }
    let mut rest = t;
    while let Some(i) = rest.find('&') {
        let r = &rest[i..];
        let ok = ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
            .iter()
            .any(|e| r.starts_with(e));
        if !ok {
            return Err(format!("bare & in `{t}`"));
        }
        rest = &r[1..];
    }
    Ok(())
}

/// Number of vertices in the `d` attribute of every `<path` element:
/// pairs after `M`/`L`, one per `H` (a step corner; its `V` belongs to it),
/// none for the relative `h`/`v` used for markers and tick marks.
fn path_points(svg: &str) -> Vec<usize> {
    svg.match_indices("<path d=\"")
        .map(|(i, m)| {
            let d = &svg[i + m.len()..];
            let d = &d[..d.find('"').unwrap()];
            let mut n = 0;
            let mut cmd = ' ';
            let mut nums = 0;
            let flush = |cmd: char, nums: usize| match cmd {
                'M' | 'L' => nums / 2,
                'H' => nums,
                _ => 0,
            };
            for tok in d.split_inclusive(|c: char| c.is_ascii_alphabetic()) {
                let (body, next) = match tok.chars().last() {
                    Some(c) if c.is_ascii_alphabetic() => (&tok[..tok.len() - 1], Some(c)),
                    _ => (tok, None),
                };
                nums += body.split(' ').filter(|s| !s.is_empty()).count();
                if let Some(c) = next {
                    n += flush(cmd, nums);
                    cmd = c;
                    nums = 0;
                }
            }
            n + flush(cmd, nums)
        })
        .collect()
}

fn sine(n: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let y = t.iter().map(|t| (t * 1.3).sin() * 2.0 + 1.0).collect();
    (t, y)
}

#[test]
fn checker_rejects_broken_xml() {
    assert!(check_xml("<a><b/></a>").is_ok());
    assert!(check_xml("<a><b></a>").is_err());
    assert!(check_xml("<a>x & y</a>").is_err());
    assert!(check_xml("<a x=1/>").is_err());
    assert!(check_xml("<a></a><b/>").is_err());
    assert!(check_xml("<a x=\"<\"/>").is_err());
    assert_eq!(
        path_points("<path d=\"M1 2L3 4 5 6M7 8h0\"/><path d=\"M0 1H2V3H4\"/>"),
        vec![4, 3]
    );
}

#[test]
fn two_panels_titles_and_legends() {
    let (t, y) = sine(500, 0.02);
    let y2: Vec<f64> = y.iter().map(|v| v * 0.5).collect();
    let svg = Figure::new("Winch run 17")
        .panel(
            Panel::new("Line tension", "time [s]", "tension [kN]")
                .line("measured", &t, &y)
                .series(
                    Series::new("model", &t, &y2, Style::Line)
                        .dashed()
                        .color("#000"),
                ),
        )
        .panel(
            Panel::new("Payout speed", "time [s]", "speed [m/s]")
                .step("setpoint", &t, &y2)
                .points("samples", &t[..50], &y[..50])
                .hline(2.5, "speed limit")
                .span(3.0, 4.0),
        )
        .to_svg();
    check_xml(&svg).unwrap();
    for s in [
        "Winch run 17",
        "Line tension",
        "Payout speed",
        ">measured<",
        ">model<",
        ">setpoint<",
        ">samples<",
        ">speed limit<",
        "time [s]",
        "tension [kN]",
        "stroke-dasharray=\"6 4\"",
        "stroke=\"#000\"",
    ] {
        assert!(svg.contains(s), "missing {s}");
    }
    // Both panels get their own clip path; palette colour for the first series.
    assert_eq!(svg.matches("<clipPath").count(), 2);
    assert!(svg.contains("#1f77b4"));
    // Tick labels are nice numbers: 0..10 s in steps of 2 (x) is among them.
    for s in [">0<", ">2<", ">4<", ">6<", ">8<"] {
        assert!(svg.contains(s), "missing tick {s}");
    }
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
}

#[test]
fn million_points_decimated_and_small() {
    let (t, mut y) = sine(1_000_000, 1e-4);
    y[400_000] = 40.0; // a one-sample spike must survive decimation
    let fig = Figure::new("big").panel(Panel::new("1e6 points", "t", "y").line("signal", &t, &y));
    let svg = fig.to_svg();
    check_xml(&svg).unwrap();
    assert!(svg.len() < 300_000, "{} bytes", svg.len());
    let longest = path_points(&svg).into_iter().max().unwrap();
    assert!(longest <= 2 * fig.width as usize, "{longest} points");
    assert!(longest > 500, "{longest} points: over-decimated");
    // The spike sets the top of the y range: 40 + 5 % margin → a tick at 40.
    assert!(svg.contains(">40<"));

    // Step and scatter series of the same size stay bounded too.
    let svg = Figure::new("big")
        .panel(
            Panel::new("step", "t", "y")
                .step("s", &t, &y)
                .points("p", &t, &y),
        )
        .to_svg();
    check_xml(&svg).unwrap();
    assert!(svg.len() < 300_000, "{} bytes", svg.len());
    let counts = path_points(&svg);
    // Step path ≤ 2 per pixel column; the scatter has exactly 4000 markers.
    assert!(counts.iter().all(|&c| c <= 4000), "{counts:?}");
    assert_eq!(
        counts.iter().filter(|&&c| c > 2 * 900).count(),
        1,
        "{counts:?}"
    );
    assert_eq!(svg.matches("h0").count(), 4000 + 1); // + legend marker
}

#[test]
fn nan_and_inf_are_skipped_and_break_lines() {
    let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, f64::NAN, 7.0];
    let y = [1.0, 2.0, f64::NAN, 3.0, f64::INFINITY, 2.0, 1.0, 0.0];
    let svg = Figure::new("gaps")
        .panel(
            Panel::new("gappy", "x", "y")
                .line("g", &x, &y)
                .points("p", &x, &y),
        )
        .to_svg();
    check_xml(&svg).unwrap();
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    // The line path has four pieces: [0,1], [3], [5], [7].
    let line = svg
        .lines()
        .find(|l| {
            l.starts_with("<path") && l.contains("stroke-width=\"1.5\"") && l.contains("#1f77b4")
        })
        .unwrap();
    let d = &line[9..line[9..].find('"').unwrap() + 9];
    assert_eq!(d.matches('M').count(), 4, "{d}");
    // Autoscaling ignores the infinite value: y range 0..3 (+margin) → top tick 3.
    assert!(svg.contains(">3<"));
}

#[test]
fn xml_is_escaped() {
    let svg = Figure::new("A & B <test>")
        .panel(
            Panel::new("\"quoted\" & 'single'", "x < 1", "y > 2")
                .line("a&b", &[0.0, 1.0], &[0.0, 1.0])
                .series(Series::new("c", &[0.0], &[1.0], Style::Points).color("red\"/><script>"))
                .hline(0.5, "<limit>"),
        )
        .to_svg();
    check_xml(&svg).unwrap();
    assert!(svg.contains("A &amp; B &lt;test&gt;"));
    assert!(svg.contains("&quot;quoted&quot; &amp; &apos;single&apos;"));
    assert!(svg.contains("x &lt; 1") && svg.contains("y &gt; 2"));
    assert!(svg.contains(">a&amp;b<") && svg.contains("&lt;limit&gt;"));
    assert!(!svg.contains("<script>"));
    assert_eq!(escape_xml("<&>\"'\u{1}"), "&lt;&amp;&gt;&quot;&apos; ");
}

#[test]
fn empty_and_degenerate_panels() {
    let svg = Figure::new("")
        .panel(Panel::new("empty", "", ""))
        .panel(Panel::new("constant", "t", "y").line("c", &[0.0, 1.0, 2.0], &[5.0; 3]))
        .panel(Panel::new("single", "t", "y").points("one", &[3.0], &[0.0]))
        .panel(Panel::new("all nan", "t", "y").line("n", &[f64::NAN; 3], &[f64::NAN; 3]))
        .panel(
            Panel::new("bad limits", "t", "y")
                .line("l", &[0.0, 1.0], &[0.0, 1.0])
                .xlim(f64::NAN, 1.0)
                .ylim(2.0, 2.0),
        )
        .panel(Panel::new("mismatched", "t", "y").line("m", &[0.0, 1.0, 2.0], &[1.0]))
        .panel(
            Panel::new("extreme", "t", "y")
                .line(
                    "e",
                    &[-f64::MAX, 0.0, f64::MAX],
                    &[f64::MAX, -f64::MAX, 1e-300],
                )
                .hline(f64::NAN, "nan line")
                .span(f64::NEG_INFINITY, 1.0),
        )
        .to_svg();
    check_xml(&svg).unwrap();
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    assert_eq!(svg.matches(">no data<").count(), 2);
    // Constant 5 is padded to 4.5..5.5 (+ margin): ticks around 5.
    assert!(svg.contains(">5.0<") || svg.contains(">5<"));
    let none = Figure::new("nothing").to_svg();
    check_xml(&none).unwrap();
    let tiny = Figure::new("tiny")
        .size(0, 0)
        .panel(Panel::new("p", "x", "y"))
        .to_svg();
    check_xml(&tiny).unwrap();
}

#[test]
fn limits_clip_and_save() {
    let (t, y) = sine(2000, 0.01);
    let fig = Figure::new("zoom").panel(
        Panel::new("zoomed", "t", "y")
            .line("s", &t, &y)
            .xlim(5.0, 10.0)
            .ylim(-1.0, 1.0),
    );
    let svg = fig.to_svg();
    check_xml(&svg).unwrap();
    assert!(svg.contains(">5<") && svg.contains(">10<"));
    assert!(svg.contains(">-1<") || svg.contains(">-1.0<"));
    let path = std::env::temp_dir().join(format!("plot-test-{}.svg", std::process::id()));
    fig.save_svg(&path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), svg);
    let _ = std::fs::remove_file(&path);
}

//! Minimal SVG line plots (no dependencies), for stress–strain and energy curves.

use std::fmt::Write;

/// One curve.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points (x, y).
    pub points: &'a [(f64, f64)],
}

const COLORS: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() * step;
    (0..=n * 2).map(|k| first + k as f64 * step).take_while(|v| *v <= hi + 1e-9 * span).collect()
}

/// Opening of an SVG document of `w` × `h` px on a white background.
pub fn svg_open(w: f64, h: f64) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\"><rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    )
}

/// A line plot of `series` with axis labels and a legend.
pub fn line_plot(title: &str, xlabel: &str, ylabel: &str, series: &[Series]) -> String {
    let f = Frame::around(series.iter().flat_map(|s| s.points.iter()));
    let mut s = svg_open(f.w, f.h);
    f.draw_axes(&mut s, title, xlabel, ylabel);
    f.draw_series(&mut s, series);
    s.push_str("</svg>\n");
    s
}

/// A thin unlabelled curve drawn in the colour of legend entry `color`.
pub struct Thin<'a> {
    /// Index of the legend entry whose colour it takes.
    pub color: usize,
    /// Points (x, y).
    pub points: &'a [(f64, f64)],
}

/// Reference points drawn as open circles, with their own legend entry.
pub struct Markers<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points (x, y); point k takes the colour of legend entry k.
    pub points: &'a [(f64, f64)],
}

/// [`line_plot`] with thin extra curves (for example every seed behind
/// their mean or first seed) and reference markers (for example a paper's
/// values), all inside the axes.
pub fn line_plot_with(
    (title, xlabel, ylabel): (&str, &str, &str),
    series: &[Series],
    thin: &[Thin],
    markers: &Markers,
) -> String {
    let all = series.iter().flat_map(|s| s.points.iter()).chain(thin.iter().flat_map(|t| t.points.iter()));
    let f = Frame::around(all.chain(markers.points.iter()));
    let mut s = svg_open(f.w, f.h);
    f.draw_axes(&mut s, title, xlabel, ylabel);
    for t in thin {
        let path: Vec<String> = t
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|p| format!("{:.1},{:.1}", f.sx(p.0), f.sy(p.1)))
            .collect();
        let c = COLORS[t.color % COLORS.len()];
        let _ = writeln!(
            s,
            r#"<polyline fill="none" stroke="{c}" stroke-width="0.7" stroke-opacity="0.6" points="{}"/>"#,
            path.join(" ")
        );
    }
    f.draw_series(&mut s, series);
    for (k, p) in markers.points.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="5" fill="none" stroke="{c}" stroke-width="2"/>"#,
            f.sx(p.0),
            f.sy(p.1)
        );
    }
    let ly = f.mt + 14.0 + 18.0 * series.len() as f64;
    let _ = writeln!(
        s,
        r##"<circle cx="{}" cy="{ly}" r="5" fill="none" stroke="#333" stroke-width="2"/><text x="{}" y="{}">{}</text>"##,
        f.w - f.mr + 20.0,
        f.w - f.mr + 35.0,
        ly + 4.0,
        esc(markers.label)
    );
    s.push_str("</svg>\n");
    s
}

/// The plot area (px: size and margins) and the data range it shows.
struct Frame {
    w: f64,
    h: f64,
    ml: f64,
    mr: f64,
    mt: f64,
    mb: f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    /// A frame around the finite points of `series`, with y from 0 at
    /// most and 5 % of headroom.
    fn around<'a>(points: impl Iterator<Item = &'a (f64, f64)>) -> Self {
        let pts = points.filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in pts {
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if y0 > 0.0 {
            y0 = 0.0;
        }
        if x1 == x0 {
            x1 = x0 + 1.0;
        }
        if y1 == y0 {
            y1 = y0 + 1.0;
        }
        y1 += 0.05 * (y1 - y0);
        Self { w: 720.0, h: 440.0, ml: 80.0, mr: 180.0, mt: 40.0, mb: 60.0, x0, x1, y0, y1 }
    }

    fn sx(&self, x: f64) -> f64 {
        self.ml + (x - self.x0) / (self.x1 - self.x0) * (self.w - self.ml - self.mr)
    }

    fn sy(&self, y: f64) -> f64 {
        self.h - self.mb - (y - self.y0) / (self.y1 - self.y0) * (self.h - self.mt - self.mb)
    }

    /// Title, grid with tick labels, the plot's border and the axis labels.
    fn draw_axes(&self, s: &mut String, title: &str, xlabel: &str, ylabel: &str) {
        let Self { w, h, ml, mr, mt, mb, .. } = *self;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#,
            (ml + w - mr) / 2.0,
            esc(title)
        );
        for t in nice_ticks(self.x0, self.x1, 6) {
            let x = self.sx(t);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}" stroke="#ddd"/><text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"##,
                mt,
                h - mb,
                h - mb + 16.0,
                fmt_tick(t)
            );
        }
        for t in nice_ticks(self.y0, self.y1, 6) {
            let y = self.sy(t);
            let _ = writeln!(
                s,
                r##"<line x1="{ml}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
                w - mr,
                ml - 6.0,
                y + 4.0,
                fmt_tick(t)
            );
        }
        let _ = writeln!(
            s,
            r##"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
            w - ml - mr,
            h - mt - mb
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            (ml + w - mr) / 2.0,
            h - 16.0,
            esc(xlabel)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(18,{}) rotate(-90)" text-anchor="middle">{}</text>"#,
            (mt + h - mb) / 2.0,
            esc(ylabel)
        );
    }

    /// Each series as a polyline, with its legend entry to the right.
    fn draw_series(&self, s: &mut String, series: &[Series]) {
        let (w, mr, mt) = (self.w, self.mr, self.mt);
        for (k, ser) in series.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let path: Vec<String> = ser
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|p| format!("{:.1},{:.1}", self.sx(p.0), self.sy(p.1)))
                .collect();
            let _ =
                writeln!(s, r#"<polyline fill="none" stroke="{c}" stroke-width="1.6" points="{}"/>"#, path.join(" "));
            let ly = mt + 14.0 + 18.0 * k as f64;
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="2"/><text x="{}" y="{}">{}</text>"#,
                w - mr + 10.0,
                w - mr + 30.0,
                w - mr + 35.0,
                ly + 4.0,
                esc(ser.label)
            );
        }
    }
}

fn fmt_tick(v: f64) -> String {
    if v.abs() < 1e-12 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// What [`line_plot_annotated`] marks on a curve.
#[derive(Clone, Debug, Default)]
pub struct Annotations {
    /// A shaded x range with its label (for example a fit window).
    pub band: Option<(f64, f64, String)>,
    /// A marked point with its label (for example the peak).
    pub point: Option<((f64, f64), String)>,
    /// A line of text under the legend (for example "no peak reached").
    pub note: Option<String>,
    /// Arrowheads along the first series, in the order of its points (for
    /// a path that turns back, such as an unloading loop).
    pub arrows: bool,
}

/// [`line_plot`] with a shaded band, a marked point, a note and direction
/// arrows on the first series.
pub fn line_plot_annotated((title, xlabel, ylabel): (&str, &str, &str), series: &[Series], a: &Annotations) -> String {
    let f = Frame::around(series.iter().flat_map(|s| s.points.iter()));
    let mut s = svg_open(f.w, f.h);
    if let Some((lo, hi, _)) = &a.band {
        let (x0, x1) = (f.sx(lo.max(f.x0)), f.sx(hi.min(f.x1)));
        let _ = writeln!(
            s,
            r##"<rect x="{x0:.1}" y="{}" width="{:.1}" height="{}" fill="#fde9b8"/>"##,
            f.mt,
            (x1 - x0).max(0.5),
            f.h - f.mt - f.mb
        );
    }
    f.draw_axes(&mut s, title, xlabel, ylabel);
    f.draw_series(&mut s, series);
    if let (true, Some(first)) = (a.arrows, series.first()) {
        f.draw_arrows(&mut s, first.points, COLORS[0]);
    }
    if let Some(((x, y), label)) = &a.point {
        let (px, py) = (f.sx(*x), f.sy(*y));
        let _ = writeln!(
            s,
            r##"<circle cx="{px:.1}" cy="{py:.1}" r="5" fill="none" stroke="#000" stroke-width="1.5"/><text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
            px,
            (py - 10.0).max(f.mt + 12.0),
            esc(label)
        );
    }
    let legend_below = f.mt + 14.0 + 18.0 * series.len() as f64;
    let mut notes: Vec<String> = Vec::new();
    if let Some((_, _, label)) = &a.band {
        notes.push(label.clone());
    }
    notes.extend(a.note.iter().cloned());
    let mut y = legend_below + 6.0;
    for note in notes {
        let _ = writeln!(s, r#"<text x="{}" y="{y:.1}" font-size="10">"#, f.w - f.mr + 10.0);
        // Wrapped by word to the legend's width.
        let mut line = String::new();
        for word in note.split(' ') {
            if line.len() + word.len() > 26 && !line.is_empty() {
                let _ = writeln!(s, r#"<tspan x="{}" dy="13">{}</tspan>"#, f.w - f.mr + 10.0, esc(&line));
                y += 13.0;
                line.clear();
            }
            line = if line.is_empty() { word.to_string() } else { format!("{line} {word}") };
        }
        let _ = writeln!(s, r#"<tspan x="{}" dy="13">{}</tspan></text>"#, f.w - f.mr + 10.0, esc(&line));
        y += 13.0 + 8.0;
    }
    s.push_str("</svg>\n");
    s
}

impl Frame {
    /// Six arrowheads spread along `points`, each pointing the way the
    /// points go there.
    fn draw_arrows(&self, s: &mut String, points: &[(f64, f64)], colour: &str) {
        let n = points.len();
        if n < 8 {
            return;
        }
        for k in 1..=6 {
            let i = k * (n - 1) / 7;
            let (a, b) = (points[i], points[(i + 2).min(n - 1)]);
            let (ax, ay, bx, by) = (self.sx(a.0), self.sy(a.1), self.sx(b.0), self.sy(b.1));
            let (dx, dy) = (bx - ax, by - ay);
            let len = (dx * dx + dy * dy).sqrt();
            if len < 1e-9 {
                continue;
            }
            let (ux, uy) = (dx / len, dy / len);
            let tip = (ax + 6.0 * ux, ay + 6.0 * uy);
            let left = (ax - 4.0 * uy - 3.0 * ux, ay + 4.0 * ux - 3.0 * uy);
            let right = (ax + 4.0 * uy - 3.0 * ux, ay - 4.0 * ux - 3.0 * uy);
            let _ = writeln!(
                s,
                r#"<polygon points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}" fill="{colour}"/>"#,
                tip.0, tip.1, left.0, left.1, right.0, right.1
            );
        }
    }
}

//! The `--svg` chart, written by hand (a few hundred lines beat a plotting dependency).
//!
//! Panel 1, *lateness over time*: per summary window the p50/p99/max wake lateness as lines
//! against time since the run's start, every selected miss as a red dot at its lateness
//! (finished − deadline), log y axis; damped and stale episodes shade the time they cover.
//! Panel 2, *events*, on the same time axis: one lane each for restarts, port errors, rejected and
//! unreachable commands (a tick per record) and stale and damped episodes (a bar from start to
//! end), each mark with a `<title>` saying what it was. Panel 3, *latency histograms*: wake
//! lateness and tick time from the merged hdr histograms, log x (10 bins a decade) and log count.
//! Each miss dot has `class="miss"`, each event mark the class of its `event` (`damped`,
//! `stale`, `rejected`, …), so a test (or a person with a text editor) can count them.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::analyze::Plot;
use crate::hist::Hist;
use crate::report::ReviewSummary;
use crate::schema::Percentiles;
use crate::text::{event_detail, thousands};

const W: f64 = 1000.0;
const H: f64 = 1100.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 970.0;
const P1_TOP: f64 = 125.0;
const P1_BOTTOM: f64 = 445.0;
const EV_TOP: f64 = 530.0;
const EV_LANE: f64 = 18.0;
const EV_BOTTOM: f64 = EV_TOP + 6.0 * EV_LANE;
const P2_TOP: f64 = 720.0;
const P2_BOTTOM: f64 = 1040.0;
/// More dots than this would make a file no viewer opens; the worst are kept.
const MAX_MISS_MARKERS: usize = 20_000;
const BINS_PER_DECADE: f64 = 10.0;

const C_P50: &str = "#1f77b4";
const C_P99: &str = "#ff7f0e";
const C_MAX: &str = "#7f3fbf";
const C_MISS: &str = "#d62728";
const C_WAKE: &str = "#1f77b4";
/// The event lanes, top to bottom: the `event` tag, its label and colour.
const LANES: [(&str, &str, &str); 6] = [
    ("restart", "restart", "#000000"),
    ("port-error", "port error", "#d62728"),
    ("rejected", "rejected", "#e377c2"),
    ("unreachable", "unreachable", "#8c564b"),
    ("stale", "stale", "#7f7f7f"),
    ("damped", "damped", "#9467bd"),
];
const C_TICK: &str = "#2ca02c";

/// Escapes text for XML content and attributes.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if c.is_control() => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// A log10 axis: `[10^lo, 10^hi]` mapped to `[p0, p1]` pixels; the lower end may sit below a
/// whole decade (`floor`) so that the smallest values do not vanish into the axis.
#[derive(Debug, Clone, Copy)]
struct LogAxis {
    lo: i32,
    hi: i32,
    floor: f64,
    p0: f64,
    p1: f64,
}

impl LogAxis {
    /// Whole decades covering `[min, max]` (both > 0).
    fn covering(min: f64, max: f64, p0: f64, p1: f64) -> Self {
        let lo = clamp_exp(min.max(1.0).log10().floor());
        let mut hi = clamp_exp(max.max(1.0).log10().ceil());
        if hi <= lo {
            hi = lo + 1;
        }
        Self { lo, hi, floor: f64::from(lo), p0, p1 }
    }

    /// The same, reaching `below` decades under the lowest one.
    fn with_margin(mut self, below: f64) -> Self {
        self.floor = f64::from(self.lo) - below;
        self
    }

    fn px(&self, v: f64) -> f64 {
        let l = if v > 0.0 { v.log10() } else { self.floor };
        let l = l.clamp(self.floor, f64::from(self.hi));
        self.p0 + (l - self.floor) / (f64::from(self.hi) - self.floor) * (self.p1 - self.p0)
    }

    /// Every decade `k` with the pixel of its major tick (10^k) and those of its minor ticks
    /// (2..9 × 10^k; none above the last major tick).
    fn decades(&self) -> impl Iterator<Item = (i32, f64, impl Iterator<Item = f64> + '_)> + '_ {
        (self.lo..=self.hi).map(move |k| {
            let minors = if k < self.hi { 2..10 } else { 0..0 };
            (k, self.px(10_f64.powi(k)), minors.map(move |m| self.px(f64::from(m) * 10_f64.powi(k))))
        })
    }
}

fn clamp_exp(x: f64) -> i32 {
    // Decades of nanoseconds or counts: 0..=19 covers all of u64.
    #[allow(clippy::cast_possible_truncation)]
    let e = x.clamp(0.0, 19.0) as i32;
    e
}

/// A linear axis.
#[derive(Debug, Clone, Copy)]
struct LinAxis {
    lo: f64,
    hi: f64,
    p0: f64,
    p1: f64,
}

impl LinAxis {
    fn px(&self, v: f64) -> f64 {
        self.p0 + (v - self.lo) / (self.hi - self.lo) * (self.p1 - self.p0)
    }
}

/// `1 µs`, `10 ms`, …: the label of 10^k nanoseconds.
fn ns_decade_label(k: i32) -> String {
    let units = ["ns", "µs", "ms", "s"];
    let u = usize::try_from((k / 3).min(3)).unwrap_or(0);
    let rest = k - i32::try_from(u).unwrap_or(0) * 3;
    let n = 10_u64.pow(u32::try_from(rest).unwrap_or(0));
    format!("{n} {}", units.get(u).copied().unwrap_or("s"))
}

/// `1`, `10`, `100`, `1k`, …, `1M`, …: the label of 10^k counts.
fn count_decade_label(k: i32) -> String {
    match k {
        0..=2 => 10_u64.pow(u32::try_from(k).unwrap_or(0)).to_string(),
        3..=5 => format!("{}k", 10_u64.pow(u32::try_from(k - 3).unwrap_or(0))),
        6..=8 => format!("{}M", 10_u64.pow(u32::try_from(k - 6).unwrap_or(0))),
        _ => format!("1e{k}"),
    }
}

/// Tick step (s) for a time axis spanning `span` seconds: ~6–10 ticks.
fn time_step(span: f64) -> f64 {
    const STEPS: [f64; 22] = [
        0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 30.0, 60.0, 120.0,
        300.0, 600.0, 900.0, 1800.0, 3600.0,
    ];
    for s in STEPS {
        if span / s <= 10.0 {
            return s;
        }
    }
    let hours = (span / 3600.0 / 8.0).ceil().max(1.0);
    hours * 3600.0
}

fn time_label(t: f64, step: f64) -> String {
    let neg = if t < 0.0 { "-" } else { "" };
    let t = t.abs();
    if step < 1.0 {
        let decimals = if step < 0.01 {
            3
        } else if step < 0.1 {
            2
        } else {
            1
        };
        return format!("{neg}{t:.decimals$}s");
    }
    // Whole seconds from here on.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let s = t.round() as u64;
    let (h, m, sec) = (s / 3600, s / 60 % 60, s % 60);
    if step < 60.0 {
        if s < 60 {
            format!("{neg}{s}s")
        } else if h == 0 {
            format!("{neg}{m}m{sec:02}s")
        } else {
            format!("{neg}{h}h{m:02}m{sec:02}s")
        }
    } else if h == 0 {
        format!("{neg}{m}m")
    } else if m == 0 {
        format!("{neg}{h}h")
    } else {
        format!("{neg}{h}h{m:02}m")
    }
}

/// Renders the chart.
pub(crate) fn render(s: &ReviewSummary, plot: &Plot) -> String {
    let mut o = String::with_capacity(64 * 1024);
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif" font-size="12">"#
    );
    let _ = writeln!(o, r#"<rect x="0" y="0" width="{W}" height="{H}" fill="white"/>"#);

    let mut manipulators: Vec<&str> =
        s.runs.iter().filter_map(|r| r.start.as_ref().map(|st| st.manipulator.as_str())).collect();
    manipulators.dedup();
    let manip =
        if manipulators.is_empty() { "unknown manipulator".to_string() } else { manipulators.join(", ") };
    let _ = writeln!(
        o,
        r#"<text x="{}" y="30" text-anchor="middle" font-size="18" font-weight="bold">dujd deadline review — {} — run {}</text>"#,
        W / 2.0,
        esc(&manip),
        s.origin.date()
    );
    let rate = s.counts.miss_rate_percent.map_or_else(String::new, |r| format!(" ({r:.4} %)"));
    let plural =
        |n: u64, one: &str, many: &str| format!("{} {}", thousands(n), if n == 1 { one } else { many });
    let records = if s.counts.miss_records == s.counts.misses {
        String::new()
    } else {
        format!(" · {}", plural(s.counts.miss_records, "miss record", "miss records"))
    };
    let _ = writeln!(
        o,
        r##"<text x="{}" y="52" text-anchor="middle" fill="#444">{} → {} UTC · {} ticks · {}{}{}</text>"##,
        W / 2.0,
        esc(&s.first.short()),
        esc(&s.last.short()),
        s.counts.ticks.map_or_else(|| "?".into(), thousands),
        plural(s.counts.misses, "miss", "misses"),
        esc(&rate),
        records
    );

    let x = time_axis(plot);
    lateness_panel(&mut o, s, plot, &x);
    events_panel(&mut o, plot, &x);
    histogram_panel(&mut o, s, plot);
    o.push_str("</svg>\n");
    o
}

fn frame(o: &mut String, top: f64, bottom: f64, title: &str) {
    let _ = writeln!(
        o,
        r#"<text x="{LEFT}" y="{}" font-size="14" font-weight="bold">{}</text>"#,
        top - 33.0,
        esc(title)
    );
    let _ = writeln!(
        o,
        r##"<rect x="{LEFT}" y="{top}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
        RIGHT - LEFT,
        bottom - top
    );
}

fn log_y_axis(o: &mut String, y: &LogAxis, label: impl Fn(i32) -> String, name: &str, top: f64, bottom: f64) {
    for (k, py, minors) in y.decades() {
        let _ = writeln!(
            o,
            r##"<line x1="{LEFT}" y1="{py:.1}" x2="{RIGHT}" y2="{py:.1}" stroke="#ddd"/><line x1="{}" y1="{py:.1}" x2="{LEFT}" y2="{py:.1}" stroke="#333"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
            LEFT - 5.0,
            LEFT - 8.0,
            py + 4.0,
            esc(&label(k))
        );
        for pm in minors {
            let _ = writeln!(
                o,
                r##"<line x1="{}" y1="{pm:.1}" x2="{LEFT}" y2="{pm:.1}" stroke="#333"/>"##,
                LEFT - 3.0
            );
        }
    }
    let cy = (top + bottom) / 2.0;
    let _ = writeln!(
        o,
        r#"<text x="22" y="{cy:.1}" text-anchor="middle" transform="rotate(-90 22 {cy:.1})">{}</text>"#,
        esc(name)
    );
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy)]
enum Key {
    Line,
    Dashed,
    Dot,
}

/// A one-row legend between a panel's title and its frame, so it never hides data.
fn legend(o: &mut String, y: f64, items: &[(&str, &str, Key)]) {
    let mut x = LEFT;
    for (color, label, key) in items {
        match key {
            Key::Dot => {
                let _ = writeln!(o, r#"<circle cx="{}" cy="{y}" r="3.5" fill="{color}"/>"#, x + 12.0);
            }
            Key::Line | Key::Dashed => {
                let dash = if matches!(key, Key::Dashed) { r#" stroke-dasharray="5,4""# } else { "" };
                let _ = writeln!(
                    o,
                    r#"<line x1="{x}" y1="{y}" x2="{}" y2="{y}" stroke="{color}" stroke-width="2.5"{dash}/>"#,
                    x + 24.0
                );
            }
        }
        let _ = writeln!(o, r##"<text x="{}" y="{}" fill="#222">{}</text>"##, x + 30.0, y + 4.0, esc(label));
        #[allow(clippy::cast_precision_loss)]
        let width = label.chars().count() as f64 * 6.6;
        x += 30.0 + width + 26.0;
    }
}

/// Windows sharing a pixel column: p50 averaged, p99 and max the largest.
fn decimate(points: &[(f64, Percentiles)], x: &LinAxis) -> Vec<(f64, f64, f64, f64)> {
    let mut out: Vec<(f64, f64, f64, f64, f64)> = Vec::new(); // px, p50 sum, n, p99, max
    for (t, p) in points {
        let px = x.px(*t).round();
        #[allow(clippy::cast_precision_loss)]
        let (p50, p99, max) = (p.p50 as f64, p.p99 as f64, p.max as f64);
        match out.last_mut() {
            Some(last) if (last.0 - px).abs() < 0.5 => {
                last.1 += p50;
                last.2 += 1.0;
                last.3 = last.3.max(p99);
                last.4 = last.4.max(max);
            }
            _ => out.push((px, p50, 1.0, p99, max)),
        }
    }
    out.into_iter().map(|(px, sum, n, p99, max)| (px, sum / n, p99, max)).collect()
}

/// The time axis of the lateness and event panels: every window, miss and event.
fn time_axis(plot: &Plot) -> LinAxis {
    let xs = plot
        .windows
        .iter()
        .flatten()
        .map(|(t, _)| *t)
        .chain(plot.misses.iter().map(|(t, _)| *t))
        .chain(plot.events.iter().flat_map(|(t, end, _)| [Some(*t), *end]).flatten());
    let (mut xmin, mut xmax) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| (a.min(t), b.max(t)));
    if !xmin.is_finite() {
        (xmin, xmax) = (0.0, 1.0);
    }
    if xmin > 0.0 && xmin < 0.2 * xmax {
        xmin = 0.0;
    }
    if xmax - xmin < 1e-3 {
        xmin -= 0.5;
        xmax += 0.5;
    }
    LinAxis { lo: xmin, hi: xmax, p0: LEFT, p1: RIGHT }
}

/// The pixel span of an event: `[x0, x1]`, at least 2 px wide.
fn event_span(x: &LinAxis, t: f64, end: Option<f64>) -> (f64, f64) {
    let x0 = x.px(t);
    let x1 = end.map_or(x0, |e| x.px(e));
    if x1 - x0 < 2.0 {
        (x0 - 1.0, x0 + 1.0)
    } else {
        (x0, x1)
    }
}

fn lateness_panel(o: &mut String, s: &ReviewSummary, plot: &Plot, x: &LinAxis) {
    frame(
        o,
        P1_TOP,
        P1_BOTTOM,
        "Lateness over time: wake lateness per 1 s summary window, every miss, damped/stale shaded",
    );
    let (xmin, xmax) = (x.lo, x.hi);
    // Episodes first, so that the data is drawn over them.
    for (t, end, r) in &plot.events {
        let Some(&(class, _, color)) = LANES.iter().find(|l| l.0 == r.event()) else { continue };
        if end.is_none() {
            continue;
        }
        let (x0, x1) = event_span(x, *t, *end);
        let _ = writeln!(
            o,
            r#"<rect class="band-{class}" x="{x0:.1}" y="{P1_TOP}" width="{:.1}" height="{}" fill="{color}" fill-opacity="0.12"/>"#,
            x1 - x0,
            P1_BOTTOM - P1_TOP
        );
    }
    #[allow(clippy::cast_precision_loss)]
    let ys = plot
        .windows
        .iter()
        .flatten()
        .flat_map(|(_, p)| [p.p50 as f64, p.p99 as f64, p.max as f64])
        .chain(plot.misses.iter().map(|(_, l)| *l as f64))
        .filter(|v| *v > 0.0);
    let (ymin, ymax) = ys.fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(v), b.max(v)));
    let y = if ymin.is_finite() {
        LogAxis::covering(ymin, ymax, P1_BOTTOM, P1_TOP)
    } else {
        LogAxis::covering(1e3, 1e6, P1_BOTTOM, P1_TOP)
    };
    log_y_axis(o, &y, ns_decade_label, "wake lateness, miss lateness", P1_TOP, P1_BOTTOM);

    // Time ticks.
    let step = time_step(xmax - xmin);
    let mut t = (xmin / step).ceil() * step;
    while t <= xmax + step * 1e-9 {
        let px = x.px(t);
        let _ = writeln!(
            o,
            r##"<line x1="{px:.1}" y1="{P1_TOP}" x2="{px:.1}" y2="{P1_BOTTOM}" stroke="#eee"/><line x1="{px:.1}" y1="{P1_BOTTOM}" x2="{px:.1}" y2="{}" stroke="#333"/><text x="{px:.1}" y="{}" text-anchor="middle">{}</text>"##,
            P1_BOTTOM + 5.0,
            P1_BOTTOM + 19.0,
            esc(&time_label(t, step))
        );
        t += step;
    }
    let _ = writeln!(
        o,
        r#"<text x="{}" y="{}" text-anchor="middle">time since start of run ({})</text>"#,
        (LEFT + RIGHT) / 2.0,
        P1_BOTTOM + 38.0,
        esc(&s.origin.short())
    );

    let _ = writeln!(o, r#"<g clip-path="none">"#);
    for run in &plot.windows {
        let pts = decimate(run, x);
        if pts.is_empty() {
            continue;
        }
        for (class, color, pick) in [("p50", C_P50, 1_usize), ("p99", C_P99, 2), ("max", C_MAX, 3)] {
            let mut points = String::new();
            for p in &pts {
                let v = match pick {
                    1 => p.1,
                    2 => p.2,
                    _ => p.3,
                };
                let _ = write!(points, "{:.1},{:.1} ", p.0, y.px(v));
            }
            let _ = writeln!(
                o,
                r#"<polyline class="{class}" fill="none" stroke="{color}" stroke-width="1.4" stroke-linejoin="round" points="{}"/>"#,
                points.trim_end()
            );
            if pts.len() == 1 {
                let _ = writeln!(
                    o,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="2" fill="{color}"/>"#,
                    pts[0].0,
                    y.px(match pick {
                        1 => pts[0].1,
                        2 => pts[0].2,
                        _ => pts[0].3,
                    })
                );
            }
        }
    }
    let _ = writeln!(o, "</g>");

    // Misses, the worst if there are too many.
    let mut misses: Vec<&(f64, i64)> = plot.misses.iter().collect();
    let shown_all = misses.len() <= MAX_MISS_MARKERS;
    if !shown_all {
        misses.sort_by_key(|m| std::cmp::Reverse(m.1));
        misses.truncate(MAX_MISS_MARKERS);
    }
    let _ = writeln!(o, r#"<g fill="{C_MISS}" fill-opacity="0.8">"#);
    for (t, l) in misses {
        #[allow(clippy::cast_precision_loss)]
        let v = *l as f64;
        let _ = writeln!(o, r#"<circle class="miss" cx="{:.1}" cy="{:.1}" r="3"/>"#, x.px(*t), y.px(v));
    }
    let _ = writeln!(o, "</g>");
    let miss_label = if shown_all {
        format!("deadline miss ({}): lateness = finished − deadline", plot.misses.len())
    } else {
        format!("worst {MAX_MISS_MARKERS} of {} misses: lateness", plot.misses.len())
    };
    legend(
        o,
        P1_TOP - 12.0,
        &[
            (C_MAX, "window max", Key::Line),
            (C_P99, "window p99", Key::Line),
            (C_P50, "window p50", Key::Line),
            (C_MISS, &miss_label, Key::Dot),
        ],
    );
}

/// The event lanes on the lateness panel's time axis.
fn events_panel(o: &mut String, plot: &Plot, x: &LinAxis) {
    frame(
        o,
        EV_TOP,
        EV_BOTTOM,
        "Events: restarts, port errors, rejected and unreachable commands, stale and damped episodes",
    );
    let mut drawn = [0_usize; LANES.len()];
    for (lane, (_, label, _)) in LANES.iter().enumerate() {
        #[allow(clippy::cast_precision_loss)]
        let y = EV_TOP + (lane as f64 + 0.5) * EV_LANE;
        let _ = writeln!(
            o,
            r##"<line x1="{LEFT}" y1="{y:.1}" x2="{RIGHT}" y2="{y:.1}" stroke="#eee"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
            LEFT - 8.0,
            y + 4.0,
            esc(label)
        );
    }
    for (t, end, r) in &plot.events {
        let Some(lane) = LANES.iter().position(|l| l.0 == r.event()) else { continue };
        if drawn[lane] >= MAX_MISS_MARKERS {
            continue;
        }
        drawn[lane] += 1;
        let (class, _, color) = LANES[lane];
        #[allow(clippy::cast_precision_loss)]
        let top = EV_TOP + lane as f64 * EV_LANE + 3.0;
        let title = esc(&format!("{}: {}", r.event(), event_detail(r)));
        if end.is_some() {
            let (x0, x1) = event_span(x, *t, *end);
            let _ = writeln!(
                o,
                r#"<rect class="{class}" x="{x0:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="{color}" fill-opacity="0.7"><title>{title}</title></rect>"#,
                x1 - x0,
                EV_LANE - 6.0
            );
        } else {
            let px = x.px(*t);
            let _ = writeln!(
                o,
                r#"<line class="{class}" x1="{px:.1}" y1="{top:.1}" x2="{px:.1}" y2="{:.1}" stroke="{color}" stroke-width="2"><title>{title}</title></line>"#,
                top + EV_LANE - 6.0
            );
        }
    }
    if plot.events.is_empty() {
        let _ = writeln!(
            o,
            r##"<text x="{}" y="{}" text-anchor="middle" fill="#666">no event records in the selection</text>"##,
            (LEFT + RIGHT) / 2.0,
            (EV_TOP + EV_BOTTOM) / 2.0 + 4.0
        );
    }
}

/// Counts per log bin (index = floor(log10(v) · BINS_PER_DECADE)).
fn log_bins(h: &Hist) -> BTreeMap<i32, u64> {
    let mut bins = BTreeMap::new();
    for v in h.iter_recorded() {
        #[allow(clippy::cast_precision_loss)]
        let value = v.value_iterated_to().max(1) as f64;
        #[allow(clippy::cast_possible_truncation)]
        let bin = (value.log10() * BINS_PER_DECADE).floor().clamp(0.0, 200.0) as i32;
        *bins.entry(bin).or_insert(0_u64) += v.count_at_value();
    }
    bins
}

/// One histogram series: class suffix, colour, name, log bins, percentiles.
type Series<'a> = (&'static str, &'static str, &'static str, BTreeMap<i32, u64>, Option<&'a Percentiles>);

fn histogram_panel(o: &mut String, s: &ReviewSummary, plot: &Plot) {
    let approx = if s.latency.exact {
        String::new()
    } else {
        format!(" — approximate ({} windows from percentiles)", s.latency.approximate_windows)
    };
    frame(
        o,
        P2_TOP,
        P2_BOTTOM,
        &format!("Latency histograms over the selection (merged hdr histograms){approx}"),
    );
    let series: Vec<Series<'_>> = [
        ("wake", C_WAKE, "wake lateness", plot.wake.as_ref(), s.latency.wake_lateness.as_ref()),
        ("tick", C_TICK, "tick time", plot.tick.as_ref(), s.latency.tick_time.as_ref()),
    ]
    .into_iter()
    .filter_map(|(c, col, name, h, p)| h.map(|h| (c, col, name, log_bins(h), p)))
    .collect();
    let lo_bin = series.iter().filter_map(|x| x.3.keys().next().copied()).min();
    let hi_bin = series.iter().filter_map(|x| x.3.keys().next_back().copied()).max();
    let (Some(lo_bin), Some(hi_bin)) = (lo_bin, hi_bin) else {
        let _ = writeln!(
            o,
            r##"<text x="{}" y="{}" text-anchor="middle" fill="#666">no histogram data in the selection</text>"##,
            (LEFT + RIGHT) / 2.0,
            (P2_TOP + P2_BOTTOM) / 2.0
        );
        return;
    };
    let bpd = 10_i32;
    let lo = lo_bin.div_euclid(bpd);
    let x = LogAxis {
        lo,
        hi: (hi_bin + bpd).div_euclid(bpd).max(lo + 1),
        floor: f64::from(lo),
        p0: LEFT,
        p1: RIGHT,
    };
    let max_count = series.iter().flat_map(|x| x.3.values().copied()).max().unwrap_or(1);
    // A third of a decade under 1, so that a bin holding a single tick still shows.
    #[allow(clippy::cast_precision_loss)]
    let y = LogAxis::covering(1.0, max_count as f64, P2_BOTTOM, P2_TOP).with_margin(0.3);
    log_y_axis(o, &y, count_decade_label, "ticks per bin (10 bins/decade)", P2_TOP, P2_BOTTOM);
    for (k, px, minors) in x.decades() {
        let _ = writeln!(
            o,
            r##"<line x1="{px:.1}" y1="{P2_TOP}" x2="{px:.1}" y2="{P2_BOTTOM}" stroke="#ddd"/><line x1="{px:.1}" y1="{P2_BOTTOM}" x2="{px:.1}" y2="{}" stroke="#333"/><text x="{px:.1}" y="{}" text-anchor="middle">{}</text>"##,
            P2_BOTTOM + 5.0,
            P2_BOTTOM + 19.0,
            esc(&ns_decade_label(k))
        );
        for pm in minors {
            let _ = writeln!(
                o,
                r##"<line x1="{pm:.1}" y1="{P2_BOTTOM}" x2="{pm:.1}" y2="{}" stroke="#333"/>"##,
                P2_BOTTOM + 3.0
            );
        }
    }
    let _ = writeln!(
        o,
        r#"<text x="{}" y="{}" text-anchor="middle">latency (log scale)</text>"#,
        (LEFT + RIGHT) / 2.0,
        P2_BOTTOM + 38.0
    );
    let bin_px = |b: i32| x.px(10_f64.powf(f64::from(b) / BINS_PER_DECADE));
    let mut legend_items = Vec::new();
    for (class, color, name, bins, pct) in &series {
        let mut d = format!("M{:.1},{P2_BOTTOM:.1}", bin_px(lo_bin));
        for b in lo_bin..=hi_bin {
            #[allow(clippy::cast_precision_loss)]
            let py = bins.get(&b).map_or(P2_BOTTOM, |&c| y.px(c as f64));
            let _ = write!(d, " L{:.1},{py:.1} L{:.1},{py:.1}", bin_px(b), bin_px(b + 1));
        }
        let _ = write!(d, " L{:.1},{P2_BOTTOM:.1} Z", bin_px(hi_bin + 1));
        let _ = writeln!(
            o,
            r#"<path class="hist-{class}" d="{d}" fill="{color}" fill-opacity="0.18" stroke="{color}" stroke-width="1.5"/>"#
        );
        if let Some(p) = pct {
            #[allow(clippy::cast_precision_loss)]
            let px = x.px(p.p99 as f64);
            let _ = writeln!(
                o,
                r#"<line x1="{px:.1}" y1="{P2_TOP}" x2="{px:.1}" y2="{P2_BOTTOM}" stroke="{color}" stroke-dasharray="5,4"/>"#
            );
        }
        legend_items.push((
            *color,
            format!(
                "{name}{}",
                pct.map_or_else(String::new, |p| format!(
                    " (p99 {}, max {})",
                    crate::time::human_ns(p.p99),
                    crate::time::human_ns(p.max)
                ))
            ),
        ));
    }
    let mut items: Vec<(&str, &str, Key)> =
        legend_items.iter().map(|(c, l)| (*c, l.as_str(), Key::Line)).collect();
    items.push(("#666", "p99", Key::Dashed));
    legend(o, P2_TOP - 12.0, &items);
}

//! Bar charts of the two tables: Table 1 as grouped bars, ours (Pascal VOC, and for the
//! classif.+local. error also scored as the original code) beside the paper's with ±1 sample
//! std error bars when several seeds ran (`table1`), and the appendix's per-landmark AP as
//! horizontal bars for the four ablations, ours and the paper's side by side (`landmark_ap`).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::ablation::Ablation;
use crate::appendix::Appendix;
use crate::plot::style::{LABEL_PX, TICK_PX, TITLE_PX, ablation_color, anchored, lighten, text};
use crate::plot::ticks::Ticks;
use crate::plot::{DrawResult, Plot};
use crate::stats::{Spread, fixed1};
use crate::table1::Table1;

/// How much the paper's bars are mixed with white.
const PAPER_LIGHTEN: f64 = 0.55;

/// One group of [`Table1Plot`]: an ablation's value, ours and the paper's, percent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarGroup {
    /// The ablation.
    pub ablation: Ablation,
    /// Ours (Pascal VOC), percent (mean, std over seeds); `None` without runs.
    pub ours: Option<Spread>,
    /// Ours scored as the original code, percent; `None` without runs that log it (and
    /// always for the classification error, which both scorings compute alike).
    pub original: Option<Spread>,
    /// The paper's, percent; `None` where the paper has no value.
    pub paper: Option<f64>,
}

/// Table 1 as two panels of grouped bars: classification error and classif.+local. error.
/// A panel draws the bar scored as the original code only when some group has it.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1Plot {
    /// Classification error per ablation.
    pub classification: Vec<BarGroup>,
    /// Classification + localization error per ablation.
    pub cls_loc: Vec<BarGroup>,
}

type Pick = fn(&crate::table1::Table1Row) -> (Option<Spread>, Option<Spread>, Option<f64>);

impl Table1Plot {
    /// The bars of `table`.
    pub fn from_table(table: &Table1) -> Self {
        let groups = |pick: Pick| {
            table
                .rows
                .iter()
                .map(|r| {
                    let (ours, original, paper) = pick(r);
                    BarGroup {
                        ablation: r.ablation,
                        ours: ours.map(|s| s.scaled(100.0)),
                        original: original.map(|s| s.scaled(100.0)),
                        paper,
                    }
                })
                .collect()
        };
        Self {
            classification: groups(|r| {
                (
                    r.classification_error,
                    None,
                    r.paper.map(|p| p.classification_error_pct),
                )
            }),
            cls_loc: groups(|r| {
                (
                    r.cls_loc_error,
                    r.cls_loc_error_original,
                    r.paper.map(|p| p.cls_loc_error_pct),
                )
            }),
        }
    }
}

/// How one bar of a group is filled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BarStyle {
    /// Solid in the ablation's colour (ours, Pascal VOC).
    Solid,
    /// White with a thick border in the ablation's colour (ours scored as the original code).
    Outlined,
    /// The ablation's colour mixed with white (the paper's).
    Pale,
}

impl BarStyle {
    fn draw<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
        self,
        chart: &mut ChartContext<'_, DB, CT>,
        corners: [(f64, f64); 2],
        color: RGBColor,
    ) -> DrawResult<DB> {
        match self {
            Self::Solid => {
                chart.draw_series(std::iter::once(Rectangle::new(corners, color.filled())))?
            }
            Self::Pale => chart.draw_series(std::iter::once(Rectangle::new(
                corners,
                lighten(color, PAPER_LIGHTEN).filled(),
            )))?,
            Self::Outlined => chart.draw_series([
                Rectangle::new(corners, WHITE.filled()),
                Rectangle::new(corners, color.stroke_width(3)),
            ])?,
        };
        Ok(())
    }

    /// A legend swatch of this style in `color`, centred vertically on `y`.
    fn swatch(self, (x, y): (i32, i32), color: RGBColor) -> Rectangle<(i32, i32)> {
        let corners = [(x, y - 6), (x + 14, y + 6)];
        match self {
            Self::Solid => Rectangle::new(corners, color.filled()),
            Self::Outlined => Rectangle::new(corners, color.stroke_width(3)),
            Self::Pale => Rectangle::new(corners, lighten(color, PAPER_LIGHTEN).filled()),
        }
    }
}

/// The top of a percent axis showing `values` with room for the value labels and the
/// legend: 1.3 x the largest, at least 5 and at most 130.
fn percent_axis_top(values: impl Iterator<Item = f64>) -> f64 {
    (values.fold(0.0, f64::max) * 1.3).clamp(5.0, 130.0)
}

/// The bars of `group`, left to right: (style, value with its std, text when missing);
/// the bar scored as the original code only with `show_original`.
fn bars_of(group: &BarGroup, show_original: bool) -> Vec<(BarStyle, Option<Spread>, &'static str)> {
    let mut bars = vec![(BarStyle::Solid, group.ours, "no run")];
    if show_original {
        bars.push((BarStyle::Outlined, group.original, "-"));
    }
    bars.push((
        BarStyle::Pale,
        group.paper.map(|mean| Spread {
            mean,
            std: None,
            n: 1,
        }),
        "n/a",
    ));
    bars
}

fn draw_groups<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    title: &str,
    groups: &[BarGroup],
) -> DrawResult<DB> {
    let show_original = groups.iter().any(|g| g.original.is_some());
    let top = percent_axis_top(groups.iter().flat_map(|g| {
        bars_of(g, show_original)
            .into_iter()
            .map(|(_, v, _)| v.map_or(0.0, |s| s.mean + s.std.unwrap_or(0.0)))
    }));
    let ticks = Ticks::covering(0.0, top, 11);
    let n = groups.len() as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(LABEL_PX + 2))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(55)
        .build_cartesian_2d(-0.5..n - 0.5, ticks.axis())?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_label_formatter(&|_| String::new())
        .y_desc("error (%)")
        .label_style(text(TICK_PX))
        .axis_desc_style(text(LABEL_PX))
        .light_line_style(WHITE)
        .draw()?;
    let slots = if show_original { 3.0 } else { 2.0 };
    let width = 0.72 / slots;
    for (i, g) in groups.iter().enumerate() {
        let x = i as f64;
        let color = ablation_color(g.ablation);
        let (label_x, label_y) = chart.backend_coord(&(x, 0.0));
        root.draw(&Text::new(
            g.ablation.paper_name().to_owned(),
            (label_x, label_y + 10),
            anchored(TICK_PX, HPos::Center, VPos::Top),
        ))?;
        for (k, (style, value, missing)) in bars_of(g, show_original).into_iter().enumerate() {
            let left = x - slots * width / 2.0 + k as f64 * width;
            let centre = left + width / 2.0;
            let Some(Spread { mean, std, .. }) = value else {
                let (px, py) = chart.backend_coord(&(centre, 0.0));
                root.draw(&Text::new(
                    missing.to_owned(),
                    (px, py - 4),
                    anchored(TICK_PX, HPos::Center, VPos::Bottom),
                ))?;
                continue;
            };
            style.draw(&mut chart, [(left, 0.0), (left + width, mean)], color)?;
            let (px, py) = chart.backend_coord(&(centre, mean + std.unwrap_or(0.0)));
            root.draw(&Text::new(
                fixed1(mean),
                (px, py - 4),
                anchored(TICK_PX, HPos::Center, VPos::Bottom),
            ))?;
            if let Some(std) = std {
                let cap = width / 5.0;
                let (lo, hi) = ((mean - std).max(0.0), mean + std);
                chart.draw_series([
                    PathElement::new(vec![(centre, lo), (centre, hi)], BLACK.stroke_width(2)),
                    PathElement::new(
                        vec![(centre - cap, lo), (centre + cap, lo)],
                        BLACK.stroke_width(2),
                    ),
                    PathElement::new(
                        vec![(centre - cap, hi), (centre + cap, hi)],
                        BLACK.stroke_width(2),
                    ),
                ])?;
            }
        }
    }
    let dark = RGBColor(90, 90, 90);
    let mut legend = vec![(
        BarStyle::Solid,
        if show_original {
            "ours, Pascal VOC (bar; ±1 std over seeds when several)"
        } else {
            "ours (bar; ±1 std over seeds when several)"
        },
    )];
    if show_original {
        legend.push((BarStyle::Outlined, "ours scored as the original code"));
    }
    legend.push((BarStyle::Pale, "paper"));
    for (style, label) in legend {
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(label)
            .legend(move |p| style.swatch(p, dark));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE)
        .border_style(BLACK)
        .label_font(text(TICK_PX))
        .draw()
}

impl Plot for Table1Plot {
    fn name(&self) -> &'static str {
        "table1"
    }

    fn size(&self) -> (u32, u32) {
        (1400, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled(
            "Table 1: garment error rates, ours vs the paper",
            text(TITLE_PX),
        )?;
        let (left, right) = body.split_horizontally(700);
        draw_groups(root, &left, "classification error", &self.classification)?;
        draw_groups(
            root,
            &right,
            "classification + localization error",
            &self.cls_loc,
        )
    }
}

/// The appendix table as horizontal bars: rows mean AP then the 27 landmarks, four bars per
/// row (one per ablation); left panel ours, right panel the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkApPlot {
    /// Row labels, top to bottom.
    pub labels: Vec<String>,
    /// Our AP per row and ablation, percent (mean over seeds); `None` where undefined.
    pub ours_pct: Vec<[Option<f64>; 4]>,
    /// The paper's AP per row and ablation, percent; `None` for a class the paper has not.
    pub paper_pct: Vec<Option<[f64; 4]>>,
    /// The interpolation of our values, for the panel title.
    pub interpolation: &'static str,
}

impl LandmarkApPlot {
    /// The bars of `table`.
    pub fn from_appendix(table: &Appendix) -> Self {
        Self {
            labels: table.rows.iter().map(|r| r.label.clone()).collect(),
            ours_pct: table
                .rows
                .iter()
                .map(|r| r.ours.map(|s| s.map(|s| 100.0 * s.mean)))
                .collect(),
            paper_pct: table.rows.iter().map(|r| r.paper_pct).collect(),
            interpolation: table.interpolation.describe(),
        }
    }
}

fn draw_landmark_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    title: &str,
    labels: Option<&[String]>,
    values: &[[Option<f64>; 4]],
) -> DrawResult<DB> {
    let rows = values.len();
    let ticks = Ticks::covering(0.0, 100.0, 11);
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(LABEL_PX + 2))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(if labels.is_some() { 150 } else { 8 })
        .build_cartesian_2d(ticks.axis(), -0.5..rows as f64 - 0.5)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_label_formatter(&|_| String::new())
        .x_desc("AP (%)")
        .label_style(text(TICK_PX))
        .axis_desc_style(text(LABEL_PX))
        .light_line_style(WHITE)
        .draw()?;
    let band = 0.2;
    for (r, row) in values.iter().enumerate() {
        let centre = (rows - 1 - r) as f64;
        if let Some(labels) = labels {
            let (px, py) = chart.backend_coord(&(0.0, centre));
            root.draw(&Text::new(
                labels[r].to_owned(),
                (px - 8, py),
                anchored(TICK_PX, HPos::Right, VPos::Center),
            ))?;
        }
        if labels.is_some() && row.iter().all(Option::is_none) {
            let (px, py) = chart.backend_coord(&(0.0, centre));
            root.draw(&Text::new(
                "- (no ground truth)".to_owned(),
                (px + 6, py),
                TextStyle {
                    color: RGBColor(120, 120, 120).to_backend_color(),
                    ..anchored(TICK_PX, HPos::Left, VPos::Center)
                },
            ))?;
        }
        for a in Ablation::ALL {
            let k = a.index() as f64;
            let top = centre + 0.4 - band * k;
            if let Some(v) = row[a.index()] {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(0.0, top - band), (v, top)],
                    ablation_color(a).filled(),
                )))?;
            }
        }
    }
    // A rule under the mean AP row.
    let rule = rows as f64 - 1.5;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, rule), (100.0, rule)],
        RGBColor(120, 120, 120),
    )))?;
    for a in Ablation::ALL {
        let color = ablation_color(a);
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(a.paper_name())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE)
        .border_style(BLACK)
        .label_font(text(TICK_PX))
        .draw()
}

impl Plot for LandmarkApPlot {
    fn name(&self) -> &'static str {
        "landmark_ap"
    }

    fn size(&self) -> (u32, u32) {
        (1300, 1200)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled("landmark AP per landmark class", text(TITLE_PX))?;
        let (left, right) = body.split_horizontally(720);
        let paper: Vec<[Option<f64>; 4]> = self
            .paper_pct
            .iter()
            .map(|r| r.map_or([None; 4], |r| r.map(Some)))
            .collect();
        draw_landmark_panel(
            root,
            &left,
            &format!("ours ({})", self.interpolation),
            Some(&self.labels),
            &self.ours_pct,
        )?;
        draw_landmark_panel(root, &right, "paper", None, &paper)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::appendix::{Interpolation, appendix};
    use crate::table1::table1;
    use crate::test_data::{metrics, metrics_with_ap, run_with_epochs};

    #[test]
    fn table1_bars_are_percent_and_sc_has_no_paper_bar() {
        let runs = [
            run_with_epochs("b1", Ablation::Base, 1, &[metrics(1, 0.1, 0.4, 0.0)]),
            run_with_epochs("b2", Ablation::Base, 2, &[metrics(1, 0.1, 0.6, 0.0)]),
        ];
        let plot = Table1Plot::from_table(&table1(&runs));
        let base = plot.cls_loc[Ablation::Base.index()];
        assert!((base.ours.unwrap().mean - 50.0).abs() < 1e-9);
        // Logs without the original protocol: no such bar in either panel.
        assert_eq!(base.original, None);
        assert_eq!(bars_of(&base, false).len(), 2);
        // 0.4, 0.6: std sqrt(0.02) = 0.1414 -> 14.14 percent points.
        assert!((base.ours.unwrap().std.unwrap() - 100.0 * 0.02_f64.sqrt()).abs() < 1e-9);
        assert_eq!(base.paper, Some(56.7));
        assert_eq!(plot.cls_loc[Ablation::Sc.index()].paper, None);
        assert_eq!(plot.cls_loc[Ablation::Sc.index()].ours, None);
    }

    #[test]
    fn the_cls_loc_panel_has_the_bar_scored_as_the_original_code() {
        use crate::test_data::with_original;
        // Base: VOC 0.6, original 0.5 (one run): bars 60.0, 50.0 and the paper's 56.7.
        // Bridge: a log without `original`: its middle bar is "-".
        let runs = [
            run_with_epochs(
                "b1",
                Ablation::Base,
                1,
                &[with_original(metrics(1, 0.0, 0.6, 0.0), 0.5, 0.1, &[])],
            ),
            run_with_epochs("g1", Ablation::Bridge, 1, &[metrics(1, 0.0, 0.3, 0.0)]),
        ];
        let plot = Table1Plot::from_table(&table1(&runs));
        let base = plot.cls_loc[Ablation::Base.index()];
        assert!((base.original.unwrap().mean - 50.0).abs() < 1e-9);
        let bars = bars_of(&base, true);
        let styles: Vec<BarStyle> = bars.iter().map(|b| b.0).collect();
        assert_eq!(
            styles,
            [BarStyle::Solid, BarStyle::Outlined, BarStyle::Pale]
        );
        assert_eq!(bars[2].1.unwrap().mean, 56.7);
        let bridge = bars_of(&plot.cls_loc[Ablation::Bridge.index()], true);
        assert_eq!((bridge[1].1, bridge[1].2), (None, "-"));
        // The classification panel never has it.
        assert!(plot.classification.iter().all(|g| g.original.is_none()));
        // Both panels render.
        assert!(
            crate::plot::render_svg(&plot)
                .unwrap()
                .contains("original code")
        );
    }

    #[test]
    fn axis_top_leaves_room_and_has_bounds() {
        assert_eq!(percent_axis_top([0.0, 0.0].into_iter()), 5.0);
        assert!((percent_axis_top([40.0, 20.0].into_iter()) - 52.0).abs() < 1e-9);
        assert!((percent_axis_top([100.0].into_iter()) - 130.0).abs() < 1e-9);
        assert_eq!(percent_axis_top([200.0].into_iter()), 130.0);
    }

    #[test]
    fn landmark_bars_follow_the_appendix_rows() {
        let runs = [run_with_epochs(
            "a",
            Ablation::Ad,
            1,
            &[metrics_with_ap(1, 0.5, 0.5, &[("crotch", 0.25, 0.3)])],
        )];
        let plot = LandmarkApPlot::from_appendix(&appendix(
            &runs,
            Interpolation::ElevenPoint,
            garm_taxonomy::Taxonomy::ctu_ref(),
        ));
        assert_eq!(plot.labels.len(), 28);
        assert_eq!(plot.labels[3], "Crotch");
        assert_eq!(plot.ours_pct[3], [None, None, None, Some(25.0)]);
        assert_eq!(plot.ours_pct[0][3], Some(50.0));
        assert_eq!(plot.paper_pct[3], Some([46.4, 42.5, 43.7, 34.3]));
    }
}

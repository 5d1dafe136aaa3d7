//! Line plots over time: the training loss per global step (`loss`), and the validation mAP
//! (`val_map`) and classification+localization error (`val_clsloc`) per epoch, scored by
//! Pascal VOC, and the same two scored as the original code (`val_map_original`,
//! `val_clsloc_original`), one line per run, coloured by ablation, with the paper's value as
//! a dashed line.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ablation::Ablation;
use crate::paper::{PAPER_MEAN_AP_PCT, paper_table1};
use crate::plot::style::{LABEL_PX, TICK_PX, TITLE_PX, ablation_color, no_data, text};
use crate::plot::ticks::Ticks;
use crate::plot::{DrawResult, Plot};
use crate::runs::RunSummary;

/// The points of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Series<P> {
    /// The run's ablation (its colour and legend entry).
    pub ablation: Ablation,
    /// The run's name.
    pub run: String,
    /// The points, in x order.
    pub points: Vec<P>,
}

/// Training loss (total) over global steps, one line per run.
#[derive(Debug, Clone, PartialEq)]
pub struct LossPlot {
    /// One series per run with loss messages: (global step, total loss); non-finite losses
    /// are left out.
    pub series: Vec<Series<(f64, f64)>>,
}

impl LossPlot {
    /// The plot of `runs` (in their order).
    pub fn from_runs(runs: &[RunSummary]) -> Self {
        let series = runs
            .iter()
            .filter(|r| !r.train_loss.is_empty())
            .map(|r| Series {
                ablation: r.ablation,
                run: r.name.clone(),
                points: r
                    .train_loss
                    .iter()
                    .filter(|l| l.total.is_finite())
                    .map(|l| (l.step as f64, l.total))
                    .collect(),
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        Self { series }
    }
}

/// One legend entry per ablation: true for the first series of each ablation.
fn first_of_ablation<P>(series: &[Series<P>]) -> Vec<bool> {
    let mut seen = [false; 4];
    series
        .iter()
        .map(|s| !std::mem::replace(&mut seen[s.ablation.index()], true))
        .collect()
}

fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE)
        .border_style(BLACK)
        .label_font(text(LABEL_PX))
        .draw()
}

impl Plot for LossPlot {
    fn name(&self) -> &'static str {
        "loss"
    }

    fn size(&self) -> (u32, u32) {
        (1000, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        if self.series.is_empty() {
            return no_data(root, "no /train/loss messages in the run logs");
        }
        let points = || self.series.iter().flat_map(|s| s.points.iter());
        let max_x = points().map(|p| p.0).fold(1.0, f64::max);
        let max_y = points().map(|p| p.1).fold(0.0, f64::max);
        let min_y = points().map(|p| p.1).fold(0.0, f64::min);
        let max_y = if max_y > min_y {
            max_y * 1.05
        } else {
            min_y + 1.0
        };
        let x_ticks = Ticks::whole_covering(0.0, max_x, 11);
        let y_ticks = Ticks::covering(min_y, max_y, 11);
        let mut chart = ChartBuilder::on(root)
            .caption(
                "training loss (total) per optimisation step",
                text(TITLE_PX),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x_ticks.axis(), y_ticks.axis())?;
        chart
            .configure_mesh()
            .x_desc("global step")
            .y_desc("total loss")
            .label_style(text(TICK_PX))
            .axis_desc_style(text(LABEL_PX))
            .light_line_style(WHITE)
            .draw()?;
        for (s, first) in self.series.iter().zip(first_of_ablation(&self.series)) {
            let color = ablation_color(s.ablation);
            let drawn = chart.draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))?;
            if first {
                drawn.label(s.ablation.paper_name()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                });
            }
        }
        legend(&mut chart)
    }
}

/// Which per-epoch metric an [`EpochPlot`] shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpochMetric {
    /// Landmark mAP, 11-point, Pascal VOC (`val_map`).
    Map11pt,
    /// Classification + localization error, Pascal VOC (`val_clsloc`).
    ClsLocError,
    /// Landmark mAP scored as the original code (`original.map`; `val_map_original`).
    MapOriginal,
    /// Classification + localization error scored as the original code
    /// (`original.cls_loc_error`; `val_clsloc_original`).
    ClsLocErrorOriginal,
}

impl EpochMetric {
    /// Every metric, in the order the index lists their plots.
    pub const ALL: [EpochMetric; 4] = [
        Self::Map11pt,
        Self::ClsLocError,
        Self::MapOriginal,
        Self::ClsLocErrorOriginal,
    ];

    /// The value of `m`, as a fraction; `None` where the log has none (the original
    /// protocol's metrics in logs that predate them).
    pub fn value(self, m: &garm_runlog::ValMetrics) -> Option<f64> {
        match self {
            Self::Map11pt => Some(m.map_11pt),
            Self::ClsLocError => Some(m.cls_loc_error),
            Self::MapOriginal => m.original.as_ref().map(|o| o.map),
            Self::ClsLocErrorOriginal => m.original.as_ref().map(|o| o.cls_loc_error),
        }
    }

    /// Whether this is a scoring of the original code.
    pub fn is_original(self) -> bool {
        matches!(self, Self::MapOriginal | Self::ClsLocErrorOriginal)
    }

    /// The file stem of its plot.
    pub fn file_stem(self) -> &'static str {
        match self {
            Self::Map11pt => "val_map",
            Self::ClsLocError => "val_clsloc",
            Self::MapOriginal => "val_map_original",
            Self::ClsLocErrorOriginal => "val_clsloc_original",
        }
    }

    /// The paper's final value of `a`, percent, where the paper has one (its numbers were
    /// scored as the original code; the same dashed line is drawn under both scorings).
    pub fn paper_pct(self, a: Ablation) -> Option<f64> {
        match self {
            Self::Map11pt | Self::MapOriginal => Some(PAPER_MEAN_AP_PCT[a.index()]),
            Self::ClsLocError | Self::ClsLocErrorOriginal => {
                paper_table1(a).map(|p| p.cls_loc_error_pct)
            }
        }
    }

    /// The plot's title.
    pub fn title(self) -> &'static str {
        match self {
            Self::Map11pt => "validation landmark mAP (11-point, Pascal VOC) per epoch",
            Self::ClsLocError => {
                "validation classification+localization error (Pascal VOC) per epoch"
            }
            Self::MapOriginal => "validation landmark mAP scored as the original code per epoch",
            Self::ClsLocErrorOriginal => {
                "validation classification+localization error scored as the original code per epoch"
            }
        }
    }

    fn y_desc(self) -> &'static str {
        match self {
            Self::Map11pt | Self::MapOriginal => "mAP (%)",
            Self::ClsLocError | Self::ClsLocErrorOriginal => "classif.+local. error (%)",
        }
    }
}

/// A validation metric per epoch in percent, one line per run, the paper's value dashed.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochPlot {
    /// The metric.
    pub metric: EpochMetric,
    /// One series per run with finished epochs that have the metric: (epoch, percent).
    pub series: Vec<Series<(u32, f64)>>,
    /// The paper's value in percent per ablation, where it has one.
    pub paper_pct: Vec<(Ablation, f64)>,
}

impl EpochPlot {
    /// The plot of `metric` for `runs` (in their order).
    pub fn from_runs(runs: &[RunSummary], metric: EpochMetric) -> Self {
        let series = runs
            .iter()
            .filter(|r| !r.val_metrics.is_empty())
            .map(|r| Series {
                ablation: r.ablation,
                run: r.name.clone(),
                points: r
                    .val_metrics
                    .iter()
                    .filter_map(|m| metric.value(m).map(|v| (m.epoch, 100.0 * v)))
                    .filter(|p| p.1.is_finite())
                    .collect(),
            })
            .filter(|s: &Series<(u32, f64)>| !s.points.is_empty())
            .collect();
        let paper_pct = Ablation::ALL
            .into_iter()
            .filter_map(|a| metric.paper_pct(a).map(|v| (a, v)))
            .collect();
        Self {
            metric,
            series,
            paper_pct,
        }
    }
}

impl Plot for EpochPlot {
    fn name(&self) -> &'static str {
        self.metric.file_stem()
    }

    fn size(&self) -> (u32, u32) {
        (1000, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        if self.series.is_empty() {
            return no_data(
                root,
                if self.metric.is_original() {
                    "no run log has the original protocol's metrics (the logs predate them)"
                } else {
                    "no /val/metrics messages in the run logs"
                },
            );
        }
        let max_epoch = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .fold(2, u32::max);
        let x_ticks = Ticks::whole_covering(1.0, f64::from(max_epoch), 20);
        let y_ticks = Ticks::covering(0.0, 100.0, 11);
        let (x0, x1) = (x_ticks.range().start, x_ticks.range().end);
        let mut chart = ChartBuilder::on(root)
            .caption(self.metric.title(), text(TITLE_PX))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x_ticks.axis(), y_ticks.axis())?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc(self.metric.y_desc())
            .label_style(text(TICK_PX))
            .axis_desc_style(text(LABEL_PX))
            .light_line_style(WHITE)
            .draw()?;
        for &(a, v) in &self.paper_pct {
            chart.draw_series(DashedLineSeries::new(
                vec![(x0, v), (x1, v)],
                8,
                6,
                ablation_color(a).stroke_width(1),
            ))?;
        }
        for (s, first) in self.series.iter().zip(first_of_ablation(&self.series)) {
            let color = ablation_color(s.ablation);
            let points: Vec<(f64, f64)> =
                s.points.iter().map(|&(e, v)| (f64::from(e), v)).collect();
            let drawn = chart.draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(2),
            ))?;
            if first {
                drawn.label(s.ablation.paper_name()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                });
            }
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
            .label("paper (dashed)")
            .legend(|(x, y)| {
                plotters::element::DashedPathElement::new(vec![(x, y), (x + 24, y)], 5, 3, BLACK)
            });
        legend(&mut chart)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};
    use garm_runlog::TrainLoss;

    fn loss(step: u64, total: f64) -> TrainLoss {
        TrainLoss {
            epoch: 1,
            step,
            total,
            terms: Default::default(),
            learning_rate: 1.0,
            images_per_sec: 1.0,
        }
    }

    #[test]
    fn loss_series_skip_non_finite_values_and_empty_runs() {
        let mut a = RunSummary::empty("a", Ablation::Sc, 1);
        a.train_loss = vec![loss(0, 2.0), loss(1, f64::NAN), loss(2, 1.0)];
        let b = RunSummary::empty("b", Ablation::Base, 1);
        let plot = LossPlot::from_runs(&[a, b]);
        assert_eq!(plot.series.len(), 1);
        assert_eq!(plot.series[0].points, vec![(0.0, 2.0), (2.0, 1.0)]);
    }

    #[test]
    fn epoch_series_are_percent_and_paper_lines_exist_where_the_paper_has_values() {
        let runs = [run_with_epochs(
            "x",
            Ablation::Bridge,
            1,
            &[metrics(1, 0.0, 0.5, 0.125), metrics(2, 0.0, 0.25, 0.25)],
        )];
        let map = EpochPlot::from_runs(&runs, EpochMetric::Map11pt);
        assert_eq!(map.series[0].points, vec![(1, 12.5), (2, 25.0)]);
        assert_eq!(map.paper_pct.len(), 4);
        let err = EpochPlot::from_runs(&runs, EpochMetric::ClsLocError);
        assert_eq!(err.series[0].points, vec![(1, 50.0), (2, 25.0)]);
        // Table 1 has no sc row: three dashed lines.
        assert_eq!(
            err.paper_pct,
            vec![
                (Ablation::Base, 56.7),
                (Ablation::Bridge, 32.0),
                (Ablation::Ad, 17.8)
            ]
        );
    }

    #[test]
    fn original_curves_take_the_runs_that_log_them() {
        use crate::test_data::with_original;
        // Run x logs the original protocol in epoch 2 only (0.25 cls+loc, 0.375 mAP); run y
        // never: only x's epoch-2 point is drawn, y has no series.
        let runs = [
            run_with_epochs(
                "x",
                Ablation::Base,
                1,
                &[
                    metrics(1, 0.0, 0.5, 0.1),
                    with_original(metrics(2, 0.0, 0.4, 0.2), 0.25, 0.375, &[]),
                ],
            ),
            run_with_epochs("y", Ablation::Sc, 1, &[metrics(1, 0.0, 0.5, 0.1)]),
        ];
        let err = EpochPlot::from_runs(&runs, EpochMetric::ClsLocErrorOriginal);
        assert_eq!(err.series.len(), 1);
        assert_eq!(err.series[0].run, "x");
        assert_eq!(err.series[0].points, vec![(2, 25.0)]);
        // The paper's dashed lines are its Table 1 values, as for the VOC plot.
        assert_eq!(err.paper_pct[0], (Ablation::Base, 56.7));
        let map = EpochPlot::from_runs(&runs, EpochMetric::MapOriginal);
        assert_eq!(map.series[0].points, vec![(2, 37.5)]);
        assert_eq!(map.paper_pct.len(), 4);
        assert_eq!(map.name(), "val_map_original");
        assert_eq!(err.name(), "val_clsloc_original");
        // Older logs only: no series, and the plot says why.
        let old = EpochPlot::from_runs(&runs[1..], EpochMetric::MapOriginal);
        assert!(old.series.is_empty());
        let svg = crate::plot::render_svg(&old).unwrap();
        assert!(svg.contains("predate"), "{svg}");
    }

    #[test]
    fn one_legend_entry_per_ablation() {
        let s = |a| Series::<(f64, f64)> {
            ablation: a,
            run: String::new(),
            points: vec![],
        };
        let flags = first_of_ablation(&[s(Ablation::Base), s(Ablation::Base), s(Ablation::Ad)]);
        assert_eq!(flags, vec![true, false, true]);
    }
}

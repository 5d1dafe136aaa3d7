//! Line plots over time: the training loss per global step (`loss`), and the validation mAP
//! (`val_map`) and classification+localization error (`val_clsloc`) per epoch, one line per
//! run, coloured by ablation, with the paper's value as a dashed line.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ablation::Ablation;
use crate::paper::{PAPER_MEAN_AP_PCT, paper_table1};
use crate::plot::style::{
    LABEL_PX, TICK_PX, TITLE_PX, ablation_color, no_data, text, whole_number_label,
};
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
        let mut chart = ChartBuilder::on(root)
            .caption(
                "training loss (total) per optimisation step",
                text(TITLE_PX),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..max_x, min_y..max_y)?;
        chart
            .configure_mesh()
            .x_desc("global step")
            .x_label_formatter(&whole_number_label)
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
    /// Landmark mAP, 11-point (`val_map`).
    Map11pt,
    /// Classification + localization error (`val_clsloc`).
    ClsLocError,
}

/// A validation metric per epoch in percent, one line per run, the paper's value dashed.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochPlot {
    /// The metric.
    pub metric: EpochMetric,
    /// One series per run with finished epochs: (epoch, percent).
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
                    .map(|m| {
                        let v = match metric {
                            EpochMetric::Map11pt => m.map_11pt,
                            EpochMetric::ClsLocError => m.cls_loc_error,
                        };
                        (m.epoch, 100.0 * v)
                    })
                    .filter(|p| p.1.is_finite())
                    .collect(),
            })
            .collect();
        let paper_pct = Ablation::ALL
            .into_iter()
            .filter_map(|a| match metric {
                EpochMetric::Map11pt => Some((a, PAPER_MEAN_AP_PCT[a.index()])),
                EpochMetric::ClsLocError => paper_table1(a).map(|p| (a, p.cls_loc_error_pct)),
            })
            .collect();
        Self {
            metric,
            series,
            paper_pct,
        }
    }

    fn title(&self) -> &'static str {
        match self.metric {
            EpochMetric::Map11pt => "validation landmark mAP (11-point) per epoch",
            EpochMetric::ClsLocError => "validation classification+localization error per epoch",
        }
    }

    fn y_desc(&self) -> &'static str {
        match self.metric {
            EpochMetric::Map11pt => "mAP (%)",
            EpochMetric::ClsLocError => "classif.+local. error (%)",
        }
    }
}

impl Plot for EpochPlot {
    fn name(&self) -> &'static str {
        match self.metric {
            EpochMetric::Map11pt => "val_map",
            EpochMetric::ClsLocError => "val_clsloc",
        }
    }

    fn size(&self) -> (u32, u32) {
        (1000, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        if self.series.is_empty() {
            return no_data(root, "no /val/metrics messages in the run logs");
        }
        let max_epoch = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .fold(2, u32::max);
        let mut chart = ChartBuilder::on(root)
            .caption(self.title(), text(TITLE_PX))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(1u32..max_epoch, 0.0..100.0)?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc(self.y_desc())
            .x_labels(max_epoch.min(20) as usize)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(text(TICK_PX))
            .axis_desc_style(text(LABEL_PX))
            .light_line_style(WHITE)
            .draw()?;
        for &(a, v) in &self.paper_pct {
            chart.draw_series(DashedLineSeries::new(
                vec![(1, v), (max_epoch, v)],
                8,
                6,
                ablation_color(a).stroke_width(1),
            ))?;
        }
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
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart
            .draw_series(std::iter::empty::<PathElement<(u32, f64)>>())?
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

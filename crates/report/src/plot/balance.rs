//! The class histogram before and after balancing (`class_balance`): images per garment class
//! in the training split, from the `/data/class_counts` messages of the `ad` run.

use std::collections::BTreeMap;

use garm_runlog::CountStage;
use garm_taxonomy::Taxonomy;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::ablation::Ablation;
use crate::plot::style::{
    LABEL_PX, TICK_PX, TITLE_PX, ablation_color, anchored, lighten, no_data, text,
};
use crate::plot::ticks::Ticks;
use crate::plot::{DrawResult, Plot};
use crate::runs::{RunSummary, runs_of};

/// One histogram: a name for the legend and images per class.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Legend text, saying where the counts come from.
    pub label: String,
    /// Images per garment class name.
    pub counts: BTreeMap<String, u32>,
}

/// Two histograms of the training split, drawn as grouped bars per garment class.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassBalancePlot {
    /// Before balancing.
    pub before: Option<Histogram>,
    /// After balancing.
    pub after: Option<Histogram>,
    /// The classes, for the order of the x axis (the runs' taxonomy).
    pub taxonomy: Taxonomy,
}

fn stage_counts(run: &RunSummary, stage: CountStage) -> Option<&BTreeMap<String, u32>> {
    run.class_counts
        .iter()
        .rev()
        .find(|c| c.stage == stage)
        .map(|c| &c.counts)
}

/// The counts of `stage` of the first run of `pool` that has them, labelled.
fn first_with<'a>(
    mut pool: impl Iterator<Item = &'a RunSummary>,
    stage: CountStage,
) -> Option<Histogram> {
    pool.find_map(|r| {
        stage_counts(r, stage).map(|c| Histogram {
            label: format!("{} ({}, run {})", stage.as_str(), r.ablation, r.name),
            counts: c.clone(),
        })
    })
}

impl ClassBalancePlot {
    /// The histograms, chosen in this order:
    ///
    /// * before: the `before_balance` counts of the first `ad` run that has them; else the
    ///   `train` counts of the first non-`ad` run that has them (an unbalanced training set);
    /// * after: the `after_balance` counts of the first `ad` run that has them; else the
    ///   `train` counts of the first `ad` run that has them.
    pub fn from_runs(runs: &[RunSummary]) -> Self {
        let before =
            first_with(runs_of(runs, Ablation::Ad), CountStage::BeforeBalance).or_else(|| {
                first_with(
                    runs.iter().filter(|r| r.ablation != Ablation::Ad),
                    CountStage::Train,
                )
            });
        let after = first_with(runs_of(runs, Ablation::Ad), CountStage::AfterBalance)
            .or_else(|| first_with(runs_of(runs, Ablation::Ad), CountStage::Train));
        Self {
            before,
            after,
            taxonomy: runs
                .first()
                .map_or_else(Taxonomy::ctu, |r| r.taxonomy.clone()),
        }
    }

    /// The classes on the x axis: the runs' taxonomy's garment classes in id order
    /// (CTU's: `garm_taxonomy::GARMENT_NAMES`), then any other names found in the counts,
    /// sorted.
    pub fn classes(&self) -> Vec<String> {
        let known = self.taxonomy.garment_names();
        let mut classes: Vec<String> = known.iter().map(|s| (*s).to_owned()).collect();
        let mut extra: Vec<&String> = [&self.before, &self.after]
            .into_iter()
            .flatten()
            .flat_map(|h| h.counts.keys())
            .filter(|k| !known.contains(&k.as_str()))
            .collect();
        extra.sort();
        extra.dedup();
        classes.extend(extra.into_iter().cloned());
        classes
    }
}

impl Plot for ClassBalancePlot {
    fn name(&self) -> &'static str {
        "class_balance"
    }

    fn size(&self) -> (u32, u32) {
        (1100, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let histograms: Vec<(&Histogram, RGBColor)> = [
            (
                self.before.as_ref(),
                lighten(ablation_color(Ablation::Ad), 0.55),
            ),
            (self.after.as_ref(), ablation_color(Ablation::Ad)),
        ]
        .into_iter()
        .filter_map(|(h, c)| h.map(|h| (h, c)))
        .collect();
        if histograms.is_empty() {
            return no_data(root, "no /data/class_counts messages in the run logs");
        }
        let classes = self.classes();
        let top = histograms
            .iter()
            .flat_map(|(h, _)| h.counts.values())
            .copied()
            .max()
            .unwrap_or(0)
            .max(1) as f64
            * 1.15;
        let n = classes.len() as f64;
        let ticks = Ticks::whole_covering(0.0, top, 11);
        let mut chart = ChartBuilder::on(root)
            .caption(
                "training images per garment class, before and after balancing",
                text(TITLE_PX),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..n - 0.5, ticks.axis())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_label_formatter(&|_| String::new())
            .y_desc("images")
            .label_style(text(TICK_PX))
            .axis_desc_style(text(LABEL_PX))
            .light_line_style(WHITE)
            .draw()?;
        let width = 0.8 / histograms.len() as f64;
        for (i, class) in classes.iter().enumerate() {
            let x = i as f64;
            let (px, py) = chart.backend_coord(&(x, 0.0));
            root.draw(&Text::new(
                class.clone(),
                (px, py + 10),
                anchored(TICK_PX, HPos::Center, VPos::Top),
            ))?;
            for (k, (h, color)) in histograms.iter().enumerate() {
                let left = x - 0.4 + width * k as f64;
                let v = f64::from(h.counts.get(class).copied().unwrap_or(0));
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(left, 0.0), (left + width, v)],
                    color.filled(),
                )))?;
                let (px, py) = chart.backend_coord(&(left + width / 2.0, v));
                root.draw(&Text::new(
                    format!("{v}"),
                    (px, py - 3),
                    anchored(TICK_PX, HPos::Center, VPos::Bottom),
                ))?;
            }
        }
        for (h, color) in &histograms {
            let color = *color;
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
                .label(h.label.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE)
            .border_style(BLACK)
            .label_font(text(TICK_PX))
            .draw()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_runlog::ClassCounts;

    fn counts(stage: CountStage, pairs: &[(&str, u32)]) -> ClassCounts {
        ClassCounts {
            stage,
            counts: pairs.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect(),
        }
    }

    #[test]
    fn prefers_the_ad_runs_balance_stages() {
        let mut base = RunSummary::empty("base", Ablation::Base, 1);
        base.class_counts = vec![counts(CountStage::Train, &[("pants", 9)])];
        let mut ad = RunSummary::empty("ad", Ablation::Ad, 1);
        ad.class_counts = vec![
            counts(CountStage::BeforeBalance, &[("pants", 3), ("towel", 1)]),
            counts(CountStage::AfterBalance, &[("pants", 3), ("towel", 3)]),
            counts(CountStage::Train, &[("pants", 30)]),
        ];
        let plot = ClassBalancePlot::from_runs(&[base.clone(), ad]);
        assert_eq!(plot.before.as_ref().unwrap().counts["towel"], 1);
        assert_eq!(plot.after.as_ref().unwrap().counts["towel"], 3);
        assert_eq!(plot.after.unwrap().label, "after_balance (ad, run ad)");
        // Without an ad run: base's train counts as "before", nothing "after".
        let plot = ClassBalancePlot::from_runs(&[base]);
        assert_eq!(plot.before.as_ref().unwrap().counts["pants"], 9);
        assert_eq!(plot.after, None);
    }

    #[test]
    fn classes_are_taxonomy_order_then_unknown_names() {
        let plot = ClassBalancePlot {
            before: Some(Histogram {
                label: String::new(),
                counts: BTreeMap::from([("zebra".to_owned(), 1), ("pants".to_owned(), 2)]),
            }),
            after: None,
            taxonomy: Taxonomy::ctu(),
        };
        let classes = plot.classes();
        assert_eq!(classes.len(), 10);
        assert_eq!(classes[0], "pants");
        assert_eq!(classes[9], "zebra");
        // Another taxonomy's classes come first, in its order.
        let mut two = Taxonomy::ctu();
        two.garments.truncate(2);
        two.garments.swap(0, 1);
        let plot = ClassBalancePlot {
            taxonomy: two,
            ..plot
        };
        assert_eq!(plot.classes(), ["polo", "pants", "zebra"]);
    }
}

//! The paper's conclusions judged against our runs (`claims.md`, `claims.csv`, the "Claims"
//! section of the index): each claim with the paper's numbers, ours as mean ± sd over seeds,
//! and a verdict by the rule of [`CLAIMS_RULE`], computed by the pure functions below; claims
//! on the classif.+local. error or the mAP are judged under both scorings (Pascal VOC and the
//! original code's, [`Protocol`]), and [`ProtocolGap`] says how much of each gap to the
//! paper's numbers the scoring explains.

use polars::prelude::*;

use garm_runlog::ValMetrics;

use crate::ablation::Ablation;
use crate::error::ReportError;
use crate::paper::{PAPER_MEAN_AP_PCT, paper_table1};
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, fixed1, round_to};
use crate::table::{Align, TextTable, csv_bytes, frame};

mod gaps;
mod measure;
mod render;
mod stats;
mod test;

pub use gaps::*;
pub use measure::*;
pub use stats::*;
pub use test::*;

/// One conclusion of the paper with its tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// `a` to `d`.
    pub id: &'static str,
    /// The claim in short.
    pub statement: &'static str,
    /// What the paper says, paraphrased, with its numbers.
    pub paper: String,
    /// The tests.
    pub tests: Vec<Test>,
    /// [`combine`] of the verdicts of the tests under Pascal VOC scoring (and those alike
    /// under both scorings).
    pub verdict: Verdict,
    /// [`combine`] of the verdicts of the tests scored as the original code (and those
    /// alike under both scorings); equal to `verdict` when no test depends on the scoring.
    pub verdict_original: Verdict,
}

impl Claim {
    /// Whether some test depends on the scoring (cls+loc error, mAP).
    pub fn depends_on_protocol(&self) -> bool {
        self.tests
            .iter()
            .any(|t| t.measure.protocol() != Protocol::Either)
    }

    /// The verdict under `protocol` ([`Protocol::Voc`] or [`Protocol::Original`]).
    pub fn verdict_under(&self, protocol: Protocol) -> Verdict {
        match protocol {
            Protocol::Original => self.verdict_original,
            _ => self.verdict,
        }
    }

    /// The tests that count under `protocol`.
    pub fn tests_under(&self, protocol: Protocol) -> impl Iterator<Item = &Test> {
        self.tests
            .iter()
            .filter(move |t| t.measure.protocol().counts_for(protocol))
    }
}

/// Every claim, in order a to d, and the gaps to the paper's numbers under both scorings.
#[derive(Debug, Clone, PartialEq)]
pub struct Claims {
    /// The claims.
    pub claims: Vec<Claim>,
    /// The paper's classif.+local. errors (GarmNet, GarmNet-B, GarmNet-B (A.D.)) and mean
    /// APs (all four), each beside ours under both scorings, for the ablations that ran.
    pub gaps: Vec<ProtocolGap>,
}

pub(super) fn claim(
    id: &'static str,
    statement: &'static str,
    paper: String,
    tests: Vec<Test>,
) -> Claim {
    let under = |p: Protocol| {
        combine(
            &tests
                .iter()
                .filter(|t| t.measure.protocol().counts_for(p))
                .map(|t| t.verdict)
                .collect::<Vec<_>>(),
        )
    };
    Claim {
        id,
        statement,
        paper,
        verdict: under(Protocol::Voc),
        verdict_original: under(Protocol::Original),
        tests,
    }
}

pub(super) fn paper_cls_loc(a: Ablation) -> f64 {
    paper_table1(a).map_or(f64::NAN, |r| r.cls_loc_error_pct)
}

/// The paper's mean-AP change from GarmNet to GarmNet (S.C.), as a fraction (-0.021).
pub fn paper_sc_map_change() -> f64 {
    (PAPER_MEAN_AP_PCT[Ablation::Sc.index()] - PAPER_MEAN_AP_PCT[Ablation::Base.index()]) / 100.0
}

/// Judges the paper's four conclusions on `runs` (the ordinary runs: callers leave out the
/// unseen-garment ones).
pub fn claims(runs: &[RunSummary]) -> Claims {
    use Ablation::*;
    use Comparison::*;
    use Measure::*;
    let test = |c, m| Test::run(runs, c, m);
    let sc_change = paper_sc_map_change();
    Claims {
        claims: vec![
            claim(
                "a",
                "the bridge lowers the classif.+local. error (GarmNet-B < GarmNet)",
                format!(
                    "Feeding the landmark class map into the garment localizer lowers the \
                     classif.+local. error from {} % (GarmNet) to {} % (GarmNet-B), Table 1.",
                    fixed1(paper_cls_loc(Base)),
                    fixed1(paper_cls_loc(Bridge))
                ),
                vec![
                    test(Lower(Bridge, Base), ClsLocError),
                    test(Lower(Bridge, Base), ClsLocErrorOriginal),
                ],
            ),
            claim(
                "b",
                "the spatial constraint costs about 2 points of mAP while removing duplicate \
                 landmarks",
                format!(
                    "With the spatial constraint the mean AP goes from {} % to {} % \
                     ({} points, appendix), and duplicate landmark detections disappear (the \
                     spatial-constraint figure; no number given).",
                    fixed1(PAPER_MEAN_AP_PCT[Base.index()]),
                    fixed1(PAPER_MEAN_AP_PCT[Sc.index()]),
                    fixed1(100.0 * sc_change)
                ),
                vec![
                    test(About(Sc, Base, sc_change), Map11pt),
                    test(Lower(Sc, Base), DuplicatesPerImage),
                    test(About(Sc, Base, sc_change), MapOriginal),
                ],
            ),
            claim(
                "c",
                "augmented data gives the best classif.+local. error (GarmNet-B (A.D.) below \
                 each other model)",
                format!(
                    "GarmNet-B trained on the class-balanced, augmented data has the lowest \
                     classif.+local. error, {} % (Table 1; the paper has no GarmNet (S.C.) \
                     value).",
                    fixed1(paper_cls_loc(Ad))
                ),
                vec![
                    test(Lower(Ad, Base), ClsLocError),
                    test(Lower(Ad, Sc), ClsLocError),
                    test(Lower(Ad, Bridge), ClsLocError),
                    test(Lower(Ad, Base), ClsLocErrorOriginal),
                    test(Lower(Ad, Sc), ClsLocErrorOriginal),
                    test(Lower(Ad, Bridge), ClsLocErrorOriginal),
                ],
            ),
            claim(
                "d",
                "classification is solved (every model's classification error at most 2 %)",
                "Every model of Table 1 has 0.0 % classification error; the localization, not \
                 the class, is what remains hard."
                    .to_owned(),
                Ablation::ALL
                    .into_iter()
                    .filter(|a| runs_of(runs, *a).any(|r| r.final_metrics().is_some()))
                    .map(|a| test(AtMost(a, SOLVED_MAX_ERROR), ClassificationError))
                    .collect(),
            ),
        ],
        gaps: protocol_gaps(runs),
    }
}

/// How the verdicts are reached, printed with the claims.
pub const CLAIMS_RULE: &str = "How the verdicts are reached. Ours are the last finished \
epoch of each ordinary run (not the unseen-garment runs), as mean ± sample sd over the seeds \
(n runs). For \"A lower than B\" on an error rate: d = mean_A - mean_B and σ_d = sqrt(sd_A²/n_A \
+ sd_B²/n_B + p_A(1 - p_A)/N_A + p_B(1 - p_B)/N_B), p the mean rate and N the validation images \
(the binomial standard error of a rate on a fixed validation set; with one run the seed term \
is 0). mAP and duplicates per image have no binomial term: σ_d = sqrt(sd_A²/n_A + sd_B²/n_B) \
from the seed spreads alone, so they are not testable with fewer than 2 runs on either side. \
holds: d < 0 and |d| > 2σ_d; does not hold: d > 0 and |d| > 2σ_d; within noise otherwise. \
\"About -2.1 points\" (mAP of GarmNet (S.C.) minus GarmNet, the paper's change): holds if \
|d + 2.1 points| <= 2σ_d and |d| > 2σ_d (the paper's change and distinguishable from none), \
does not hold if |d + 2.1 points| > 2σ_d, within noise if both fit. \"At most 2 %\" \
(classification error of each model that ran): σ = sqrt(sd²/n + p(1 - p)/N); holds if mean + \
2σ <= 2 %, does not hold if mean - 2σ > 2 %, within noise otherwise. A claim with several \
tests does not hold if any test does not hold, else is not testable if any test is, else is \
within noise if any test is, and holds when all hold. Mean AP is the 11-point mean AP of the \
paper's era. Claims on the classif.+local. error or the mAP are judged twice, each with its \
own verdict: scored by Pascal VOC (ours) and scored as the original code (the GarmNet authors' \
evaluation, which scored the paper's numbers: [x, y, w, h] garment boxes read as corners by \
its IoU, and an mAP over confidence-ranked anchors comparing offsets, with precision and recall \
swapped, over all 27 landmark classes; its mAP has no binomial term either, and its rate is \
judged like ours). The classification error and the duplicates per image are the same under \
both scorings, so their tests count for both verdicts. A test is not testable where the logs \
predate the original protocol's metrics.";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};

    fn est(mean: f64, sd: Option<f64>, runs: usize, images: u32) -> Estimate {
        Estimate {
            mean,
            sd,
            runs,
            images,
        }
    }

    #[test]
    fn rate_difference_sigma_adds_seed_and_binomial_terms() {
        // A: p 0.3, sd 0.04, 4 runs, N 300 -> seed 0.0016/4 = 0.0004, binomial 0.21/300 = 0.0007.
        // B: p 0.5, sd 0.06, 4 runs, N 300 -> seed 0.0036/4 = 0.0009, binomial 0.25/300 = 0.000833...
        // Sum 0.0004 + 0.0007 + 0.0009 + 0.000833.. = 0.002833..; σ_d = 0.053229...
        let a = est(0.3, Some(0.04), 4, 300);
        let b = est(0.5, Some(0.06), 4, 300);
        let s = sigma_rate_difference(&a, &b);
        assert!((s * s - (0.0004 + 0.0007 + 0.0009 + 0.25 / 300.0)).abs() < 1e-15);
        // d = -0.2, 2σ = 0.106 -> holds; reversed d = +0.2 -> does not hold.
        assert_eq!(lower_verdict(a.mean - b.mean, s), Verdict::Holds);
        assert_eq!(lower_verdict(b.mean - a.mean, s), Verdict::DoesNotHold);
        // With one run each only the binomial terms count:
        // 0.21/300 + 0.25/300 = 0.46/300 = 0.0015333..., σ = 0.039158...
        let (a1, b1) = (est(0.3, None, 1, 300), est(0.5, None, 1, 300));
        let s1 = sigma_rate_difference(&a1, &b1);
        assert!((s1 * s1 - 0.46 / 300.0).abs() < 1e-15);
        // d = -0.02, 2σ = 0.078 -> within noise.
        assert_eq!(lower_verdict(-0.02, s1), Verdict::WithinNoise);
    }

    #[test]
    fn seed_only_sigma_needs_two_runs_on_both_sides() {
        // sd 0.02 over 2 runs and 0.01 over 4 runs: 0.0004/2 + 0.0001/4 = 0.000225, σ 0.015.
        let a = est(0.35, Some(0.02), 2, 300);
        let b = est(0.37, Some(0.01), 4, 300);
        assert!((sigma_seed_difference(&a, &b).unwrap() - 0.015).abs() < 1e-12);
        assert_eq!(sigma_seed_difference(&a, &est(0.37, None, 1, 300)), None);
    }

    #[test]
    fn lower_verdict_boundaries() {
        // |d| must exceed 2σ strictly: d = -0.1 with σ = 0.05 is exactly 2σ -> within noise.
        assert_eq!(lower_verdict(-0.1, 0.05), Verdict::WithinNoise);
        assert_eq!(lower_verdict(-0.1001, 0.05), Verdict::Holds);
        assert_eq!(lower_verdict(0.1001, 0.05), Verdict::DoesNotHold);
        assert_eq!(lower_verdict(0.0, 0.0), Verdict::WithinNoise);
    }

    #[test]
    fn about_verdict_needs_the_paper_change_and_a_real_change() {
        // target -0.021. σ = 0.005 (2σ = 0.01):
        // d = -0.025: |d - target| = 0.004 <= 0.01 and |d| = 0.025 > 0.01 -> holds.
        assert_eq!(about_verdict(-0.025, -0.021, 0.005), Verdict::Holds);
        // d = 0.0: |0.021| > 0.01 -> does not hold (no change where the paper has one).
        assert_eq!(about_verdict(0.0, -0.021, 0.005), Verdict::DoesNotHold);
        // d = -0.06: |-0.039| > 0.01 -> does not hold (a far larger drop).
        assert_eq!(about_verdict(-0.06, -0.021, 0.005), Verdict::DoesNotHold);
        // σ = 0.02 (2σ = 0.04), d = -0.01: within 0.04 of -0.021 and of 0 -> within noise.
        assert_eq!(about_verdict(-0.01, -0.021, 0.02), Verdict::WithinNoise);
    }

    #[test]
    fn at_most_verdict_uses_mean_plus_and_minus_two_sigma() {
        // p 0.01, one run, N 300: σ = sqrt(0.01 * 0.99 / 300) = sqrt(0.000033) = 0.0057446;
        // mean + 2σ = 0.02149 > 0.02 and mean - 2σ < 0.02 -> within noise.
        let e = est(0.01, None, 1, 300);
        let s = sigma_rate(&e);
        assert!((s * s - 0.0099 / 300.0).abs() < 1e-15);
        assert_eq!(at_most_verdict(e.mean, s, 0.02), Verdict::WithinNoise);
        // p 0: σ 0 -> 0 <= 0.02 -> holds.
        assert_eq!(
            at_most_verdict(0.0, sigma_rate(&est(0.0, None, 1, 300)), 0.02),
            Verdict::Holds
        );
        // p 0.1, N 300: σ = sqrt(0.09/300) = 0.01732; 0.1 - 0.0346 = 0.065 > 0.02 -> does not hold.
        let e = est(0.1, None, 1, 300);
        assert_eq!(
            at_most_verdict(e.mean, sigma_rate(&e), 0.02),
            Verdict::DoesNotHold
        );
    }

    #[test]
    fn combining_takes_the_worst_verdict() {
        use Verdict::*;
        assert_eq!(combine(&[Holds, Holds]), Holds);
        assert_eq!(combine(&[Holds, WithinNoise]), WithinNoise);
        assert_eq!(combine(&[WithinNoise, NotTestable]), NotTestable);
        assert_eq!(combine(&[NotTestable, DoesNotHold, Holds]), DoesNotHold);
        assert_eq!(combine(&[]), NotTestable);
    }

    fn run(
        name: &str,
        a: Ablation,
        seed: u64,
        cls: f64,
        cls_loc: f64,
        map: f64,
        dup: f64,
    ) -> RunSummary {
        let mut m = metrics(5, cls, cls_loc, map);
        m.images = 300;
        m.duplicates_per_image = Some(dup);
        run_with_epochs(name, a, seed, &[m])
    }

    #[test]
    fn claims_of_hand_made_runs() {
        // Two seeds per ablation; (classification error, cls_loc, map, duplicates):
        // base   (0, 0.50, 0.400, 1.0), (0, 0.54, 0.404, 1.2)
        // sc     (0, 0.52, 0.380, 0.1), (0, 0.52, 0.382, 0.1)
        // bridge (0, 0.30, 0.350, 1.0), (0, 0.32, 0.350, 1.0)
        // ad     (0.01, 0.20, 0.36, 1.0), (0.01, 0.20, 0.36, 1.0)
        let mut runs = Vec::new();
        for (a, rows) in [
            (
                Ablation::Base,
                [(0.0, 0.50, 0.400, 1.0), (0.0, 0.54, 0.404, 1.2)],
            ),
            (
                Ablation::Sc,
                [(0.0, 0.52, 0.380, 0.1), (0.0, 0.52, 0.382, 0.1)],
            ),
            (
                Ablation::Bridge,
                [(0.0, 0.30, 0.350, 1.0), (0.0, 0.32, 0.350, 1.0)],
            ),
            (
                Ablation::Ad,
                [(0.01, 0.20, 0.36, 1.0), (0.01, 0.20, 0.36, 1.0)],
            ),
        ] {
            for (seed, (cls, cl, map, dup)) in rows.into_iter().enumerate() {
                runs.push(run(
                    &format!("{a}-{seed}"),
                    a,
                    seed as u64,
                    cls,
                    cl,
                    map,
                    dup,
                ));
            }
        }
        let c = claims(&runs);
        let ids: Vec<&str> = c.claims.iter().map(|c| c.id).collect();
        assert_eq!(ids, ["a", "b", "c", "d"]);
        // (a) bridge 0.31 (sd 0.01414) vs base 0.52 (sd 0.02828): d = -0.21.
        //   σ² = 0.0002/2 + 0.0008/2 + 0.31*0.69/300 + 0.52*0.48/300
        //      = 0.0001 + 0.0004 + 0.000713 + 0.000832 = 0.002045, σ = 0.04522, 2σ = 0.0904
        //   -> holds.
        let a = &c.claims[0].tests[0];
        assert!((a.difference.unwrap() + 0.21).abs() < 1e-12);
        let var: f64 = 0.0001 + 0.0004 + 0.31 * 0.69 / 300.0 + 0.52 * 0.48 / 300.0;
        assert!((a.sigma.unwrap() - var.sqrt()).abs() < 1e-12);
        assert_eq!(c.claims[0].verdict, Verdict::Holds);
        // (b) mAP: sc 0.381 (sd 0.001414) - base 0.402 (sd 0.002828) = -0.021;
        //   σ² = 0.000002/2 + 0.000008/2 = 0.000005, σ = 0.002236, 2σ = 0.00447:
        //   |d - (-0.021)| = 0 <= 2σ and |d| = 0.021 > 2σ -> holds.
        let b_map = &c.claims[1].tests[0];
        assert!((b_map.difference.unwrap() + 0.021).abs() < 1e-12);
        assert_eq!(b_map.verdict, Verdict::Holds);
        //   duplicates: sc 0.1 (sd 0) - base 1.1 (sd 0.1414) = -1.0; σ² = 0 + 0.02/2 = 0.01,
        //   2σ = 0.2 -> holds.
        let b_dup = &c.claims[1].tests[1];
        assert!((b_dup.difference.unwrap() + 1.0).abs() < 1e-12);
        assert!((b_dup.sigma.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(c.claims[1].verdict, Verdict::Holds);
        // (c) ad 0.20 (sd 0) below base 0.52, sc 0.52, bridge 0.31: against bridge
        //   d = -0.11, σ² = 0 + 0.0001 + 0.2*0.8/300 + 0.31*0.69/300 = 0.0001 + 0.000533 + 0.000713
        //   = 0.001346, 2σ = 0.0734 -> holds; so all three hold.
        assert_eq!(c.claims[2].tests.len(), 6);
        assert!(
            c.claims[2]
                .tests_under(Protocol::Voc)
                .all(|t| t.verdict == Verdict::Holds)
        );
        // These logs predate the original protocol: its tests are not testable, and so are
        // the claims that depend on the scoring; (d) does not depend on it.
        assert!(c.claims[2].tests[3..].iter().all(
            |t| t.verdict == Verdict::NotTestable && t.measure.protocol() == Protocol::Original
        ));
        let originals: Vec<Verdict> = c.claims.iter().map(|c| c.verdict_original).collect();
        assert_eq!(
            originals,
            [NotTestable, NotTestable, NotTestable, WithinNoise]
        );
        assert!(
            c.claims[0].tests[1]
                .describe()
                .contains("not in its logs (they predate the measure)")
        );
        assert!(c.gap_sentences().is_empty());
        assert!(
            c.gaps_lead()
                .starts_with("No run log has the original protocol's metrics")
        );
        assert!(
            c.markdown()
                .contains("## Gaps to the paper and the scoring")
        );
        // (d) ad 0.01 with sd 0 over 2 runs: σ = sqrt(0.0099/300) = 0.005745, mean + 2σ =
        //   0.0215 > 0.02 -> within noise; the others are 0 -> hold. Combined: within noise.
        use Verdict::*;
        let d: Vec<Verdict> = c.claims[3].tests.iter().map(|t| t.verdict).collect();
        assert_eq!(d, [Holds, Holds, Holds, WithinNoise]);
        assert_eq!(c.claims[3].verdict, WithinNoise);

        let text = c.text_table();
        // Two rows (Pascal VOC, original) for (a), (b), (c); one for (d).
        assert_eq!(text.rows.len(), 7);
        assert_eq!(text.rows[0][1], "Pascal VOC");
        assert_eq!(text.rows[0][4], "**holds**");
        assert!(
            text.rows[0][3].starts_with(
                "GarmNet-B 31.0 ± 1.4 % (2 runs) vs GarmNet 52.0 ± 2.8 % (2 runs): \
                 difference -21.0 points, 2σ 9.0"
            ),
            "{}",
            text.rows[0][3]
        );
        assert_eq!(
            text.rows[1][..3],
            ["(a)", "as the original code", "as above"]
        );
        assert_eq!(text.rows[1][4], "**not testable**");
        assert_eq!(text.rows[6][1], "either (both score it alike)");
        let csv = String::from_utf8(c.csv().unwrap()).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        // Header + 2 + 3 + 6 + 4 tests.
        assert_eq!(lines.len(), 16);
        assert_eq!(
            lines[0],
            "claim,test,measure,protocol,unit,a,a_mean,a_sd,a_runs,b,b_mean,b_sd,b_runs,\
             difference,reference,sigma,test_verdict,claim_verdict_voc,claim_verdict_original"
        );
        // Duplicates in per-image units; reference 0; sigma 0.1; alike under both scorings.
        assert!(
            lines[4].starts_with("b,GarmNet (S.C.) < GarmNet,duplicates_per_image,either,per image,sc,0.100,0.000,2,base,1.100,0.141,2,-1.000,0.000,0.100,holds,holds,not testable"),
            "{}",
            lines[4]
        );
        // The original test of (a): no values, not testable.
        assert_eq!(
            lines[2],
            "a,GarmNet-B < GarmNet,cls_loc_error_original,original,%,bridge,,,,base,,,,,0.000,,\
             not testable,holds,not testable"
        );
    }

    #[test]
    fn one_seed_makes_map_and_duplicates_not_testable_but_rates_testable() {
        let runs = vec![
            run("base", Ablation::Base, 0, 0.0, 0.60, 0.40, 1.0),
            run("sc", Ablation::Sc, 0, 0.0, 0.60, 0.38, 0.0),
            run("bridge", Ablation::Bridge, 0, 0.0, 0.30, 0.35, 1.0),
        ];
        let c = claims(&runs);
        // (a) with binomial terms only: d = -0.3, σ² = 0.21/300 + 0.24/300 = 0.0015,
        //   2σ = 0.0775 -> holds.
        assert_eq!(c.claims[0].verdict, Verdict::Holds);
        assert_eq!(c.claims[1].tests[0].verdict, Verdict::NotTestable);
        assert_eq!(c.claims[1].tests[1].verdict, Verdict::NotTestable);
        assert!(
            c.claims[1].tests[0]
                .describe()
                .ends_with("no noise estimate")
        );
        // (c) no ad run -> not testable; (d) three ablations ran, all at 0 -> holds.
        assert_eq!(c.claims[2].verdict, Verdict::NotTestable);
        assert!(
            c.claims[2].tests[0]
                .describe()
                .starts_with("GarmNet-B (A.D.): no runs vs")
        );
        assert_eq!(c.claims[3].tests.len(), 3);
        // (d) a threshold test prints mean and 2σ: base p 0, σ 0.
        assert_eq!(
            c.claims[3].tests[0].describe(),
            "GarmNet 0.0 % (1 run), 2σ 0.0"
        );
        assert_eq!(c.claims[3].verdict, Verdict::Holds);
    }

    #[test]
    fn logs_without_duplicates_say_so() {
        // Two seeds each, but no duplicates_per_image in the logs (older logs).
        let runs: Vec<RunSummary> = [
            (Ablation::Base, 0),
            (Ablation::Base, 1),
            (Ablation::Sc, 0),
            (Ablation::Sc, 1),
        ]
        .into_iter()
        .map(|(a, seed)| {
            run_with_epochs(
                &format!("{a}-{seed}"),
                a,
                seed,
                &[metrics(1, 0.0, 0.5, 0.3)],
            )
        })
        .collect();
        let t = &claims(&runs).claims[1].tests[1];
        assert_eq!(t.verdict, Verdict::NotTestable);
        assert_eq!(
            t.describe(),
            "GarmNet (S.C.): not in its logs (they predate the measure) vs GarmNet: not in its \
             logs (they predate the measure)"
        );
    }

    /// Two seeds of every ablation with (cls_loc, original cls_loc, map, original map,
    /// duplicates) per seed; `ad` logs no original protocol.
    fn runs_with_original() -> Vec<RunSummary> {
        use crate::test_data::with_original;
        type Seed = (f64, f64, f64, f64, f64);
        let table: [(Ablation, [Seed; 2]); 4] = [
            (
                Ablation::Base,
                [
                    (0.70, 0.58, 0.400, 0.380, 1.0),
                    (0.74, 0.62, 0.404, 0.376, 1.0),
                ],
            ),
            (
                Ablation::Sc,
                [
                    (0.52, 0.65, 0.380, 0.357, 0.1),
                    (0.52, 0.65, 0.382, 0.357, 0.1),
                ],
            ),
            (
                Ablation::Bridge,
                [(0.30, 0.58, 0.35, 0.36, 1.0), (0.32, 0.60, 0.35, 0.36, 1.0)],
            ),
            (
                Ablation::Ad,
                [
                    (0.20, f64::NAN, 0.36, f64::NAN, 1.0),
                    (0.20, f64::NAN, 0.36, f64::NAN, 1.0),
                ],
            ),
        ];
        let mut runs = Vec::new();
        for (a, seeds) in table {
            for (seed, (cl, ocl, map, omap, dup)) in seeds.into_iter().enumerate() {
                let mut m = metrics(5, 0.0, cl, map);
                m.images = 300;
                m.duplicates_per_image = Some(dup);
                if !ocl.is_nan() {
                    m = with_original(m, ocl, omap, &[]);
                }
                runs.push(run_with_epochs(
                    &format!("{a}-{seed}"),
                    a,
                    seed as u64,
                    &[m],
                ));
            }
        }
        runs
    }

    #[test]
    fn claims_are_judged_under_both_scorings() {
        use Verdict::*;
        let c = claims(&runs_with_original());
        // (a) original: bridge 0.59 (sd 0.01414) vs base 0.60 (sd 0.02828): d = -0.01;
        //   σ² = 0.0002/2 + 0.0008/2 + 0.59*0.41/300 + 0.60*0.40/300
        //      = 0.0001 + 0.0004 + 0.00080633 + 0.0008 = 0.00210633, σ = 0.045895,
        //   2σ = 0.0918 > 0.01 -> within noise (σ 4.589 points). VOC: bridge 0.31 vs base 0.72, d = -0.41,
        //   σ² = 0.0001 + 0.0004 + 0.31*0.69/300 + 0.72*0.28/300 = 0.001885, 2σ = 0.087
        //   -> holds.
        let a = &c.claims[0];
        let orig = &a.tests[1];
        assert_eq!(orig.measure, Measure::ClsLocErrorOriginal);
        assert!((orig.difference.unwrap() + 0.01).abs() < 1e-12);
        let var: f64 = 0.0001 + 0.0004 + 0.59 * 0.41 / 300.0 + 0.60 * 0.40 / 300.0;
        assert!((orig.sigma.unwrap() - var.sqrt()).abs() < 1e-12);
        assert_eq!((a.verdict, a.verdict_original), (Holds, WithinNoise));
        // (b) original mAP: sc 0.357 (sd 0) - base 0.378 (sd 0.002828) = -0.021;
        //   σ² = 0 + 0.000008/2 = 0.000004, 2σ = 0.004: |d + 0.021| = 0 and |d| > 0.004
        //   -> holds; duplicates sc 0.1 vs base 1.0, both sd 0: σ 0, d -0.9 -> holds.
        let b = &c.claims[1];
        assert!((b.tests[2].difference.unwrap() + 0.021).abs() < 1e-12);
        assert!((b.tests[2].sigma.unwrap() - 0.002).abs() < 1e-12);
        assert_eq!((b.verdict, b.verdict_original), (Holds, Holds));
        // (c) original: ad logs none -> not testable; VOC holds.
        assert_eq!(
            (c.claims[2].verdict, c.claims[2].verdict_original),
            (Holds, NotTestable)
        );
        // (d) is the same under both.
        assert!(!c.claims[3].depends_on_protocol());
        assert_eq!(
            (c.claims[3].verdict, c.claims[3].verdict_original),
            (Holds, Holds)
        );
        let text = c.text_table();
        assert_eq!(
            text.rows[1],
            [
                "(a)",
                "as the original code",
                "as above",
                "GarmNet-B 59.0 ± 1.4 % (2 runs) vs GarmNet 60.0 ± 2.8 % (2 runs): difference \
                 -1.0 points, 2σ 9.2",
                "**within noise**"
            ]
        );
        // (b) under the original scoring: duplicates (alike) then the original mAP test.
        assert!(
            text.rows[3][3].starts_with("GarmNet (S.C.) 0.10 ± 0.00 per image"),
            "{}",
            text.rows[3][3]
        );
        assert!(
            text.rows[3][3]
                .contains("GarmNet (S.C.) 35.7 ± 0.0 % (2 runs) vs GarmNet 37.8 ± 0.3 %"),
            "{}",
            text.rows[3][3]
        );
        let csv = String::from_utf8(c.csv().unwrap()).unwrap();
        let row_a = csv.lines().nth(2).unwrap();
        assert!(
            row_a.starts_with(
                "a,GarmNet-B < GarmNet,cls_loc_error_original,original,%,bridge,59.000,1.414,2,\
                 base,60.000,2.828,2,-1.000,0.000,4.589,within noise,holds,within noise"
            ),
            "{row_a}"
        );
    }

    #[test]
    fn the_gaps_to_the_paper_say_what_the_scoring_explains() {
        let c = claims(&runs_with_original());
        assert!(c.has_original());
        assert!(
            c.gaps_lead()
                .starts_with("Which gaps to the paper the scoring explains.")
        );
        let s = c.gap_sentences();
        // Table 1 rows (GarmNet, GarmNet-B, GarmNet-B (A.D.)), then the mean AP of all four.
        assert_eq!(s.len(), 7);
        // GarmNet: VOC 72.0, original 60.0, paper 56.7: gaps 15.3 and 3.3 points; the
        // scoring explains 15.3 - 3.3 = 12.0.
        assert_eq!(
            s[0],
            "Scored as the original code, GarmNet's classif.+local. error is 60.0 % against \
             the paper's 56.7 %; scored by Pascal VOC it is 72.0 %. Of the 15.3 points between \
             ours scored by Pascal VOC and the paper's, the scoring explains 12.0; the \
             remaining 3.3 points (ours above the paper's) are the model's or the data's."
        );
        // GarmNet-B: VOC 31.0 (1.0 below 32.0), original 59.0 (27.0 above): the scoring
        // moves ours across the paper's number.
        assert_eq!(
            s[1],
            "Scored as the original code, GarmNet-B's classif.+local. error is 59.0 % against \
             the paper's 32.0 %; scored by Pascal VOC it is 31.0 %. The scoring moves ours \
             from 1.0 points below the paper's to 27.0 points above; those 27.0 points are the \
             model's or the data's."
        );
        // GarmNet-B (A.D.) logs no original protocol.
        assert_eq!(
            s[2],
            "Scored by Pascal VOC, GarmNet-B (A.D.)'s classif.+local. error is 20.0 % against \
             the paper's 17.8 %; its logs predate the original protocol's metrics, so how much \
             of that gap is the scoring is not known."
        );
        // GarmNet mAP: VOC 40.2, original 37.8 = the paper's 37.8.
        assert_eq!(
            s[3],
            "Scored as the original code, GarmNet's landmark mAP is 37.8 % against the \
             paper's 37.8 %; scored by Pascal VOC (11-point) it is 40.2 %. The scoring \
             explains the whole gap of 2.4 points between ours scored by Pascal VOC and the \
             paper's."
        );
        // GarmNet-B mAP: VOC 35.0 (0.5 above 34.5), original 36.0 (1.5 above): no closer.
        assert_eq!(
            s[5],
            "Scored as the original code, GarmNet-B's landmark mAP is 36.0 % against the \
             paper's 34.5 %; scored by Pascal VOC (11-point) it is 35.0 %. The scoring does not \
             explain the gap: scored as the original code ours is 1.5 points above the \
             paper's, no closer than the 0.5 points of Pascal VOC, so the gap is the model's or \
             the data's."
        );
        assert!(s[6].starts_with(
            "Scored by Pascal VOC (11-point), GarmNet-B (A.D.)'s landmark mAP is 36.0 %"
        ));
        let md = c.markdown();
        assert!(md.contains(&format!("- {}\n", s[0])), "{md}");
        // Only runs that ran get a sentence.
        let base_only: Vec<RunSummary> = runs_with_original()
            .into_iter()
            .filter(|r| r.ablation == Ablation::Base)
            .collect();
        assert_eq!(claims(&base_only).gap_sentences().len(), 2);
    }

    #[test]
    fn paper_change_of_the_spatial_constraint_is_minus_2_1_points() {
        // 35.7 - 37.8 = -2.1 points.
        assert!((paper_sc_map_change() + 0.021).abs() < 1e-12);
    }
}

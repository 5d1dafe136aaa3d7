//! The claims as Markdown, CSV and the index's section.

use super::*;

impl Claims {
    /// The claim table: claim, scoring, the paper, ours, verdict; one row per scoring for
    /// claims that depend on it (Pascal VOC first, then as the original code), one row for
    /// the others.
    pub fn text_table(&self) -> TextTable {
        let mut rows = Vec::new();
        for c in &self.claims {
            let protocols: &[Protocol] = if c.depends_on_protocol() {
                &[Protocol::Voc, Protocol::Original]
            } else {
                &[Protocol::Either]
            };
            for (k, &p) in protocols.iter().enumerate() {
                let tests: Vec<&Test> = c.tests_under(p).collect();
                let ours = if tests.is_empty() {
                    "no runs".to_owned()
                } else if tests.len() == 1 {
                    tests[0].describe()
                } else {
                    tests
                        .iter()
                        .map(|t| format!("{}: {}", t.describe(), t.verdict.as_str()))
                        .collect::<Vec<_>>()
                        .join("; ")
                };
                let (claim, paper) = if k == 0 {
                    (format!("({}) {}", c.id, c.statement), c.paper.clone())
                } else {
                    (format!("({})", c.id), "as above".to_owned())
                };
                rows.push(vec![
                    claim,
                    p.label().to_owned(),
                    paper,
                    ours,
                    format!("**{}**", c.verdict_under(p).as_str()),
                ]);
            }
        }
        TextTable {
            header: [
                "claim",
                "scoring",
                "the paper (paraphrased, its numbers)",
                "ours (mean ± sd over seeds) and the test",
                "verdict",
            ]
            .map(String::from)
            .to_vec(),
            align: vec![Align::Left; 5],
            rows,
        }
    }

    /// Whether some run logs the original protocol's metrics (some gap has them).
    pub fn has_original(&self) -> bool {
        self.gaps.iter().any(|g| g.original.is_some())
    }

    /// The paragraph that leads the gaps to the paper (or says they cannot be split).
    pub fn gaps_lead(&self) -> String {
        if self.gaps.is_empty() {
            "No run has a finished epoch, so there is no gap to the paper to explain.".to_owned()
        } else if self.has_original() {
            "Which gaps to the paper the scoring explains. The paper's numbers were scored by \
             its authors' code, so ours scored as the original code are the ones to compare \
             with them; the part of the gap that remains is the model's or the data's \
             (whatever differs between our runs and the paper's training). Means over seeds \
             of the last finished epoch:"
                .to_owned()
        } else {
            "No run log has the original protocol's metrics (the logs predate them), so this \
             report cannot say which part of the gaps to the paper is the scoring (the paper's \
             numbers were scored by its authors' code) and which the model's or the data's."
                .to_owned()
        }
    }

    /// One sentence per gap to the paper ([`ProtocolGap::sentence`]); empty when no run logs
    /// the original protocol's metrics.
    pub fn gap_sentences(&self) -> Vec<String> {
        if !self.has_original() {
            return Vec::new();
        }
        self.gaps.iter().filter_map(ProtocolGap::sentence).collect()
    }

    /// `claims.md`: a title, the table, the rule and the gaps to the paper.
    pub fn markdown(&self) -> String {
        let mut gaps = format!(
            "## Gaps to the paper and the scoring\n\n{}\n",
            self.gaps_lead()
        );
        let sentences = self.gap_sentences();
        if !sentences.is_empty() {
            gaps.push('\n');
            for s in sentences {
                gaps.push_str(&format!("- {s}\n"));
            }
        }
        format!(
            "# Claims of the paper, tested against our runs\n\n{}\n{}\n\n{gaps}",
            self.text_table().to_markdown(),
            CLAIMS_RULE
        )
    }

    /// One row per test: `claim`, `test`, `measure`, `protocol` (`voc`, `original`, or
    /// `either` for measures alike under both), `unit`, then `a`, `a_mean`, `a_sd`, `a_runs`,
    /// `b`, `b_mean`, `b_sd`, `b_runs` (ablation ids; `b_*` empty for a threshold),
    /// `difference` (`a - b`, or `a - threshold`), `reference` (what the difference is
    /// compared with: 0, or the paper's change), `sigma`, `test_verdict`, then the claim's
    /// verdicts `claim_verdict_voc` and `claim_verdict_original`; values in `unit` (percent
    /// or per image), rounded to 3 decimals.
    pub fn data_frame(&self) -> Result<DataFrame, ReportError> {
        let rows: Vec<(&Claim, &Test)> = self
            .claims
            .iter()
            .flat_map(|c| c.tests.iter().map(move |t| (c, t)))
            .collect();
        let scaled = |t: &Test, v: Option<f64>| v.map(|v| round_to(v * t.measure.scale(), 3));
        let str_col = |name: &str, f: &dyn Fn(&Claim, &Test) -> Option<String>| {
            Column::new(
                name.into(),
                rows.iter().map(|(c, t)| f(c, t)).collect::<Vec<_>>(),
            )
        };
        let num_col = |name: &str, f: &dyn Fn(&Test) -> Option<f64>| {
            Column::new(
                name.into(),
                rows.iter()
                    .map(|(_, t)| scaled(t, f(t)))
                    .collect::<Vec<_>>(),
            )
        };
        let runs_col = |name: &str, f: &dyn Fn(&Test) -> Option<Estimate>| {
            Column::new(
                name.into(),
                rows.iter()
                    .map(|(_, t)| f(t).map(|e| e.runs as u32))
                    .collect::<Vec<_>>(),
            )
        };
        frame(
            vec![
                str_col("claim", &|c, _| Some(c.id.to_owned())),
                str_col("test", &|_, t| Some(t.label())),
                str_col("measure", &|_, t| Some(t.measure.id().to_owned())),
                str_col("protocol", &|_, t| {
                    Some(t.measure.protocol().id().to_owned())
                }),
                str_col("unit", &|_, t| Some(t.measure.unit().to_owned())),
                str_col("a", &|_, t| Some(t.ablations().0.id().to_owned())),
                num_col("a_mean", &|t| t.a.map(|e| e.mean)),
                num_col("a_sd", &|t| t.a.and_then(|e| e.sd)),
                runs_col("a_runs", &|t| t.a),
                str_col("b", &|_, t| t.ablations().1.map(|b| b.id().to_owned())),
                num_col("b_mean", &|t| t.b.map(|e| e.mean)),
                num_col("b_sd", &|t| t.b.and_then(|e| e.sd)),
                runs_col("b_runs", &|t| t.b),
                num_col("difference", &|t| t.difference),
                num_col("reference", &|t| match t.comparison {
                    Comparison::About(_, _, target) => Some(target),
                    _ => Some(0.0),
                }),
                num_col("sigma", &|t| t.sigma),
                str_col("test_verdict", &|_, t| Some(t.verdict.as_str().to_owned())),
                str_col("claim_verdict_voc", &|c, _| {
                    Some(c.verdict.as_str().to_owned())
                }),
                str_col("claim_verdict_original", &|c, _| {
                    Some(c.verdict_original.as_str().to_owned())
                }),
            ],
            "claims.csv",
        )
    }

    /// `claims.csv`.
    pub fn csv(&self) -> Result<Vec<u8>, ReportError> {
        csv_bytes(self.data_frame()?, "claims.csv")
    }
}

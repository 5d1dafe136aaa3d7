//! Human-readable tables of [`Metrics`]: a summary and the per-landmark AP table in the
//! row order of the paper's appendix (`garm_taxonomy::PAPER_LANDMARK_ROWS`).

use std::fmt::Write;

use crate::Metrics;

fn percent(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.1}", 100.0 * v))
}

/// The summary: image count, the two garment error rates, both mAPs and each PCK, in
/// percent, then the duplicate landmarks (count and per image, two decimals).
pub fn summary_table(m: &Metrics) -> String {
    let mut rows = vec![
        ("images".to_string(), m.images.to_string()),
        (
            "classification error (%)".into(),
            percent(Some(m.classification_error)),
        ),
        (
            "classification+localization error (%)".into(),
            percent(Some(m.cls_loc_error)),
        ),
        ("landmark mAP, 11-point (%)".into(), percent(m.map_11pt)),
        ("landmark mAP, all-point (%)".into(), percent(m.map_all)),
    ];
    let mut pck: Vec<(f64, &String, Option<f64>)> = m
        .pck
        .iter()
        .map(|(k, v)| (k.parse().unwrap_or(f64::NAN), k, *v))
        .collect();
    pck.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows.extend(
        pck.into_iter()
            .map(|(_, k, v)| (format!("PCK@{k} (%)"), percent(v))),
    );
    rows.push(("duplicate landmarks".into(), m.duplicates.to_string()));
    rows.push((
        "duplicate landmarks per image".into(),
        format!("{:.2}", m.duplicates_per_image),
    ));
    let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    let mut out = String::new();
    for (k, v) in rows {
        writeln!(out, "{k:<width$}  {v:>6}").unwrap();
    }
    out
}

/// The per-landmark table: a `mean AP` row, then one row per landmark class with its
/// label, AP 11-point and AP all-point in percent; `-` for a class without ground truth.
/// The classes are `taxonomy`'s: CTU's in the paper's order and with its labels, another's
/// in id order by name.
pub fn landmark_table(m: &Metrics, taxonomy: &garm_taxonomy::Taxonomy) -> String {
    let mut out = String::new();
    writeln!(
        out,
        "{:<20}  {:>9}  {:>9}",
        "landmark", "AP 11-pt", "AP all"
    )
    .unwrap();
    writeln!(
        out,
        "{:<20}  {:>9}  {:>9}",
        "mean AP",
        percent(m.map_11pt),
        percent(m.map_all)
    )
    .unwrap();
    let rows: Vec<(&str, &str)> = if taxonomy.is_ctu() {
        garm_taxonomy::PAPER_LANDMARK_ROWS.to_vec()
    } else {
        taxonomy
            .landmark_names()
            .into_iter()
            .map(|n| (n, n))
            .collect()
    };
    for (name, label) in rows {
        let ap11 = percent(m.ap_11pt.get(name).copied());
        let ap_all = percent(m.ap_all.get(name).copied());
        writeln!(out, "{label:<20}  {ap11:>9}  {ap_all:>9}").unwrap();
    }
    out
}

/// [`summary_table`], a blank line, then [`landmark_table`] of `taxonomy`'s classes.
pub fn render(m: &Metrics, taxonomy: &garm_taxonomy::Taxonomy) -> String {
    format!("{}\n{}", summary_table(m), landmark_table(m, taxonomy))
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    fn metrics() -> Metrics {
        Metrics {
            images: 300,
            classification_error: 0.0,
            cls_loc_error: 0.178,
            map_11pt: Some(0.5),
            map_all: Some(0.25),
            ap_11pt: BTreeMap::from([("crotch".into(), 0.343), ("left-leg-outer".into(), 0.657)]),
            ap_all: BTreeMap::from([("crotch".into(), 0.351), ("left-leg-outer".into(), 0.149)]),
            pck: BTreeMap::from([("0.1".into(), Some(0.83)), ("0.05".into(), Some(0.61))]),
            duplicates: 7,
            duplicates_per_image: 7.0 / 300.0,
        }
    }

    #[test]
    fn summary_lists_values_in_percent_with_pck_in_numeric_order() {
        let s = summary_table(&metrics());
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines.len(), 9);
        assert!(
            lines[2].starts_with("classification+localization error (%)")
                && lines[2].ends_with("17.8")
        );
        assert!(lines[5].starts_with("PCK@0.05 (%)") && lines[5].ends_with("61.0"));
        assert!(lines[6].starts_with("PCK@0.1 (%)") && lines[6].ends_with("83.0"));
        assert!(lines[7].starts_with("duplicate landmarks ") && lines[7].ends_with(" 7"));
        // 7 / 300 = 0.0233... -> "0.02".
        assert!(
            lines[8].starts_with("duplicate landmarks per image") && lines[8].ends_with("0.02")
        );
    }

    #[test]
    fn landmark_rows_follow_the_paper_order_with_dashes_for_absent_classes() {
        let t = landmark_table(&metrics(), garm_taxonomy::Taxonomy::ctu_ref());
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 2 + 27);
        assert_eq!(
            lines[1].split_whitespace().collect::<Vec<_>>(),
            ["mean", "AP", "50.0", "25.0"]
        );
        assert_eq!(
            lines[2].split_whitespace().collect::<Vec<_>>(),
            ["Left", "leg", "outer", "65.7", "14.9"]
        );
        assert_eq!(
            lines[3].split_whitespace().collect::<Vec<_>>(),
            ["Left", "leg", "inner", "-", "-"]
        );
        assert_eq!(
            lines[4].split_whitespace().collect::<Vec<_>>(),
            ["Crotch", "34.3", "35.1"]
        );
        assert!(lines[28].starts_with("Fold 2"));
    }

    /// Another taxonomy's rows are its classes in id order, by name.
    #[test]
    fn another_taxonomy_lists_its_own_classes() {
        let mut t = garm_taxonomy::Taxonomy::ctu();
        t.name = "two".into();
        t.landmarks.truncate(3);
        t.landmarks.swap(0, 2);
        t.landmarks.iter_mut().for_each(|l| l.twin = None);
        let table = landmark_table(&metrics(), &t);
        let names: Vec<&str> = table
            .lines()
            .skip(2)
            .map(|l| l.split_whitespace().next().unwrap())
            .collect();
        assert_eq!(names, ["crotch", "left-leg-inner", "left-leg-outer"]);
        assert!(
            table.lines().nth(2).unwrap().ends_with("34.3       35.1"),
            "{table}"
        );
    }
}

//! "How this reproduction departs from the paper": the `departures_from_paper` lists of the
//! runs' configs, one list per distinct list, naming the runs that share it; then the same for
//! the departures of the runs' augmented data (their `augment.json`).

use crate::document::Block;
use crate::runs::RunSummary;

/// The distinct non-empty lists `list_of(run)` of `runs`, in order of first appearance, each
/// with the names of the runs that have exactly that list.
pub fn departure_groups<'a>(
    runs: &'a [RunSummary],
    list_of: impl Fn(&'a RunSummary) -> &'a [String],
) -> Vec<(&'a [String], Vec<&'a str>)> {
    let mut groups: Vec<(&[String], Vec<&str>)> = Vec::new();
    for run in runs.iter().filter(|r| !list_of(r).is_empty()) {
        let list = list_of(run);
        match groups.iter_mut().find(|(d, _)| *d == list) {
            Some((_, names)) => names.push(&run.name),
            None => groups.push((list, vec![&run.name])),
        }
    }
    groups
}

/// Run names as the report lists them: "run `a`" or "runs `a`, `b`".
fn run_names(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    format!(
        "{} {}",
        if names.len() == 1 { "run" } else { "runs" },
        quoted.join(", ")
    )
}

/// The section's blocks (without its heading): nothing when no config lists departures; one
/// list when every run shares one; otherwise a line naming the runs before each list. Then one
/// list per distinct departure list of the augmented data, naming its runs.
pub fn departure_blocks(runs: &[RunSummary]) -> Vec<Block> {
    let groups = departure_groups(runs, |r| &r.departures);
    let mut blocks = Vec::new();
    if let [(list, names)] = groups.as_slice()
        && names.len() == runs.len()
    {
        blocks.push(Block::Para(
            "From the `departures_from_paper` list of the runs' configuration (the same in \
             every run):"
                .to_owned(),
        ));
        blocks.push(Block::List(list.to_vec()));
    } else {
        for (list, names) in groups {
            blocks.push(Block::Para(format!(
                "From the `departures_from_paper` list of the configuration of {}:",
                run_names(&names)
            )));
            blocks.push(Block::List(list.to_vec()));
        }
    }
    for (list, names) in departure_groups(runs, |r| &r.augment_departures) {
        blocks.push(Block::Para(format!(
            "The augmented training data of {} (from the `augment.json` in {}) departs from \
             the paper's A.D. data:",
            run_names(&names),
            if names.len() == 1 {
                "its log"
            } else {
                "their logs"
            }
        )));
        blocks.push(Block::List(list.to_vec()));
    }
    blocks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ablation::Ablation;

    fn run(name: &str, departures: &[&str]) -> RunSummary {
        RunSummary {
            departures: departures.iter().map(|d| (*d).to_owned()).collect(),
            ..RunSummary::empty(name, Ablation::Base, 1)
        }
    }

    #[test]
    fn no_departures_print_nothing() {
        assert!(departure_blocks(&[run("a", &[]), run("b", &[])]).is_empty());
    }

    #[test]
    fn one_shared_list_is_printed_once() {
        let runs = [run("a", &["x", "y"]), run("b", &["x", "y"])];
        assert_eq!(
            departure_blocks(&runs)[1],
            Block::List(vec!["x".into(), "y".into()])
        );
        assert_eq!(departure_blocks(&runs).len(), 2);
    }

    #[test]
    fn augmented_data_departures_follow_the_config_ones() {
        let mut runs = [
            run("base-s0", &["x"]),
            run("ad-s0", &["x"]),
            run("ad-s1", &["x"]),
        ];
        runs[1].augment_departures = vec!["no hue noise".into()];
        runs[2].augment_departures = vec!["no hue noise".into()];
        let blocks = departure_blocks(&runs);
        assert_eq!(blocks.len(), 4, "{blocks:#?}");
        assert_eq!(blocks[1], Block::List(vec!["x".into()]));
        assert_eq!(
            blocks[2],
            Block::Para(
                "The augmented training data of runs `ad-s0`, `ad-s1` (from the `augment.json` \
                 in their logs) departs from the paper's A.D. data:"
                    .into()
            )
        );
        assert_eq!(blocks[3], Block::List(vec!["no hue noise".into()]));
        // Augmentation departures alone still make the section.
        let mut plain = [run("ad-s0", &[])];
        plain[0].augment_departures = vec!["y".into()];
        assert_eq!(departure_blocks(&plain).len(), 2);
    }

    #[test]
    fn distinct_lists_name_their_runs() {
        let runs = [
            run("a", &["x"]),
            run("b", &["y"]),
            run("c", &["x"]),
            run("d", &[]),
        ];
        let groups = departure_groups(&runs, |r| &r.departures);
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].1, ["a", "c"]);
        assert_eq!(groups[1].1, ["b"]);
        let blocks = departure_blocks(&runs);
        assert_eq!(blocks.len(), 4);
        assert_eq!(
            blocks[0],
            Block::Para(
                "From the `departures_from_paper` list of the configuration of runs `a`, `c`:"
                    .into()
            )
        );
        assert_eq!(
            blocks[2],
            Block::Para(
                "From the `departures_from_paper` list of the configuration of run `b`:".into()
            )
        );
    }
}

//! "How this reproduction departs from the paper": the `departures_from_paper` lists of the
//! runs' configs, one list per distinct list, naming the runs that share it.

use crate::document::Block;
use crate::runs::RunSummary;

/// The distinct non-empty departure lists of `runs`, in order of first appearance, each with
/// the names of the runs whose config has exactly that list.
pub fn departure_groups(runs: &[RunSummary]) -> Vec<(&[String], Vec<&str>)> {
    let mut groups: Vec<(&[String], Vec<&str>)> = Vec::new();
    for run in runs.iter().filter(|r| !r.departures.is_empty()) {
        match groups
            .iter_mut()
            .find(|(d, _)| *d == run.departures.as_slice())
        {
            Some((_, names)) => names.push(&run.name),
            None => groups.push((&run.departures, vec![&run.name])),
        }
    }
    groups
}

/// The section's blocks (without its heading): nothing when no config lists departures; one
/// list when every run shares one; otherwise a line naming the runs before each list.
pub fn departure_blocks(runs: &[RunSummary]) -> Vec<Block> {
    let groups = departure_groups(runs);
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
        return blocks;
    }
    for (list, names) in groups {
        let names: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
        blocks.push(Block::Para(format!(
            "From the `departures_from_paper` list of the configuration of {} {}:",
            if names.len() == 1 { "run" } else { "runs" },
            names.join(", ")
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
    fn distinct_lists_name_their_runs() {
        let runs = [
            run("a", &["x"]),
            run("b", &["y"]),
            run("c", &["x"]),
            run("d", &[]),
        ];
        let groups = departure_groups(&runs);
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

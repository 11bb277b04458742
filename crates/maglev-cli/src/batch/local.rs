//! The local engine (the default): every task on the rayon pool of this machine, with a
//! progress bar; no plan file, the outcomes go straight to the gather.

use super::run::run_one;
use super::{Kind, Outcome};
use rayon::prelude::*;

/// A progress bar over `n` tasks: `<prefix> [elapsed] bar pos/len <unit>, eta`.
pub fn bar(n: usize, on: bool, prefix: String, unit: &str) -> indicatif::ProgressBar {
    let bar = if on { indicatif::ProgressBar::new(n as u64) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{prefix}} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {unit}, eta {{eta}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(prefix);
    bar
}

/// Run every task in parallel; the outcomes in task order.
pub fn run<K: Kind>(kind: &K, tasks: Vec<K::Task>, progress: bool) -> Vec<(K::Task, Outcome<K::Output>)> {
    let bar = bar(tasks.len(), progress, format!("{} on {} threads", K::NAME, rayon::current_num_threads()), K::UNIT);
    let outcomes: Vec<Outcome<K::Output>> = tasks
        .par_iter()
        .map(|t| {
            let o = run_one(kind, t);
            bar.inc(1);
            o
        })
        .collect();
    bar.finish_and_clear();
    tasks.into_iter().zip(outcomes).collect()
}

//! The figures: Success and SPL of episode outcomes (overall, per room type, L >= 5),
//! their mean and spread over seeds, the paper's Table 1, and the exploration figures.

use std::collections::BTreeMap;

use navmem_sim::RoomType;
use serde::{Deserialize, Serialize};

/// The result of one episode that the metrics need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    /// The room type of the episode's scene.
    pub room_type: RoomType,
    /// Whether the agent said Done with the target visible (S).
    pub success: bool,
    /// L: the optimal number of actions from the start, the Done included.
    pub optimal_length: u32,
    /// P: every action the agent took, failed moves and the Done included.
    pub path_length: u32,
}

impl EpisodeOutcome {
    /// This episode's SPL term S * L / max(L, P).
    pub fn spl(&self) -> f64 {
        if self.success {
            self.optimal_length as f64 / self.optimal_length.max(self.path_length) as f64
        } else {
            0.0
        }
    }
}

/// Success and SPL (percent) over all episodes and over those with L >= 5.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Number of episodes.
    pub episodes: usize,
    /// Success rate over all episodes, in percent.
    pub success: f64,
    /// SPL over all episodes, in percent.
    pub spl: f64,
    /// Number of episodes with L >= 5.
    pub episodes_l5: usize,
    /// Success rate over the episodes with L >= 5, in percent (0 when there are none).
    pub success_l5: f64,
    /// SPL over the episodes with L >= 5, in percent (0 when there are none).
    pub spl_l5: f64,
}

impl Metrics {
    /// The metrics of these outcomes (all zero for none).
    pub fn of<'a>(outcomes: impl IntoIterator<Item = &'a EpisodeOutcome>) -> Self {
        let (mut n, mut s, mut spl, mut n5, mut s5, mut spl5) =
            (0usize, 0.0, 0.0, 0usize, 0.0, 0.0);
        for o in outcomes {
            n += 1;
            s += o.success as u8 as f64;
            spl += o.spl();
            if o.optimal_length >= 5 {
                n5 += 1;
                s5 += o.success as u8 as f64;
                spl5 += o.spl();
            }
        }
        let pct = |x: f64, k: usize| if k == 0 { 0.0 } else { 100.0 * x / k as f64 };
        Metrics {
            episodes: n,
            success: pct(s, n),
            spl: pct(spl, n),
            episodes_l5: n5,
            success_l5: pct(s5, n5),
            spl_l5: pct(spl5, n5),
        }
    }
}

/// Metrics overall and per room type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The agent's name.
    pub agent: String,
    /// Metrics over all episodes.
    pub overall: Metrics,
    /// Metrics per room type with episodes, keyed by the room type's name.
    pub by_room_type: BTreeMap<String, Metrics>,
}

impl Report {
    /// The report of `agent`'s outcomes: overall and per room type that has episodes.
    pub fn new(agent: &str, outcomes: &[EpisodeOutcome]) -> Self {
        let mut by_room_type = BTreeMap::new();
        for rt in RoomType::ALL {
            let of: Vec<&EpisodeOutcome> = outcomes.iter().filter(|o| o.room_type == rt).collect();
            if !of.is_empty() {
                by_room_type.insert(rt.name().to_string(), Metrics::of(of));
            }
        }
        Report {
            agent: agent.to_string(),
            overall: Metrics::of(outcomes),
            by_room_type,
        }
    }

    /// A markdown table: one row per room type and the overall row.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| room type | episodes | Success | SPL | episodes L>=5 | Success L>=5 | SPL L>=5 |\n|---|---|---|---|---|---|---|\n",
        );
        let row = |name: &str, m: &Metrics| {
            format!(
                "| {name} | {} | {:.2} | {:.2} | {} | {:.2} | {:.2} |\n",
                m.episodes, m.success, m.spl, m.episodes_l5, m.success_l5, m.spl_l5
            )
        };
        for (k, m) in &self.by_room_type {
            s.push_str(&row(k, m));
        }
        s.push_str(&row("**all**", &self.overall));
        s
    }
}

/// Mean and standard deviation of the same agent's reports over several seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedSummary {
    /// The agent's name (from the first seed's report).
    pub agent: String,
    /// The seeds, in the order of `per_seed`.
    pub seeds: Vec<u64>,
    /// Mean over the seeds of every rate (episode counts are the first seed's).
    pub mean: Report,
    /// Population standard deviation over the seeds (0 for one seed).
    pub std: Report,
    /// Each seed's own report.
    pub per_seed: Vec<Report>,
    /// What of the simulator's truth the agent read (`"oracle target"`, `"true map"`):
    /// empty for an honest run, which sees observations only. A run with any is a
    /// diagnostic, not a navigation result.
    #[serde(default)]
    pub privileged: Vec<String>,
}

impl SeedSummary {
    /// The summary of one report per seed, in the order of `seeds`; panics when the lengths
    /// differ or there are no seeds. Room types are those of the first seed's report.
    pub fn new(seeds: Vec<u64>, per_seed: Vec<Report>) -> Self {
        assert_eq!(seeds.len(), per_seed.len(), "one report per seed");
        assert!(!per_seed.is_empty(), "at least one seed");
        let n = per_seed.len() as f64;
        let stat = |get: &dyn Fn(&Report) -> Option<Metrics>| -> (Metrics, Metrics) {
            let ms: Vec<Metrics> = per_seed.iter().filter_map(get).collect();
            let f = |pick: fn(&Metrics) -> f64| {
                let mean = ms.iter().map(pick).sum::<f64>() / n;
                let var = ms.iter().map(|m| (pick(m) - mean).powi(2)).sum::<f64>() / n;
                (mean, var.sqrt())
            };
            let (s, ss) = f(|m| m.success);
            let (p, ps) = f(|m| m.spl);
            let (s5, ss5) = f(|m| m.success_l5);
            let (p5, ps5) = f(|m| m.spl_l5);
            let base = ms[0];
            (
                Metrics {
                    success: s,
                    spl: p,
                    success_l5: s5,
                    spl_l5: p5,
                    ..base
                },
                Metrics {
                    success: ss,
                    spl: ps,
                    success_l5: ss5,
                    spl_l5: ps5,
                    ..base
                },
            )
        };
        let (mo, so) = stat(&|r| Some(r.overall));
        let (mut mb, mut sb) = (BTreeMap::new(), BTreeMap::new());
        for k in per_seed[0].by_room_type.keys() {
            let (m, s) = stat(&|r| r.by_room_type.get(k).copied());
            mb.insert(k.clone(), m);
            sb.insert(k.clone(), s);
        }
        let agent = per_seed[0].agent.clone();
        SeedSummary {
            mean: Report {
                agent: agent.clone(),
                overall: mo,
                by_room_type: mb,
            },
            std: Report {
                agent: agent.clone(),
                overall: so,
                by_room_type: sb,
            },
            agent,
            seeds,
            per_seed,
            privileged: Vec::new(),
        }
    }

    /// The same summary of a run that read the simulator's truth through `labels`.
    pub fn with_privileged(mut self, labels: &[&str]) -> Self {
        self.privileged = labels.iter().map(|l| l.to_string()).collect();
        self
    }

    /// Whether the run read the simulator's truth.
    pub fn is_privileged(&self) -> bool {
        !self.privileged.is_empty()
    }

    /// Markdown table of mean ± std per room type and overall.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| room type | episodes | Success | SPL | episodes L>=5 | Success L>=5 | SPL L>=5 |\n|---|---|---|---|---|---|---|\n",
        );
        let row = |name: &str, m: &Metrics, d: &Metrics| {
            format!(
                "| {name} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} |\n",
                m.episodes, m.success, d.success, m.spl, d.spl, m.episodes_l5, m.success_l5,
                d.success_l5, m.spl_l5, d.spl_l5
            )
        };
        for (k, m) in &self.mean.by_room_type {
            s.push_str(&row(k, m, &self.std.by_room_type[k]));
        }
        s.push_str(&row("**all**", &self.mean.overall, &self.std.overall));
        s
    }
}

/// The paper's Table 1: one row per agent, SPL and Success over all episodes and over
/// those with L >= 5, mean ± std over seeds.
pub fn table1(summaries: &[SeedSummary]) -> String {
    let mut s = String::from(
        "| method | SPL (all) | Success (all) | SPL (L>=5) | Success (L>=5) |\n|---|---|---|---|---|\n",
    );
    for r in summaries {
        let (m, d) = (&r.mean.overall, &r.std.overall);
        s.push_str(&format!(
            "| {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} ± {:.2} |\n",
            r.agent,
            m.spl,
            d.spl,
            m.success,
            d.success,
            m.spl_l5,
            d.spl_l5,
            m.success_l5,
            d.success_l5
        ));
    }
    s
}

// ----------------------------------------------------------------------------------------
// Exploration: objects found within the budget, distinct positions visited.

/// Mean exploration figures of one explorer over some runs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ExploreMetrics {
    /// Number of runs.
    pub runs: usize,
    /// Percent of the room's objects seen, mean over runs.
    pub objects_found: f64,
    /// Standard deviation of `objects_found` over runs.
    pub objects_found_std: f64,
    /// Distinct grid positions visited, mean over runs.
    pub positions: f64,
}

impl ExploreMetrics {
    /// The mean figures of these runs, each with its room type (all zero for none).
    pub fn of(records: &[(RoomType, navmem_agent::ExplorationRecord)]) -> Self {
        let n = records.len();
        if n == 0 {
            return ExploreMetrics::default();
        }
        let found: Vec<f64> = records
            .iter()
            .map(|(_, r)| 100.0 * r.fraction_found())
            .collect();
        let mean = found.iter().sum::<f64>() / n as f64;
        let var = found.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / n as f64;
        ExploreMetrics {
            runs: n,
            objects_found: mean,
            objects_found_std: var.sqrt(),
            positions: records
                .iter()
                .map(|(_, r)| r.positions_visited as f64)
                .sum::<f64>()
                / n as f64,
        }
    }
}

/// Exploration figures overall and per room type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExploreReport {
    /// Figures over all runs.
    pub overall: ExploreMetrics,
    /// Figures per room type with runs, keyed by the room type's name.
    pub by_room_type: BTreeMap<String, ExploreMetrics>,
}

impl ExploreReport {
    /// The report of these runs: overall and per room type that has runs.
    pub fn new(records: &[(RoomType, navmem_agent::ExplorationRecord)]) -> Self {
        let mut by_room_type = BTreeMap::new();
        for rt in RoomType::ALL {
            let of: Vec<_> = records.iter().filter(|(t, _)| *t == rt).cloned().collect();
            if !of.is_empty() {
                by_room_type.insert(rt.name().to_string(), ExploreMetrics::of(&of));
            }
        }
        ExploreReport {
            overall: ExploreMetrics::of(records),
            by_room_type,
        }
    }
}

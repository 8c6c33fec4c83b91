//! Rolling statistics of finished episodes for logs, progress and metrics.csv: the mean return,
//! length, success rates and each reward term over the most recent episodes. Episodes that began
//! with a scripted head start (`[head_start]`) are kept apart: every rate of the task is measured
//! on episodes the policy played from the reset, and the head-started ones get their own share and
//! lifted rate.

use std::collections::{BTreeMap, VecDeque};

use promptpick_common::protocol::{EndReason, EpisodeSummary};

pub struct EpisodeWindow {
    capacity: usize,
    /// The newest episodes that started at the reset.
    recent: VecDeque<EpisodeSummary>,
    /// Whether each of the newest episodes (of either kind) had a head start, and if so whether
    /// it lifted.
    starts: VecDeque<Option<bool>>,
    /// Every finished episode, of either kind.
    pub total: u64,
    /// Episodes of chunks received since the last `settle`: (actor id, chunk_seq, episodes).
    arrived: Vec<(String, u64, Vec<EpisodeSummary>)>,
}

/// Means over the window; `None` fields mean "no episode yet".
#[derive(Debug, Clone, Default)]
pub struct WindowMeans {
    /// Episodes from the reset in the window (what the task's means are over).
    pub episodes: usize,
    pub mean_return: f64,
    pub mean_length: f64,
    pub lifted_rate: f64,
    pub goal_rate: f64,
    pub terms: BTreeMap<String, f64>,
    /// Fraction of the window's episodes that ended by each reason (`time_out`, `arm_contact`, ...).
    pub ends: BTreeMap<&'static str, f64>,
    /// Share of the newest episodes that had a head start (0 when head starts are off).
    pub head_start_share: f64,
    /// Lifted rate of those head-started episodes (NaN when there were none).
    pub head_start_lifted_rate: f64,
}

impl EpisodeWindow {
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            recent: VecDeque::new(),
            starts: VecDeque::new(),
            total: 0,
            arrived: Vec::new(),
        }
    }

    /// Holds a received chunk's episodes until the next `settle`.
    pub fn arrive(&mut self, actor_id: &str, chunk_seq: u64, episodes: &[EpisodeSummary]) {
        if !episodes.is_empty() {
            self.arrived.push((actor_id.to_string(), chunk_seq, episodes.to_vec()));
        }
    }

    /// Adds the held episodes in (actor id, chunk_seq) order.
    /// Why not in arrival order: which actor's chunk reaches the learner first varies from run to
    /// run, and the window's newest `capacity` episodes with it, so two runs of one seed that
    /// trained identically wrote different means to metrics.csv. Settled once per iteration, a
    /// synchronous run's means depend on the seed alone.
    pub fn settle(&mut self) {
        let mut arrived = std::mem::take(&mut self.arrived);
        arrived.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
        for (_, _, episodes) in &arrived {
            self.extend(episodes);
        }
    }

    pub fn extend(&mut self, episodes: &[EpisodeSummary]) {
        for e in episodes {
            if self.starts.len() == self.capacity {
                self.starts.pop_front();
            }
            let head_started = e.head_start_steps > 0;
            self.starts.push_back(head_started.then_some(e.lifted));
            self.total += 1;
            if head_started {
                continue;
            }
            if self.recent.len() == self.capacity {
                self.recent.pop_front();
            }
            self.recent.push_back(e.clone());
        }
    }

    pub fn means(&self) -> WindowMeans {
        let head_started: Vec<bool> = self.starts.iter().filter_map(|s| *s).collect();
        let head_start_share =
            if self.starts.is_empty() { 0.0 } else { head_started.len() as f64 / self.starts.len() as f64 };
        let head_start_lifted_rate = if head_started.is_empty() {
            f64::NAN
        } else {
            head_started.iter().filter(|&&l| l).count() as f64 / head_started.len() as f64
        };
        let n = self.recent.len();
        if n == 0 {
            return WindowMeans { head_start_share, head_start_lifted_rate, ..WindowMeans::default() };
        }
        let mean = |f: &dyn Fn(&EpisodeSummary) -> f64| self.recent.iter().map(f).sum::<f64>() / n as f64;
        let mut terms = BTreeMap::new();
        for e in &self.recent {
            for (k, v) in &e.reward_terms {
                *terms.entry(k.clone()).or_insert(0.0) += f64::from(*v) / n as f64;
            }
        }
        let mut ends = BTreeMap::new();
        for e in &self.recent {
            *ends.entry(end_name(e.end_reason)).or_insert(0.0) += 1.0 / n as f64;
        }
        WindowMeans {
            ends,
            episodes: n,
            mean_return: mean(&|e| f64::from(e.episode_return)),
            mean_length: mean(&|e| f64::from(e.length)),
            lifted_rate: mean(&|e| e.lifted as u8 as f64),
            goal_rate: mean(&|e| e.goal as u8 as f64),
            terms,
            head_start_share,
            head_start_lifted_rate,
        }
    }
}

/// The snake_case name of an end reason, as on the wire and in metrics.csv.
pub fn end_name(e: EndReason) -> &'static str {
    match e {
        EndReason::TimeOut => "time_out",
        EndReason::ArmContact => "arm_contact",
        EndReason::SupportContact => "support_contact",
        EndReason::SimulationFault => "simulation_fault",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(ret: f32, lifted: bool) -> EpisodeSummary {
        EpisodeSummary {
            env: 0,
            episode_return: ret,
            length: 10,
            reward_terms: BTreeMap::from([("lift".to_string(), ret)]),
            lifted,
            goal: false,
            end_reason: EndReason::TimeOut,
            object: "x".into(),
            head_start_steps: 0,
        }
    }

    #[test]
    fn window_keeps_only_the_newest_episodes() {
        let mut w = EpisodeWindow::new(2);
        w.extend(&[ep(1.0, false), ep(3.0, true), ep(5.0, true)]);
        let m = w.means();
        assert_eq!(m.episodes, 2);
        assert_eq!(m.mean_return, 4.0);
        assert_eq!(m.lifted_rate, 1.0);
        assert_eq!(m.terms["lift"], 4.0);
        assert_eq!(m.ends["time_out"], 1.0);
        assert_eq!(w.total, 3);
        assert_eq!(m.head_start_share, 0.0);
        assert!(m.head_start_lifted_rate.is_nan());
    }

    #[test]
    fn settled_episodes_enter_in_actor_and_chunk_order_whatever_their_arrival() {
        let arrivals = [("actor-1", 4, ep(1.0, false)), ("actor-0", 5, ep(3.0, true)), ("actor-0", 4, ep(5.0, true))];
        let mut forward = EpisodeWindow::new(2);
        let mut backward = EpisodeWindow::new(2);
        for (actor, seq, e) in &arrivals {
            forward.arrive(actor, *seq, std::slice::from_ref(e));
        }
        for (actor, seq, e) in arrivals.iter().rev() {
            backward.arrive(actor, *seq, std::slice::from_ref(e));
        }
        assert_eq!(forward.total, 0, "held until settled");
        forward.settle();
        backward.settle();
        // Order actor-0/4 (5.0), actor-0/5 (3.0), actor-1/4 (1.0): the window of 2 keeps 3.0 and 1.0.
        for w in [&forward, &backward] {
            let m = w.means();
            assert_eq!(w.total, 3);
            assert_eq!(m.mean_return, 2.0);
            assert_eq!(m.lifted_rate, 0.5);
        }
        forward.settle();
        assert_eq!(forward.total, 3, "settling twice adds nothing");
    }

    #[test]
    fn head_started_episodes_stay_out_of_the_task_rates_and_get_their_own() {
        let mut w = EpisodeWindow::new(4);
        let head_started = |lifted| EpisodeSummary { head_start_steps: 12, ..ep(50.0, lifted) };
        w.extend(&[ep(1.0, false), head_started(true), ep(3.0, false), head_started(false)]);
        let m = w.means();
        assert_eq!(m.episodes, 2, "only the episodes from the reset count for the task");
        assert_eq!(m.lifted_rate, 0.0);
        assert_eq!(m.mean_return, 2.0);
        assert_eq!(m.head_start_share, 0.5);
        assert_eq!(m.head_start_lifted_rate, 0.5);
        assert_eq!(w.total, 4);
        // The share follows the newest `capacity` episodes of either kind.
        w.extend(&[ep(5.0, true), ep(7.0, true), ep(9.0, true)]);
        let m = w.means();
        assert_eq!(m.head_start_share, 0.25);
        assert_eq!(m.head_start_lifted_rate, 0.0);
        assert_eq!(m.episodes, 4);
        assert_eq!(m.lifted_rate, 0.75);
    }
}

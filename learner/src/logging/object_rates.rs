//! `objects.csv`: each target object's lifted and goal rates per block of a run, to see which
//! objects a run learns and when. metrics.csv's mean lifted rate cannot tell a policy that lifts
//! every object a third of the time from one that lifts a third of the objects every time and
//! never learned the others (docs/runs/README.md, `t1-seed2-s34`: round objects only).
//!
//! A block is the episodes that finished between two checkpoints (`checkpoint.every` iterations;
//! the last block ends with the run), so a run resumed from a checkpoint rolls this file back to
//! exactly the rows of that checkpoint and earlier (`roll_back`, as metrics.csv). Long format, one
//! row per object that had episodes in the block. Episodes that began with a scripted head start
//! are left out, as from metrics.csv's rates.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use promptpick_common::protocol::EpisodeSummary;

use super::MetricsCsvError;

pub const OBJECTS_HEADER: &str = "iteration,env_steps,wall_seconds,object,episodes,lifted_rate,goal_rate";

/// Finished episodes of one target object, and how many lifted it or reached the goal.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct ObjectCounts {
    pub episodes: u64,
    pub lifted: u64,
    pub goal: u64,
}

impl ObjectCounts {
    pub fn lifted_rate(&self) -> f64 {
        self.lifted as f64 / self.episodes.max(1) as f64
    }

    pub fn goal_rate(&self) -> f64 {
        self.goal as f64 / self.episodes.max(1) as f64
    }
}

/// The episodes of the block being collected, by target object name.
#[derive(Debug, Default)]
pub struct ObjectTally {
    counts: BTreeMap<String, ObjectCounts>,
}

impl ObjectTally {
    pub fn extend(&mut self, episodes: &[EpisodeSummary]) {
        for e in episodes.iter().filter(|e| e.head_start_steps == 0) {
            let c = self.counts.entry(e.object.clone()).or_default();
            c.episodes += 1;
            c.lifted += u64::from(e.lifted);
            c.goal += u64::from(e.goal);
        }
    }

    /// Ends the block: its counts, and an empty tally for the next one.
    pub fn take(&mut self) -> BTreeMap<String, ObjectCounts> {
        std::mem::take(&mut self.counts)
    }
}

/// Appends blocks to `objects.csv`.
pub struct ObjectCsv {
    path: PathBuf,
    out: BufWriter<File>,
}

impl ObjectCsv {
    /// Opens `path` for appending (a resumed run continues the same file); writes the header if the
    /// file is new or empty and refuses one whose header differs.
    pub fn open(path: &Path) -> Result<Self, MetricsCsvError> {
        let io = |source| MetricsCsvError::Io { path: path.to_path_buf(), source };
        let mut first = String::new();
        if path.exists() {
            BufReader::new(File::open(path).map_err(io)?).read_line(&mut first).map_err(io)?;
        }
        let first = first.trim_end();
        if !first.is_empty() && first != OBJECTS_HEADER {
            return Err(MetricsCsvError::HeaderMismatch {
                path: path.to_path_buf(),
                found: first.to_string(),
                expected: OBJECTS_HEADER.to_string(),
            });
        }
        let file = OpenOptions::new().create(true).append(true).open(path).map_err(io)?;
        let mut out = BufWriter::new(file);
        if first.is_empty() {
            writeln!(out, "{OBJECTS_HEADER}").map_err(io)?;
            out.flush().map_err(io)?;
        }
        Ok(Self { path: path.to_path_buf(), out })
    }

    /// One row per object of the block, flushed together.
    pub fn append_block(
        &mut self,
        iteration: u64,
        env_steps: u64,
        wall_seconds: f64,
        block: &BTreeMap<String, ObjectCounts>,
    ) -> Result<(), MetricsCsvError> {
        let io = |source| MetricsCsvError::Io { path: self.path.clone(), source };
        for (object, c) in block {
            writeln!(
                self.out,
                "{iteration},{env_steps},{wall_seconds},{},{},{},{}",
                csv_field(object),
                c.episodes,
                c.lifted_rate(),
                c.goal_rate()
            )
            .map_err(io)?;
        }
        self.out.flush().map_err(io)
    }
}

/// Object names come from object files: a comma or line break would split the row.
fn csv_field(name: &str) -> String {
    name.replace([',', '\n', '\r'], "_")
}

#[cfg(test)]
mod tests {
    use promptpick_common::protocol::EndReason;

    use super::*;
    use crate::logging::roll_back;

    fn episode(object: &str, lifted: bool, goal: bool, head_start_steps: u32) -> EpisodeSummary {
        EpisodeSummary {
            env: 0,
            episode_return: 0.0,
            length: 10,
            reward_terms: BTreeMap::new(),
            lifted,
            goal,
            end_reason: EndReason::TimeOut,
            object: object.to_string(),
            head_start_steps,
        }
    }

    #[test]
    fn a_block_counts_episodes_from_the_reset_per_object_and_starts_the_next_empty() {
        let mut tally = ObjectTally::default();
        tally.extend(&[
            episode("apple", true, false, 0),
            episode("apple", false, false, 0),
            episode("apple", true, true, 0),
            episode("fork", false, false, 0),
            // A head-started episode is not the policy's own attempt: left out.
            episode("fork", true, false, 20),
        ]);
        let block = tally.take();
        assert_eq!(block["apple"], ObjectCounts { episodes: 3, lifted: 2, goal: 1 });
        assert_eq!(block["fork"], ObjectCounts { episodes: 1, lifted: 0, goal: 0 });
        assert!((block["apple"].lifted_rate() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(block["fork"].lifted_rate(), 0.0);
        assert!(tally.take().is_empty(), "the next block starts empty");
    }

    #[test]
    fn blocks_append_rows_that_a_resume_rolls_back_to_its_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("objects.csv");
        let mut tally = ObjectTally::default();
        let mut csv = ObjectCsv::open(&path).unwrap();
        tally.extend(&[episode("apple", true, false, 0), episode("odd,name", false, false, 0)]);
        csv.append_block(20, 2048, 30.5, &tally.take()).unwrap();
        tally.extend(&[episode("apple", false, false, 0)]);
        csv.append_block(40, 4096, 61.0, &tally.take()).unwrap();
        drop(csv);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [OBJECTS_HEADER, "20,2048,30.5,apple,1,1,0", "20,2048,30.5,odd_name,1,0,0", "40,4096,61,apple,1,0,0",]
        );
        // A resume from the checkpoint of iteration 20 keeps that block only; reopening appends.
        assert_eq!(roll_back(&path, 20).unwrap(), 1);
        ObjectCsv::open(&path).unwrap().append_block(40, 4096, 60.0, &BTreeMap::new()).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 3, "{text}");
        // Another file under the same name is refused, not appended to.
        std::fs::write(&path, "iteration,lifted\n1,0\n").unwrap();
        let err = ObjectCsv::open(&path).err().unwrap();
        assert!(matches!(err, MetricsCsvError::HeaderMismatch { .. }), "{err}");
    }
}

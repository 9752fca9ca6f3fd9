//! `misses.csv`: one row per deadline miss of a realtime run (issue 17;
//! how to read it: `docs/debugging.md`, "The miss report").

use std::fs;
use std::io;

use crate::RunDir;

/// File name of the miss report in a realtime run directory.
pub const MISSES_FILE: &str = "misses.csv";

/// Header of `misses.csv`.
pub const MISSES_HEADER: &str = "step,agent,phase,late_ms,woken_late_ms,broadcast_late_ms";

/// Which part of a step was late, as far as the coordinator can tell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MissPhase {
    /// The coordinator broadcast the step so late (half the agents' window
    /// before the cut-off gone) that the agents had too little time.
    BroadcastLate,
    /// The plan came, but the agent received the step's broadcast only at
    /// or after the cut-off (woken late, or not running).
    NotWoken,
    /// The agent received the broadcast in time but published after the
    /// cut-off (waiting, solving or publishing took too long).
    SolvedLate,
    /// No plan of the step ever reached the coordinator.
    NeverCame,
}

impl MissPhase {
    /// The word in `misses.csv`.
    pub const fn as_str(self) -> &'static str {
        match self {
            MissPhase::BroadcastLate => "broadcast-late",
            MissPhase::NotWoken => "not-woken",
            MissPhase::SolvedLate => "solved-late",
            MissPhase::NeverCame => "never-came",
        }
    }

    /// The phase of a word of [`MissPhase::as_str`].
    pub fn parse(word: &str) -> Option<MissPhase> {
        [
            MissPhase::BroadcastLate,
            MissPhase::NotWoken,
            MissPhase::SolvedLate,
            MissPhase::NeverCame,
        ]
        .into_iter()
        .find(|p| p.as_str() == word)
    }
}

/// One row of `misses.csv`: agent `agent` had no plan of step `step` that
/// counted. Times in ms after the step's start `due_k = t0 + k T`; empty
/// when unknown.
#[derive(Clone, Debug, PartialEq)]
pub struct MissRow {
    /// Step k.
    pub step: u64,
    /// The agent that missed.
    pub agent: usize,
    /// What was late.
    pub phase: MissPhase,
    /// The plan's stamp (`PlanMsg::published_ns`) minus `due_k`, if the plan
    /// came (in its step, or drained during a later one).
    pub late_ms: Option<f64>,
    /// When the agent received the step's broadcast (`PlanMsg::woken_ns`)
    /// minus `due_k`, if the plan came.
    pub woken_late_ms: Option<f64>,
    /// When the coordinator broadcast the step minus `due_k`.
    pub broadcast_late_ms: Option<f64>,
}

impl MissRow {
    /// The CSV line (without newline).
    pub fn csv(&self) -> String {
        let o = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_default();
        format!(
            "{},{},{},{},{},{}",
            self.step,
            self.agent,
            self.phase.as_str(),
            o(self.late_ms),
            o(self.woken_late_ms),
            o(self.broadcast_late_ms)
        )
    }

    /// Parse one CSV line (the inverse of [`Self::csv`]).
    pub fn parse(line: &str) -> Result<MissRow, String> {
        let f: Vec<&str> = line.trim().split(',').collect();
        if f.len() != 6 {
            return Err(format!("expected 6 fields, got {}: {line:?}", f.len()));
        }
        let opt = |k: usize| {
            if f[k].is_empty() {
                Ok(None)
            } else {
                f[k].parse::<f64>()
                    .map(Some)
                    .map_err(|e| format!("field {k} {:?}: {e}", f[k]))
            }
        };
        Ok(MissRow {
            step: f[0].parse().map_err(|e| format!("step {:?}: {e}", f[0]))?,
            agent: f[1].parse().map_err(|e| format!("agent {:?}: {e}", f[1]))?,
            phase: MissPhase::parse(f[2]).ok_or_else(|| format!("phase {:?}", f[2]))?,
            late_ms: opt(3)?,
            woken_late_ms: opt(4)?,
            broadcast_late_ms: opt(5)?,
        })
    }
}

/// Read a `misses.csv`.
pub fn read_misses(path: &std::path::Path) -> io::Result<Vec<MissRow>> {
    let text = fs::read_to_string(path)?;
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| MissRow::parse(l).map_err(io::Error::other))
        .collect()
}

impl RunDir {
    /// Writes `misses.csv` (header and `rows`) into the run directory; the
    /// realtime recorder calls it just before [`RunDir::finish`].
    pub fn write_misses(&self, rows: &[MissRow]) -> io::Result<()> {
        let mut text = String::from(MISSES_HEADER);
        text.push('\n');
        for r in rows {
            text.push_str(&r.csv());
            text.push('\n');
        }
        fs::write(self.partial.join(MISSES_FILE), text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_round_trips() {
        for row in [
            MissRow {
                step: 12,
                agent: 5,
                phase: MissPhase::NeverCame,
                late_ms: None,
                woken_late_ms: None,
                broadcast_late_ms: Some(0.125),
            },
            MissRow {
                step: 3,
                agent: 0,
                phase: MissPhase::SolvedLate,
                late_ms: Some(71.5),
                woken_late_ms: Some(0.25),
                broadcast_late_ms: Some(0.0),
            },
        ] {
            assert_eq!(MissRow::parse(&row.csv()), Ok(row));
        }
        assert!(MissRow::parse("1,2,late,,,").is_err());
        assert!(MissRow::parse("1,2,never-came,,").is_err());
    }
}

//! The durable journal of a run (`journal.jsonl`): a header line naming the plan, the shard and
//! the columns, then one JSON line per finished instance — `{"id", "label", "status", "steps",
//! "rows"}`, where `rows` are the instance's rows of metrics.csv as arrays of cells. Each batch is
//! appended with one write and synced; `--resume` reads it back through `read_journal`.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use serde_json::{json, Value as Json};

use super::error::io_err;
use super::rows::id_hex;
use super::{RunError, Shard};

/// The journal format: 2 since rows are arrays of cells written with the contract's float format
/// (1: rows as comma-joined text, integral floats without a decimal point).
pub const JOURNAL_FORMAT: u32 = 2;

/// Status labels of [`crate::metrics::InstanceStatus::label`], stored as an index (the journal
/// index holds one entry per finished instance, so it is kept small: 16 bytes).
pub(crate) const LABELS: [&str; 5] = [
    "completed",
    "non_finite",
    "step_limit",
    "infeasible",
    "unknown",
];

/// The index of `label` in [`LABELS`] (`unknown` for any other).
pub(crate) fn label_code(label: &str) -> u8 {
    LABELS
        .iter()
        .position(|&l| l == label)
        .unwrap_or(LABELS.len() - 1) as u8
}

/// Where a finished instance's line sits in the journal.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Entry {
    pub(crate) offset: u64,
    pub(crate) len: u32,
    pub(crate) label: u8,
}

/// What `--resume` finds in a journal.
pub(crate) struct Journal {
    /// Finished instances by id.
    pub(crate) entries: HashMap<u64, Entry>,
    /// Bytes up to the last complete, valid line.
    pub(crate) valid_len: u64,
    /// Whether a torn or unreadable tail was dropped.
    pub(crate) dropped_tail: bool,
}

/// The journal's header line for this plan, shard and metrics.csv header.
pub(crate) fn journal_head(plan_id: &str, shard: Option<Shard>, header: &[String]) -> String {
    let mut s = serde_json::to_string(&json!({
        "journal": JOURNAL_FORMAT,
        "plan_id": plan_id,
        "shard": shard.map(|s| s.to_string()),
        "columns": header,
    }))
    .expect("JSON");
    s.push('\n');
    s
}

/// Reads a journal, checking its header against this run; a torn tail (an interrupted append) is
/// reported in `valid_len`, corruption before it is an error.
pub(crate) fn read_journal(
    path: &Path,
    head: &str,
    selected: &HashMap<u64, usize>,
) -> Result<Journal, RunError> {
    let f = File::open(path).map_err(io_err(path))?;
    let mut r = BufReader::new(f);
    let mut entries = HashMap::new();
    let mut offset = 0u64;
    let mut line = Vec::new();
    let mut lineno = 0usize;
    let mut bad: Option<(usize, u64, String)> = None;
    loop {
        line.clear();
        let n = r.read_until(b'\n', &mut line).map_err(io_err(path))?;
        if n == 0 {
            break;
        }
        lineno += 1;
        let complete = line.last() == Some(&b'\n');
        let parsed: Result<Json, String> = if complete {
            serde_json::from_slice(&line).map_err(|e| e.to_string())
        } else {
            Err("incomplete last line".into())
        };
        if lineno == 1 {
            if !complete && head.as_bytes().starts_with(&line) {
                // Killed while writing the header: nothing was journalled yet.
                return Ok(Journal {
                    entries,
                    valid_len: 0,
                    dropped_tail: true,
                });
            }
            if line != head.as_bytes() {
                let what = match parsed {
                    Ok(h) if h["journal"].as_u64() != Some(JOURNAL_FORMAT.into()) => format!(
                        "its journal has format {} and this sweep writes format {JOURNAL_FORMAT} (rows as cells in the results contract's number format); finish it with the sweep that started it, or run again into another --out",
                        h["journal"]
                    ),
                    Ok(h) => format!(
                        "its journal belongs to another plan or shard (plan id {}, shard {}); the grid, the step or the parameter defaults changed",
                        h["plan_id"].as_str().unwrap_or("?"),
                        h["shard"].as_str().unwrap_or("none")
                    ),
                    Err(e) => format!("unreadable journal header ({e})"),
                };
                return Err(RunError::Mismatch {
                    path: path.to_path_buf(),
                    what,
                });
            }
            offset += n as u64;
            continue;
        }
        match parsed {
            Ok(v) => {
                if let Some((l, _, reason)) = &bad {
                    return Err(RunError::Corrupt {
                        path: path.to_path_buf(),
                        line: *l,
                        reason: reason.clone(),
                    });
                }
                let id = v["id"]
                    .as_str()
                    .and_then(|s| u64::from_str_radix(s, 16).ok());
                let label = v["label"].as_str().map(label_code);
                match (id, label) {
                    (Some(id), Some(label)) if selected.contains_key(&id) => {
                        entries.entry(id).or_insert(Entry {
                            offset,
                            len: n as u32,
                            label,
                        });
                    }
                    (Some(id), Some(_)) => {
                        return Err(RunError::Corrupt {
                            path: path.to_path_buf(),
                            line: lineno,
                            reason: format!(
                                "instance {} is not part of this plan or shard",
                                id_hex(id)
                            ),
                        })
                    }
                    _ => bad = Some((lineno, offset, "a line without id or label".into())),
                }
            }
            Err(e) => {
                if bad.is_none() {
                    bad = Some((lineno, offset, e));
                }
            }
        }
        offset += n as u64;
    }
    if lineno == 0 {
        return Err(RunError::Mismatch {
            path: path.to_path_buf(),
            what: "the journal is empty (no header)".into(),
        });
    }
    let (valid_len, dropped_tail) = match bad {
        Some((_, off, _)) => (off, true),
        None => (offset, false),
    };
    Ok(Journal {
        entries,
        valid_len,
        dropped_tail,
    })
}

/// A finished instance's line of the journal, as read back when metrics.csv is written.
#[derive(serde::Deserialize)]
pub(crate) struct JournalLine {
    /// 16 hex digits.
    pub(crate) id: String,
    /// [`crate::metrics::InstanceStatus::label`].
    pub(crate) label: String,
    /// The status as serialised (`{"status": "non_finite", "t_s": …}`).
    pub(crate) status: Json,
    /// The instance's rows of metrics.csv, as cells.
    pub(crate) rows: Vec<Vec<String>>,
}

/// Appends `bytes` to the journal and syncs them to disk before returning.
pub(crate) fn append_durably(f: &mut File, path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    f.write_all(bytes).map_err(io_err(path))?;
    f.sync_data().map_err(io_err(path))
}

/// Plan id: FNV-1a over all instance ids in plan order.
pub fn plan_id(ids: &[u64]) -> String {
    let mut h = crate::grid::Fnv::new();
    for id in ids {
        h.write(&id.to_le_bytes());
    }
    id_hex(h.0)
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    /// A journal of the sweep before the results contract (format 1) is refused on `--resume`
    /// with the reason, not mistaken for another plan.
    #[test]
    fn an_older_journal_format_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("sweep-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("journal.jsonl");
        let columns = vec!["id".to_string(), "status".to_string()];
        let head = journal_head("00000000000000aa", None, &columns);
        let old_head = head.replacen("\"journal\":2", "\"journal\":1", 1);
        assert_ne!(old_head, head, "{head}");
        std::fs::write(&p, format!("{old_head}{{\"id\":\"0000000000000001\",\"label\":\"completed\",\"rows\":[\"1,completed\"]}}\n")).unwrap();
        let selected = HashMap::from([(1u64, 0usize)]);
        let e = read_journal(&p, &head, &selected)
            .err()
            .expect("refused")
            .to_string();
        assert!(
            e.contains("its journal has format 1 and this sweep writes format 2"),
            "{e}"
        );
        // The current format reads back.
        std::fs::write(&p, format!("{head}{{\"id\":\"0000000000000001\",\"label\":\"completed\",\"rows\":[[\"1\",\"completed\"]]}}\n")).unwrap();
        let j = read_journal(&p, &head, &selected).unwrap();
        assert_eq!((j.entries.len(), j.dropped_tail), (1, false));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

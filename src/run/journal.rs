//! The durable journal of a run (`journal.jsonl`): a header line naming the plan, the shard and
//! the columns, then one JSON line per finished instance — `{"id", "label", "status", "steps",
//! "settling_steps", "rows", "fnv1a64"}`, where `steps` are the common-grid steps it integrated,
//! `settling_steps` those of them before its measuring start (`results::manifest::WorkCounts`;
//! absent in records of an earlier sweep), `rows` are the instance's rows of metrics.csv as arrays of cells and
//! `fnv1a64` (always the last field) is the FNV-1a 64 checksum, 16 hex digits, of the record's
//! canonical bytes: the line up to the `,"fnv1a64":` that ends it, closed with `}` (that is,
//! exactly the JSON object without the checksum field). Each batch is appended with one write and
//! synced; `--resume` reads it back through `read_journal`, and finishing verifies every record
//! against the plan (see `verify_record`).

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use serde_json::{json, Value as Json};

use super::error::io_err;
use super::rows::id_hex;
use super::{RunError, Shard};
use crate::results::manifest::WorkCounts;

/// The journal format: 3 since every record carries its checksum (2: rows as arrays of cells
/// written with the contract's float format, no checksum; 1: rows as comma-joined text, integral
/// floats without a decimal point).
pub const JOURNAL_FORMAT: u32 = 3;

/// What ends every record: `,"fnv1a64":"` + 16 hex digits + `"}` + newline.
const SUM_KEY: &[u8] = b",\"fnv1a64\":\"";
/// Bytes of the checksum field and the line's end, from its comma: `,"fnv1a64":"` 16 `"}\n`.
const SUM_TAIL_LEN: usize = SUM_KEY.len() + 16 + 3;

/// A record's line: `body` (the JSON object of the record, without the checksum) with its
/// checksum field added at the end, and the newline.
pub(crate) fn sealed_record(body: &str) -> String {
    debug_assert!(body.ends_with('}'));
    let sum = crate::grid::fnv1a64(body.as_bytes());
    format!("{},\"fnv1a64\":\"{sum:016x}\"}}\n", &body[..body.len() - 1])
}

/// Checks a record's line (with its newline) against its checksum; the reason when it fails.
pub(crate) fn verify_record(line: &[u8]) -> Result<(), String> {
    let n = line.len();
    if n < SUM_TAIL_LEN + 2 || !line.ends_with(b"\"}\n") {
        return Err("the record does not end with its checksum".into());
    }
    let tail = &line[n - SUM_TAIL_LEN..];
    if !tail.starts_with(SUM_KEY) {
        return Err("the record does not end with its checksum".into());
    }
    let hex = std::str::from_utf8(&tail[SUM_KEY.len()..SUM_KEY.len() + 16]).unwrap_or("");
    let stored = u64::from_str_radix(hex, 16).map_err(|_| "a malformed checksum".to_string())?;
    let mut body = line[..n - SUM_TAIL_LEN].to_vec();
    body.push(b'}');
    let actual = crate::grid::fnv1a64(&body);
    if actual != stored {
        return Err(format!(
            "checksum mismatch (stored {stored:016x}, the record hashes to {actual:016x}): the record was altered or damaged"
        ));
    }
    Ok(())
}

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
    /// 1-based line number in the journal (the header is line 1), for error messages.
    pub(crate) line: u32,
    pub(crate) label: u8,
}

/// What `--resume` finds in a journal.
pub(crate) struct Journal {
    /// Finished instances by id.
    pub(crate) entries: HashMap<u64, Entry>,
    /// Bytes up to the last complete, valid line.
    pub(crate) valid_len: u64,
    /// Lines up to there (the header included; 0 when even the header is missing).
    pub(crate) valid_lines: usize,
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
            let sealed = if lineno == 1 {
                Ok(())
            } else {
                verify_record(&line)
            };
            sealed.and_then(|()| serde_json::from_slice(&line).map_err(|e| e.to_string()))
        } else {
            Err("incomplete last line".into())
        };
        if lineno == 1 {
            if !complete && head.as_bytes().starts_with(&line) {
                // Killed while writing the header: nothing was journalled yet.
                return Ok(Journal {
                    entries,
                    valid_len: 0,
                    valid_lines: 0,
                    dropped_tail: true,
                });
            }
            if line != head.as_bytes() {
                let what = match parsed {
                    Ok(h) if h["journal"].as_u64() != Some(JOURNAL_FORMAT.into()) => format!(
                        "its journal has format {} and this sweep writes format {JOURNAL_FORMAT} (every record checksummed); finish it with the sweep that started it, or run again into another --out",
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
                            line: lineno as u32,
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
    // An empty journal (killed right after creating it) holds nothing yet: the header is written
    // again and the run starts from the first instance.
    let (valid_len, valid_lines, dropped_tail) = match bad {
        Some((l, off, _)) => (off, l - 1, true),
        None => (offset, lineno, false),
    };
    Ok(Journal {
        entries,
        valid_len,
        valid_lines,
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
    /// Common-grid steps integrated, and those before the measuring start (absent in records
    /// written before the counts existed).
    #[serde(default)]
    pub(crate) steps: Option<u64>,
    #[serde(default)]
    pub(crate) settling_steps: Option<u64>,
    /// The instance's rows of metrics.csv, as cells.
    pub(crate) rows: Vec<Vec<String>>,
}

impl JournalLine {
    /// The record's instance-steps, when it carries them.
    pub(crate) fn work(&self) -> Option<WorkCounts> {
        let (steps, settling) = (self.steps?, self.settling_steps?);
        Some(WorkCounts {
            settling,
            measuring: steps.saturating_sub(settling),
        })
    }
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
        let old_head = head.replacen("\"journal\":3", "\"journal\":2", 1);
        assert_ne!(old_head, head, "{head}");
        std::fs::write(&p, format!("{old_head}{{\"id\":\"0000000000000001\",\"label\":\"completed\",\"rows\":[\"1,completed\"]}}\n")).unwrap();
        let selected = HashMap::from([(1u64, 0usize)]);
        let e = read_journal(&p, &head, &selected)
            .err()
            .expect("refused")
            .to_string();
        assert!(
            e.contains("its journal has format 2 and this sweep writes format 3"),
            "{e}"
        );
        // The current format reads back.
        let record = sealed_record("{\"id\":\"0000000000000001\",\"label\":\"completed\",\"rows\":[[\"1\",\"completed\"]]}");
        std::fs::write(&p, format!("{head}{record}")).unwrap();
        let j = read_journal(&p, &head, &selected).unwrap();
        assert_eq!((j.entries.len(), j.dropped_tail), (1, false));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A record's checksum covers every byte of it: one changed cell is caught, and a record
    /// without its checksum is refused.
    #[test]
    fn a_journal_record_with_one_changed_byte_fails_its_checksum() {
        let record = sealed_record("{\"id\":\"0000000000000001\",\"rows\":[[\"1\",\"0.25\"]]}");
        assert!(record.ends_with("\"}\n"), "{record}");
        assert_eq!(verify_record(record.as_bytes()), Ok(()));
        let altered = record.replace("0.25", "0.26");
        let e = verify_record(altered.as_bytes()).unwrap_err();
        assert!(e.contains("checksum mismatch"), "{e}");
        let e = verify_record(b"{\"id\":\"0000000000000001\"}\n").unwrap_err();
        assert!(e.contains("does not end with its checksum"), "{e}");
    }

    /// A journal killed right after it was created (no header yet) resumes from nothing.
    #[test]
    fn an_empty_journal_resumes_from_the_first_instance() {
        let dir = std::env::temp_dir().join(format!("sweep-journal-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("journal.jsonl");
        std::fs::write(&p, "").unwrap();
        let head = journal_head("00000000000000aa", None, &["id".to_string()]);
        let j = read_journal(&p, &head, &HashMap::new()).unwrap();
        assert_eq!((j.entries.len(), j.valid_len, j.valid_lines), (0, 0, 0));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! Instance ids: FNV-1a hashes of the canonical JSON of each resolved instance.

use super::*;

/// 64-bit FNV-1a (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = Fnv::new();
    h.write(bytes);
    h.0
}

/// Streaming FNV-1a 64.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(pub u64);

impl Fnv {
    pub fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Self::new()
    }
}

/// The canonical text of an instance with a hole per swept value.
pub(super) struct IdTemplate {
    /// `segments[i]` precedes hole `i`; the last segment follows the last hole.
    pub(super) segments: Vec<String>,
    /// For hole `i`: (factor, position within the factor's row).
    pub(super) holes: Vec<(usize, usize)>,
    /// `texts[f][k][j]`: JSON text of factor f, row k, path j.
    pub(super) texts: Vec<Vec<Vec<String>>>,
}

impl IdTemplate {
    pub(super) fn new(plan: &SweepPlan, step_s: f64) -> Self {
        let mut tree = plan.base_tree.clone();
        let mut markers = Vec::new();
        for (f, fac) in plan.factors.iter().enumerate() {
            for (j, path) in fac.paths.iter().enumerate() {
                let m = format!("\u{1}sweep-hole-{f}-{j}\u{1}");
                if let Some(slot) = json_at_mut(&mut tree, path) {
                    *slot = Json::String(m.clone());
                }
                markers.push((
                    serde_json::to_string(&Json::String(m)).expect("string"),
                    (f, j),
                ));
            }
        }
        let doc = serde_json::json!({ "id_version": ID_VERSION, "params": tree, "scenario": plan.scenario, "step_s": step_s });
        let mut rest = serde_json::to_string(&doc).expect("JSON serialises");
        // Cut the text at the markers, in the order they occur.
        let mut found: Vec<(usize, usize, (usize, usize))> = markers
            .iter()
            .filter_map(|(m, fj)| rest.find(m.as_str()).map(|p| (p, m.len(), *fj)))
            .collect();
        found.sort();
        let mut segments = Vec::new();
        let mut holes = Vec::new();
        let mut cut = 0;
        for (p, len, fj) in found {
            segments.push(rest[cut..p].to_string());
            holes.push(fj);
            cut = p + len;
        }
        segments.push(rest.split_off(cut));
        let texts = plan
            .factors
            .iter()
            .map(|f| {
                f.rows
                    .iter()
                    .map(|r| {
                        r.iter()
                            .map(|v| serde_json::to_string(v).expect("JSON"))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        Self {
            segments,
            holes,
            texts,
        }
    }

    pub(super) fn hash(&self, digits: &[usize]) -> u64 {
        let mut h = Fnv::new();
        for (seg, &(f, j)) in self.segments.iter().zip(&self.holes) {
            h.write(seg.as_bytes());
            h.write(self.texts[f][digits[f]][j].as_bytes());
        }
        h.write(self.segments.last().expect("one segment").as_bytes());
        h.0
    }
}

pub(super) fn json_at_mut<'a>(tree: &'a mut Json, path: &str) -> Option<&'a mut Json> {
    let mut cur = tree;
    for seg in path.split('.') {
        cur = match cur {
            Json::Object(m) => m.get_mut(seg)?,
            Json::Array(a) => a.get_mut(seg.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// `1.5 GiB` etc.
pub fn human_bytes(b: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut x = b;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < units.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{x:.0} {}", units[u])
    } else {
        format!("{x:.1} {}", units[u])
    }
}

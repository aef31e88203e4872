//! A batch of tip-ins (`scenario = "tip_in"`, docs/model.md §4): the transient bins shared, and
//! what each instance's transient metrics need kept beside its result.
//!
//! An instance's transient is binned by half its nominal revolution (`Schedule::TipIn`), so the
//! number of bins, `⌈after_s / bin_s⌉`, grows with its speed. Instances of different window counts
//! would integrate as separate device groups (a pipeline and a dispatch each, per distinct speed);
//! instead every tip-in of a batch gets the batch's largest count. A bin beyond an instance's own
//! count never receives a revolution — a revolution ending at `t < step_s + after_s` falls in bin
//! `⌊(t − step_s)/bin_s⌋ < after_s/bin_s ≤` its own count, on the CPU and on the device alike — so
//! the extra windows stay empty and the metrics are those of the instance alone.

use crate::error::SetupError;
use crate::metrics_tip_in::TipInFrame;
use crate::scenario::{Instance, Schedule};

/// Gives every tip-in instance of `batch` the largest transient bin count among them.
pub fn share_bins(batch: &mut [Result<Instance, SetupError>]) {
    let bins_of = |i: &Instance| match i.schedule {
        Schedule::TipIn { bins, .. } => Some(bins),
        _ => None,
    };
    let Some(most) = batch.iter().flatten().filter_map(bins_of).max() else {
        return;
    };
    for inst in batch.iter_mut().flatten() {
        if let Schedule::TipIn { bins, .. } = &mut inst.schedule {
            *bins = most;
        }
    }
}

/// The transient metrics' frame of each entry (`None` for an instance that did not prepare or is
/// not a tip-in), taken before the batch is handed to the integrator.
pub fn frames(batch: &[Result<Instance, SetupError>]) -> Vec<Option<TipInFrame>> {
    batch
        .iter()
        .map(|r| r.as_ref().ok().and_then(TipInFrame::of))
        .collect()
}

//! Writing files outside a results folder's own writers (`sweep trace`, `sweep bench`, the plots):
//! the atomic write and the CSV text of [`crate::results`], the one place they live.

pub use crate::results::atomic::write_atomic;

/// Formats rows as CSV with the `csv` crate (a cell with a comma, quote or line break is quoted).
pub fn csv(header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> String {
    crate::results::csv_text(header, rows)
}

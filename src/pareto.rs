//! Pareto sets (see MODEL.md section 6).

//! QP smoothing of the slip table (see MODEL.md section 6).

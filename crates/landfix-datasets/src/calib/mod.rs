//! Calibration procedures (paper §3.2, §3.4, §4.1.2).

//! Track exports.

//! Run logs.

//! hire-count

//! hire-nn

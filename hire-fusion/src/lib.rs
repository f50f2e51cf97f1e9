//! hire-fusion

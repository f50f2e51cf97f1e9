//! hire-rewards

//! hire-ppo

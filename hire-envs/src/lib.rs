//! hire-envs

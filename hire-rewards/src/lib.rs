//! hire-rewards
pub mod common;
pub mod ellipsoid;
pub mod episodic;
pub mod knn;

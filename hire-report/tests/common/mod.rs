//! Stand-ins for the paper's rewards and strategies: hire-report must not depend on
//! hire-rewards or hire-fusion, but `expand` and the spec parser read the link-time registry.
#![allow(dead_code)]

use hire_core::fusion::{Fusion, FusionEntry};
use hire_core::reward::{IntrinsicReward, RewardContext, RewardEntry};
use hire_core::{Error, Result};

fn no_build(_: &RewardContext, _: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Err(Error::Invalid("test stand-in".into()))
}
fn no_fusion() -> Box<dyn Fusion> {
    unreachable!("test stand-in")
}
macro_rules! reward {
    ($name:expr, $code:expr, $order:expr) => {
        hire_core::inventory::submit! { RewardEntry { name: $name, code: Some($code), display: $name, summary: "stand-in", crate_name: "hire-report-tests", paper_order: Some($order), default_config: || serde_json::json!({}), build: no_build } }
    };
}
reward!("ngu", "N", 0);
reward!("re3", "R", 1);
reward!("icm", "I", 2);
reward!("e3b", "E", 3);
macro_rules! fusion {
    ($code:expr, $name:expr, $w:expr) => {
        hire_core::inventory::submit! { FusionEntry { code: $code, name: $name, summary: "stand-in", crate_name: "hire-report-tests", takes_weights: $w, build: no_fusion } }
    };
}
fusion!("S", "summation", true);
fusion!("P", "product", false);
fusion!("C", "cycle", false);
fusion!("M", "maximum", false);

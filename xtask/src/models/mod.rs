//! This repository's models, each a [`Model`](sswnp_lab::registry::Model) entry over its port
//! in `baselines/`: the registry `cargo xtask` is built with.

pub mod autobot;
pub mod graph_tern;
pub mod groupnet;
pub mod gru;
pub mod ssagcn;

sswnp_lab::models! {
    /// The models `cargo xtask` knows (`model: Ssagcn((...))` in a config).
    pub enum ModelSpec {
        Gru => gru::Gru,
        GraphTern => graph_tern::GraphTernModel,
        Ssagcn => ssagcn::SsagcnModel,
        GroupNet => groupnet::GroupNetModel,
        Autobot => autobot::AutobotModel,
    }
}

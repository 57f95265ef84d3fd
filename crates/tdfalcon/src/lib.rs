//! FALCON and TD-FALCON: fusion ART networks that learn by reinforcement, take symbolic
//! IF-THEN rules as prior knowledge, refine them by temporal-difference learning and hand back
//! what they learned as rules (Teng, Tan & Tan, IJCNN 2008).
//!
//! A three-channel FALCON (state, action, reward) learning two situations and choosing an
//! action by direct code access:
//!
//! ```
//! use tdfalcon::art::{ChannelParams, FusionArt, FusionArtParams, SearchOptions};
//!
//! // State: one complement-coded reading (2 elements); action: 3 one-hot; reward: (Q, 1 − Q).
//! let params = FusionArtParams::new()
//!     .channel(ChannelParams::new(2).alpha(0.1).gamma(1.0 / 3.0).vigilance(0.5))
//!     .channel(ChannelParams::new(3).alpha(0.001).gamma(1.0 / 3.0).vigilance(0.2))
//!     .channel(ChannelParams::new(2).alpha(0.001).gamma(1.0 / 3.0).vigilance(0.5))
//!     .check()?;
//! let mut net = FusionArt::new(params);
//!
//! // Learn: near an obstacle (reading 0.9) action 2 pays off; far from it, action 0 does.
//! net.present(&[Some(&[0.9, 0.1]), Some(&[0.0, 0.0, 1.0]), Some(&[0.9, 0.1])], &SearchOptions::default())?;
//! net.present(&[Some(&[0.1, 0.9]), Some(&[1.0, 0.0, 0.0]), Some(&[0.8, 0.2])], &SearchOptions::default())?;
//! assert_eq!(net.node_count(), 2);
//!
//! // Choose: present the state, every action, and the best reward; read the action out of
//! // the winner (queries never learn).
//! let state = [0.85, 0.15];
//! let vigilance = [0.5, 0.0, 0.0];
//! let options = SearchOptions { vigilance: Some(&vigilance), ..SearchOptions::default() };
//! let winner = net.best_match(&[Some(&state), Some(&[1.0; 3]), Some(&[1.0, 0.0])], &options)?.unwrap();
//! let action = net.readout(winner.node, 1, &[1.0; 3])?;
//! assert_eq!(action, vec![0.0, 0.0, 1.0]); // action 2
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The same with the reinforcement learner on top, rules inserted first:
//!
//! ```
//! use tdfalcon::agent::{TdFalcon, TdFalconParams, Transition};
//! use tdfalcon::rules::{InsertOptions, Role, Schema, parse_rules};
//!
//! let schema = Schema::builder()
//!     .numeric("Distance", Role::State)
//!     .categorical("Move", Role::Action, &["Stay", "Go"])
//!     .build()?;
//! let mut agent = TdFalcon::new(TdFalconParams::paper(), schema.state_width(), 2, 42)?;
//! let rules = parse_rules(&schema, "demo.rules", "IF Distance <= 0.5 THEN Move Go (REWARD = 0.9)\n")?;
//! agent.insert_rules(&schema, &rules, &InsertOptions::default())?;
//!
//! let state = [0.3, 0.7]; // Distance = 0.3, complement coded
//! let decision = agent.act(&state, &[true, true])?;
//! let report = agent.learn(&Transition {
//!     state: &state,
//!     action: decision.action,
//!     reward: 1.0,
//!     next_state: &state,
//!     next_mask: &[true, true],
//!     terminated: true,
//!     next_action: None,
//!     decided_by: decision.deciding_node(),
//! })?;
//! assert!(report.q_new > report.q_old);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Layers, each importing only those before it: [`art`] (the network and its hot loop),
//! [`channels`] (FALCON's state/action/reward layout and Q read-out), [`rules`] (schema,
//! language, translation, insertion, extraction, refinement rows), [`agent`] (TD-FALCON, its
//! variation points and presets, its rule record, episodes and training, saved agents).
//! Beside them: [`env`](mod@env) (the Gymnasium-shaped environment trait), [`overrides`]
//! (parameter overrides), [`limits`] (the size limits shared by constructors, files and the
//! command), [`persist`] (atomic saves), and, with the cargo feature `synthetic`, `synthetic`
//! (random networks of a chosen size, for benchmarks).

pub mod agent;
pub mod art;
pub mod channels;
pub mod env;
pub mod limits;
pub mod overrides;
pub mod persist;
pub mod rules;
#[cfg(feature = "synthetic")]
pub mod synthetic;

pub use env::{EnvError, Environment, Observation, Step};

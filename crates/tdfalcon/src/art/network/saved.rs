//! The saved form of a network (parameters and weights), checked as it loads.

use serde::{Deserialize, Serialize};

use crate::art::params::{FusionArtParams, ValidFusionArtParams};

use super::types::*;

/// The widest channel a saved network may have: [`crate::limits::MAX_NETWORK_WIDTH`].
pub const MAX_SAVED_WIDTH: usize = crate::limits::MAX_NETWORK_WIDTH;

/// The serialized form: parameters and, per channel, the weights node after node. `P` is
/// [`ValidFusionArtParams`] (checked as they are read) or, for a reader that checks the
/// whole afterwards ([`FusionArt::from_saved`]), the plain [`FusionArtParams`].
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NetworkData<P = ValidFusionArtParams> {
    pub(crate) params: P,
    pub(crate) nodes: usize,
    pub(crate) weights: Vec<Vec<f32>>,
}

impl Serialize for FusionArt {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let weights = (0..self.channel_count())
            .map(|k| {
                (0..self.node_count())
                    .flat_map(|j| self.store.weights(k, j))
                    .collect()
            })
            .collect();
        NetworkData {
            params: self.params.clone(),
            nodes: self.node_count(),
            weights,
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for FusionArt {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let data = NetworkData::deserialize(deserializer)?;
        FusionArt::from_data(data).map_err(serde::de::Error::custom)
    }
}

impl FusionArt {
    /// The network a saved form read without checks describes: its parameters checked, then
    /// its weights ([`FusionArt::from_data`]).
    pub(crate) fn from_saved(data: NetworkData<FusionArtParams>) -> Result<Self, ArtError> {
        let params = data
            .params
            .check()
            .map_err(|e| ArtError::Data(e.to_string()))?;
        Self::from_data(NetworkData {
            params,
            nodes: data.nodes,
            weights: data.weights,
        })
    }

    pub(super) fn from_data(data: NetworkData) -> Result<Self, ArtError> {
        let mut net = FusionArt::new(data.params);
        let widths: Vec<usize> = net.params.channels().iter().map(|c| c.width).collect();
        if data.weights.len() != widths.len() {
            return Err(ArtError::Data(format!(
                "{} weight channels for {} channels",
                data.weights.len(),
                widths.len()
            )));
        }
        // A crafted width must not make later buffers (an all-ones vector of the channel, a
        // block of LANES nodes) impossible to allocate, and `nodes × width` must not wrap
        // around: the limits every constructor checks (crate::limits).
        crate::limits::check_widths(&widths).map_err(ArtError::Data)?;
        for (k, (w, &width)) in data.weights.iter().zip(&widths).enumerate() {
            if data.nodes.checked_mul(width) != Some(w.len()) {
                return Err(ArtError::Data(format!(
                    "channel {k}: {} weights for {} nodes of width {width}",
                    w.len(),
                    data.nodes
                )));
            }
            if let Some(v) = w.iter().find(|v| !(0.0..=1.0).contains(*v)) {
                return Err(ArtError::Data(format!(
                    "channel {k}: weight {v} is not in [0, 1]"
                )));
            }
        }
        for j in 0..data.nodes {
            let node: Vec<&[f32]> = data
                .weights
                .iter()
                .zip(&widths)
                .map(|(w, &width)| &w[j * width..(j + 1) * width])
                .collect();
            net.store.push(&node);
        }
        Ok(net)
    }
}

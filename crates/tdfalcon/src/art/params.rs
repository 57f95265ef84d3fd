//! Channel parameters, checked in linfa's style: build [`FusionArtParams`], call
//! [`FusionArtParams::check`], get [`ValidFusionArtParams`] or a [`ParamError`] saying which
//! parameter of which channel is wrong.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The most channels a network may have (a [`ChannelSet`](super::ChannelSet) holds 64).
pub const MAX_CHANNELS: usize = 64;

/// Tolerance on `Σ γ_k = 1`.
pub const GAMMA_SUM_TOLERANCE: f32 = 1e-6;

/// The parameters of one input channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelParams {
    /// Number of elements of the channel's input and weight vectors (≥ 1).
    pub width: usize,
    /// Choice parameter α > 0: larger values favour nodes with large templates.
    pub alpha: f32,
    /// Learning rate β in [0, 1]; 1 is fast learning.
    pub beta: f32,
    /// Contribution γ in [0, 1] of the channel to the choice function; the γ sum to 1.
    pub gamma: f32,
    /// Baseline vigilance ρ̄ in [0, 1].
    pub vigilance: f32,
}

impl ChannelParams {
    /// A channel of `width` elements with α = 0.1, β = 1, γ = 0, ρ̄ = 0; set the rest with the
    /// builder methods.
    pub fn new(width: usize) -> Self {
        Self {
            width,
            alpha: 0.1,
            beta: 1.0,
            gamma: 0.0,
            vigilance: 0.0,
        }
    }

    /// Set the choice parameter α.
    pub fn alpha(mut self, alpha: f32) -> Self {
        self.alpha = alpha;
        self
    }

    /// Set the learning rate β.
    pub fn beta(mut self, beta: f32) -> Self {
        self.beta = beta;
        self
    }

    /// Set the contribution γ.
    pub fn gamma(mut self, gamma: f32) -> Self {
        self.gamma = gamma;
        self
    }

    /// Set the baseline vigilance ρ̄.
    pub fn vigilance(mut self, vigilance: f32) -> Self {
        self.vigilance = vigilance;
        self
    }
}

/// Unchecked parameters of a fusion ART network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionArtParams {
    /// The channels, in order.
    pub channels: Vec<ChannelParams>,
    /// The channel whose vigilance match tracking raises (the state channel in FALCON).
    pub tracked_channel: usize,
    /// Match tracking raises the tracked vigilance to `m + epsilon` (> 0).
    pub match_tracking_epsilon: f32,
}

impl Default for FusionArtParams {
    fn default() -> Self {
        Self::new()
    }
}

impl FusionArtParams {
    /// No channels yet, match tracking on channel 0 with ε = 0.001.
    pub fn new() -> Self {
        Self {
            channels: Vec::new(),
            tracked_channel: 0,
            match_tracking_epsilon: 0.001,
        }
    }

    /// Append a channel.
    pub fn channel(mut self, channel: ChannelParams) -> Self {
        self.channels.push(channel);
        self
    }

    /// Choose the channel match tracking acts on.
    pub fn tracked_channel(mut self, channel: usize) -> Self {
        self.tracked_channel = channel;
        self
    }

    /// Set the match-tracking increment ε.
    pub fn match_tracking_epsilon(mut self, epsilon: f32) -> Self {
        self.match_tracking_epsilon = epsilon;
        self
    }

    /// Validate every parameter.
    pub fn check(&self) -> Result<ValidFusionArtParams, ParamError> {
        if self.channels.is_empty() {
            return Err(ParamError::NoChannels);
        }
        if self.channels.len() > MAX_CHANNELS {
            return Err(ParamError::TooManyChannels {
                count: self.channels.len(),
            });
        }
        // The shared limit, so that whatever is made here can be saved and loaded again.
        let widths: Vec<usize> = self.channels.iter().map(|c| c.width).collect();
        crate::limits::check_widths(&widths).map_err(ParamError::Width)?;
        let unit = |v: f32| (0.0..=1.0).contains(&v);
        for (channel, c) in self.channels.iter().enumerate() {
            if c.width == 0 {
                return Err(ParamError::ZeroWidth { channel });
            }
            if !(c.alpha.is_finite() && c.alpha > 0.0) {
                return Err(ParamError::Alpha {
                    channel,
                    value: c.alpha,
                });
            }
            if !unit(c.beta) {
                return Err(ParamError::Beta {
                    channel,
                    value: c.beta,
                });
            }
            if !unit(c.gamma) {
                return Err(ParamError::Gamma {
                    channel,
                    value: c.gamma,
                });
            }
            if !unit(c.vigilance) {
                return Err(ParamError::Vigilance {
                    channel,
                    value: c.vigilance,
                });
            }
        }
        let sum: f32 = self.channels.iter().map(|c| c.gamma).sum();
        if (sum - 1.0).abs() > GAMMA_SUM_TOLERANCE {
            return Err(ParamError::GammaSum { sum });
        }
        if self.tracked_channel >= self.channels.len() {
            return Err(ParamError::TrackedChannel {
                channel: self.tracked_channel,
                count: self.channels.len(),
            });
        }
        let eps = self.match_tracking_epsilon;
        if !(eps.is_finite() && eps > 0.0 && eps <= 1.0) {
            return Err(ParamError::Epsilon { value: eps });
        }
        Ok(ValidFusionArtParams(self.clone()))
    }
}

/// Parameters that passed [`FusionArtParams::check`]. Deserializing checks them again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FusionArtParams", into = "FusionArtParams")]
pub struct ValidFusionArtParams(FusionArtParams);

impl ValidFusionArtParams {
    /// The channels.
    pub fn channels(&self) -> &[ChannelParams] {
        &self.0.channels
    }

    /// The tracked channel.
    pub fn tracked_channel(&self) -> usize {
        self.0.tracked_channel
    }

    /// The match-tracking increment.
    pub fn match_tracking_epsilon(&self) -> f32 {
        self.0.match_tracking_epsilon
    }

    /// The unchecked form, e.g. to change a value and check again.
    pub fn to_params(&self) -> FusionArtParams {
        self.0.clone()
    }
}

impl TryFrom<FusionArtParams> for ValidFusionArtParams {
    type Error = ParamError;
    fn try_from(p: FusionArtParams) -> Result<Self, ParamError> {
        p.check()
    }
}

impl From<ValidFusionArtParams> for FusionArtParams {
    fn from(p: ValidFusionArtParams) -> Self {
        p.0
    }
}

/// A parameter out of its range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ParamError {
    /// A network needs at least one channel.
    #[error("a fusion ART network needs at least one channel")]
    NoChannels,
    /// More than [`MAX_CHANNELS`] channels.
    #[error("a fusion ART network has at most 64 channels, not {count}")]
    TooManyChannels {
        /// Channels given.
        count: usize,
    },
    /// A channel, or all together, wider than [`crate::limits::MAX_NETWORK_WIDTH`].
    #[error("{0}")]
    Width(String),
    /// A channel of width 0.
    #[error("channel {channel}: width must be at least 1")]
    ZeroWidth {
        /// Channel index.
        channel: usize,
    },
    /// α must be finite and > 0.
    #[error("channel {channel}: choice parameter alpha = {value} must be finite and > 0")]
    Alpha {
        /// Channel index.
        channel: usize,
        /// The value given.
        value: f32,
    },
    /// β must be in [0, 1].
    #[error("channel {channel}: learning rate beta = {value} must be in [0, 1]")]
    Beta {
        /// Channel index.
        channel: usize,
        /// The value given.
        value: f32,
    },
    /// γ must be in [0, 1].
    #[error("channel {channel}: contribution gamma = {value} must be in [0, 1]")]
    Gamma {
        /// Channel index.
        channel: usize,
        /// The value given.
        value: f32,
    },
    /// ρ̄ must be in [0, 1].
    #[error("channel {channel}: vigilance = {value} must be in [0, 1]")]
    Vigilance {
        /// Channel index.
        channel: usize,
        /// The value given.
        value: f32,
    },
    /// The γ must sum to 1.
    #[error("the contributions gamma sum to {sum}, not 1 (tolerance 1e-6)")]
    GammaSum {
        /// Their sum.
        sum: f32,
    },
    /// The tracked channel does not exist.
    #[error("tracked channel {channel} does not exist (the network has {count} channels)")]
    TrackedChannel {
        /// The index given.
        channel: usize,
        /// Number of channels.
        count: usize,
    },
    /// ε must be in (0, 1].
    #[error("match-tracking epsilon = {value} must be in (0, 1]")]
    Epsilon {
        /// The value given.
        value: f32,
    },
}

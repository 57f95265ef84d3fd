//! The task's settings and their validation.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How rewards are given.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RewardMode {
    /// The paper's setting: 1 on reaching the target, 0 on a mine, 0 at the time-out, and 0 on
    /// every other step.
    #[default]
    Delayed,
    /// 1 on reaching the target, 0 on a mine, and `1 / (1 + d)` on every other step (the
    /// time-out step included), where `d ≥ 1` is the Chebyshev distance from the vehicle's new
    /// cell to the target.
    Immediate,
}

/// The settings of the minefield task. The default is the paper's: a 16 × 16 field,
/// 10 mines, 30 steps, delayed reward.
///
/// Deserialization fills missing fields with their defaults and rejects unknown ones; it does
/// not validate: call [`MinefieldConfig::check`] (the [`Minefield`](crate::Minefield)
/// constructors do).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MinefieldConfig {
    /// Number of columns, 2 to [`MinefieldConfig::MAX_SIDE`].
    pub width: usize,
    /// Number of rows, 2 to [`MinefieldConfig::MAX_SIDE`].
    pub height: usize,
    /// Number of mines; at most `width × height − 2` (the vehicle and the target need a cell
    /// each).
    pub mines: usize,
    /// The step limit: a trial that has taken this many steps without reaching the target or
    /// a mine ends with a time-out. At least 1.
    pub max_steps: u32,
    /// How rewards are given.
    pub reward: RewardMode,
}

impl Default for MinefieldConfig {
    fn default() -> Self {
        Self {
            width: 16,
            height: 16,
            mines: 10,
            max_steps: 30,
            reward: RewardMode::Delayed,
        }
    }
}

/// Why a configuration is invalid.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum ConfigError {
    /// A side is below 2 cells.
    #[error("the field must be at least 2 × 2 cells, got {width} × {height}")]
    TooSmall {
        /// The configured width.
        width: usize,
        /// The configured height.
        height: usize,
    },
    /// A side is above [`MinefieldConfig::MAX_SIDE`].
    #[error("the field must be at most {max} cells on a side, got {width} × {height}")]
    TooLarge {
        /// The configured width.
        width: usize,
        /// The configured height.
        height: usize,
        /// The largest side allowed.
        max: usize,
    },
    /// More mines than free cells.
    #[error(
        "{mines} mines do not fit in a {width} × {height} field: the vehicle and the target \
         need a cell each, so at most {max} mines"
    )]
    TooManyMines {
        /// The configured mine count.
        mines: usize,
        /// The configured width.
        width: usize,
        /// The configured height.
        height: usize,
        /// The most mines that fit.
        max: usize,
    },
    /// A step limit of zero.
    #[error("the step limit (max_steps) must be at least 1, got 0")]
    ZeroSteps,
}

impl MinefieldConfig {
    /// The largest number of cells on a side.
    pub const MAX_SIDE: usize = 4096;

    /// Check the configuration; the first problem found is reported.
    pub fn check(&self) -> Result<(), ConfigError> {
        let (width, height) = (self.width, self.height);
        if width < 2 || height < 2 {
            return Err(ConfigError::TooSmall { width, height });
        }
        if width > Self::MAX_SIDE || height > Self::MAX_SIDE {
            return Err(ConfigError::TooLarge {
                width,
                height,
                max: Self::MAX_SIDE,
            });
        }
        let max = width * height - 2;
        if self.mines > max {
            return Err(ConfigError::TooManyMines {
                mines: self.mines,
                width,
                height,
                max,
            });
        }
        if self.max_steps == 0 {
            return Err(ConfigError::ZeroSteps);
        }
        Ok(())
    }

    /// The configuration itself if it is valid.
    pub fn validated(self) -> Result<Self, ConfigError> {
        self.check().map(|()| self)
    }

    /// Number of cells, `width × height`.
    pub fn cells(&self) -> usize {
        self.width.saturating_mul(self.height)
    }
}

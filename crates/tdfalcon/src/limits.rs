//! Size limits shared by everything that makes, saves or reads networks and agents: the
//! Python constructors, the agent file reader and the `tdfalcon` command check against the
//! same numbers, so that whatever can be made can be saved, and whatever is saved loads.
//!
//! | limit | value | what a user sees past it |
//! |---|---|---|
//! | [`MAX_NETWORK_WIDTH`] | 2^24 elements | `channel K: width W is over the limit of 16777216 elements` (or the total) |
//! | [`MAX_AGENT_FILE_BYTES`] | 256 MiB | `the file is larger than the limit of 268435456 bytes` (load), the same limit named by save |
//! | [`MAX_RUNS`] | 10 000 | `runs 20000 is over the limit of 10000` (the command: `raise it with --max-runs N`) |
//! | [`MAX_TRIALS`] | 10 000 000 | `trials 20000000 is over the limit of 10000000` (the command: `--max-trials N`) |
//!
//! The width limit bounds one node's weights (64 MiB of `f32`), so that a typo such as
//! `actions=2**31` is refused before anything is allocated rather than exhausting memory.

/// The most elements a network's node may have: each channel's width, and their sum, is at
/// most this (2^24).
pub const MAX_NETWORK_WIDTH: usize = 1 << 24;

/// The largest agent file the reader accepts by default, in bytes (256 MiB: a network of
/// about two million minefield nodes in the binary form).
pub const MAX_AGENT_FILE_BYTES: u64 = 256 << 20;

/// The most runs per scheme an experiment may ask for (the `tdfalcon` command's
/// `--max-runs` default, and the Python sweep's limit).
pub const MAX_RUNS: usize = 10_000;

/// The most trials per run an experiment may ask for: 10 million (the command's
/// `--max-trials` default, and the Python sweep's limit).
pub const MAX_TRIALS: usize = 10_000_000;

/// Check channel widths against [`MAX_NETWORK_WIDTH`]: each channel and their sum. The
/// message names the channel (by index) that is over.
pub fn check_widths(widths: &[usize]) -> Result<(), String> {
    let mut total: usize = 0;
    for (k, &width) in widths.iter().enumerate() {
        if width > MAX_NETWORK_WIDTH {
            return Err(format!(
                "channel {k}: width {width} is over the limit of {MAX_NETWORK_WIDTH} elements"
            ));
        }
        total += width; // cannot overflow: at most 64 channels of at most 2^24 each so far
        if total > MAX_NETWORK_WIDTH {
            return Err(format!(
                "the channels' widths add up to more than the limit of {MAX_NETWORK_WIDTH} \
                 elements (channels 0 to {k}: {total})"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widths_up_to_the_limit_pass_and_one_more_is_named() {
        assert!(check_widths(&[MAX_NETWORK_WIDTH]).is_ok());
        assert!(check_widths(&[MAX_NETWORK_WIDTH - 7, 5, 2]).is_ok());
        let e = check_widths(&[18, MAX_NETWORK_WIDTH + 1]).unwrap_err();
        assert!(e.starts_with("channel 1: width 16777217 is over"), "{e}");
        let e = check_widths(&[MAX_NETWORK_WIDTH - 1, 1, 2]).unwrap_err();
        assert!(e.contains("channels 0 to 2: 16777218"), "{e}");
    }
}

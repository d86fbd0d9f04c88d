//! Preview-first frame order: every Nth frame of a shot before the ones in
//! between, so that the whole shot can be judged early.

/// The frames in the order they should be rendered: by decreasing
/// stride — the first frame, the middle, the quarters, the eighths, ... —
/// i.e. sorted by the bit-reversed position of each frame in the list,
/// ties (positions past the highest power of two) kept in order.
pub fn preview_order(frames: &[u32]) -> Vec<u32> {
    let n = frames.len();
    if n <= 2 {
        return frames.to_vec();
    }
    let bits = usize::BITS - (n - 1).leading_zeros();
    let mut keyed: Vec<(usize, usize)> = (0..n)
        .map(|i| (i.reverse_bits() >> (usize::BITS - bits), i))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| frames[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_frames_come_first() {
        let frames: Vec<u32> = (0..9).collect();
        let order = preview_order(&frames);
        assert_eq!(
            &order[..4],
            &[0, 8, 4, 2],
            "first, then halves and quarters"
        );
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, frames, "every frame exactly once");
    }

    #[test]
    fn any_prefix_is_spread_over_the_shot() {
        let frames: Vec<u32> = (0..510).collect();
        let order = preview_order(&frames);
        // The first 16 frames leave no gap wider than 1/8 of the shot.
        let mut first: Vec<u32> = order[..16].to_vec();
        first.sort_unstable();
        let widest = first.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        assert!(widest <= 510 / 8 + 1, "gap {widest}");
    }

    #[test]
    fn short_lists_keep_their_order() {
        assert_eq!(preview_order(&[]), Vec::<u32>::new());
        assert_eq!(preview_order(&[7]), vec![7]);
        assert_eq!(preview_order(&[3, 9]), vec![3, 9]);
    }
}

//! Frame lists in the grammar render farms use: `0-509` (a range),
//! `0-509x10` (every 10th), `3,5-10` (a union), in any combination.
//!
//! A list comes from strangers (a job's `frames`, a requeue), so the work
//! it costs is bounded by its animation, not by its length: its parts may
//! name at most [`named_limit`] frames between them, counting a frame once
//! for each part that names it. Without that, each of a list's parts could
//! name every frame again (`0-999999,0-999999,...`): 100 such parts (900
//! bytes) took 5.8 s, so a 64 KiB requeue body of 7,000 was some seven
//! minutes of the coordinator's CPU.

/// The fewest frames a list's parts may name between them, whatever the
/// animation's length (overlapping parts of a short animation are fine).
pub const MIN_NAMED_LIMIT: u32 = 100_000;

/// The most frames a list's parts may name between them, repeats counted,
/// for an animation of `count` frames.
pub fn named_limit(count: u32) -> u32 {
    count.max(MIN_NAMED_LIMIT)
}

/// A frame list that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameListError {
    #[error("frame list {0:?}: {1}")]
    Syntax(String, String),
    #[error("frame list {list:?}: frame {frame} is past the animation's last frame {last}")]
    OutOfRange { list: String, frame: u32, last: u32 },
    #[error(
        "frame list {list:?}: its parts name more than {limit} frames between them \
         (counting a frame once for each part that names it)"
    )]
    TooLong { list: String, limit: u32 },
}

/// A sorted set of frame numbers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameList(pub Vec<u32>);

impl FrameList {
    /// Parses `list` for an animation of `count` frames (0..count).
    pub fn parse(list: &str, count: u32) -> Result<Self, FrameListError> {
        let bad = |why: &str| FrameListError::Syntax(list.to_string(), why.to_string());
        let number = |s: &str| -> Result<u32, FrameListError> {
            s.trim()
                .parse::<u32>()
                .map_err(|_| bad(&format!("{s:?} is not a frame number")))
        };
        let limit = named_limit(count);
        let mut named = 0u32;
        let mut frames = Vec::new();
        if list.trim().is_empty() {
            return Err(bad("is empty"));
        }
        for part in list.split(',') {
            let (range, step) = match part.split_once('x') {
                Some((r, s)) => (r, number(s)?),
                None => (part, 1),
            };
            if step == 0 {
                return Err(bad("a step of 0"));
            }
            let (first, last) = match range.split_once('-') {
                Some((a, b)) => (number(a)?, number(b)?),
                None => {
                    let f = number(range)?;
                    (f, f)
                }
            };
            if last < first {
                return Err(bad(&format!("range {first}-{last} runs backwards")));
            }
            let last_frame = count.saturating_sub(1);
            if last > last_frame || count == 0 {
                return Err(FrameListError::OutOfRange {
                    list: list.to_string(),
                    frame: last,
                    last: last_frame,
                });
            }
            // `last` < `count`, so at most u32::MAX frames: no overflow.
            let part = (last - first) / step + 1;
            named = named.saturating_add(part);
            if named > limit {
                return Err(FrameListError::TooLong {
                    list: list.to_string(),
                    limit,
                });
            }
            frames.extend((first..=last).step_by(step as usize));
        }
        frames.sort_unstable();
        frames.dedup();
        Ok(Self(frames))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_farm_grammar() {
        assert_eq!(FrameList::parse("0-4", 510).unwrap().0, vec![0, 1, 2, 3, 4]);
        assert_eq!(
            FrameList::parse("0-509x100", 510).unwrap().0,
            vec![0, 100, 200, 300, 400, 500]
        );
        assert_eq!(FrameList::parse("3,5-7", 510).unwrap().0, vec![3, 5, 6, 7]);
        assert_eq!(
            FrameList::parse("7,3,3-4", 510).unwrap().0,
            vec![3, 4, 7],
            "sorted, no repeats"
        );
        assert_eq!(FrameList::parse("0-509", 510).unwrap().0.len(), 510);
    }

    #[test]
    fn bad_lists_are_explained() {
        for (list, words) in [
            ("", "empty"),
            ("a-3", "not a frame number"),
            ("5-3", "backwards"),
            ("0-9x0", "step of 0"),
            ("0-510", "past the animation's last frame 509"),
            ("-1", "not a frame number"),
        ] {
            let e = FrameList::parse(list, 510).unwrap_err().to_string();
            assert!(e.contains(words), "{list:?}: {e}");
        }
    }

    #[test]
    fn the_parts_may_name_no_more_frames_than_the_limit() {
        // Overlapping parts are fine up to the limit...
        let twice = FrameList::parse("0-509,0-509x2", 510).unwrap().0;
        assert_eq!(twice.len(), 510);
        let at_limit = ["0-9999"; 10].join(",");
        assert_eq!(FrameList::parse(&at_limit, 10_000).unwrap().0.len(), 10_000);
        let past = format!("{at_limit},0");
        assert!(FrameList::parse(&past, 10_000).is_err());
        // ...and past it refused before the next part is expanded, however
        // long the list (400 parts took 12 s in the fuzzer before).
        let many = vec!["0-999999"; 400].join(",");
        let e = FrameList::parse(&many, 1_000_000).unwrap_err();
        assert_eq!(
            e,
            FrameListError::TooLong {
                list: many.clone(),
                limit: 1_000_000
            }
        );
        assert!(e.to_string().contains("more than 1000000 frames"), "{e}");
        let small = vec!["0-509"; 200].join(",");
        assert!(matches!(
            FrameList::parse(&small, 510),
            Err(FrameListError::TooLong { limit: 100_000, .. })
        ));
    }
}

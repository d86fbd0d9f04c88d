//! Frame lists in the grammar render farms use: `0-509` (a range),
//! `0-509x10` (every 10th), `3,5-10` (a union), in any combination.

use std::collections::BTreeSet;

/// A frame list that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameListError {
    #[error("frame list {0:?}: {1}")]
    Syntax(String, String),
    #[error("frame list {list:?}: frame {frame} is past the animation's last frame {last}")]
    OutOfRange { list: String, frame: u32, last: u32 },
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
        let mut frames = BTreeSet::new();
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
            frames.extend((first..=last).step_by(step as usize));
        }
        Ok(Self(frames.into_iter().collect()))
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
}

//! An error and its causes as one line.
//!
//! Failure messages go to the coordinator, which shows them to the user as
//! the reason a job failed, so they must carry the root cause ("… line 3:
//! …", "connection refused"), not just the outermost context. Many of the
//! renderer's errors already print their source in their own message; a
//! cause is appended only when the text so far does not contain it, so
//! nothing is said twice.

use std::error::Error;

/// `err`, then each cause not already in the text, joined by ": ".
pub fn full_message(err: &(dyn Error + 'static)) -> String {
    let mut message = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !text.is_empty() && !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = cause.source();
    }
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    enum Outer {
        #[error("cannot read mesh m.obj")]
        Bare(#[source] std::io::Error),
        #[error("cannot read mesh m.obj: {0}")]
        Inline(#[source] std::io::Error),
    }

    #[test]
    fn causes_are_appended_once() {
        let io = || std::io::Error::other("permission denied");
        assert_eq!(
            full_message(&Outer::Bare(io())),
            "cannot read mesh m.obj: permission denied"
        );
        assert_eq!(
            full_message(&Outer::Inline(io())),
            "cannot read mesh m.obj: permission denied"
        );
    }
}

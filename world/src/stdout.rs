//! Standard output for the command-line tools, whose reader may stop early
//! (`trainer eval --json | head -1`): a line is written or the failure handed back, never a
//! `println!` panic. [`out!`](crate::out) is the tools' `println!`; their `main` ends
//! quietly, with status 141 as after SIGPIPE, on [`StdoutError::Closed`]. Text read from
//! files goes through [`crate::terminal::terminal_safe`] before a tool prints it.
//!
//! It does not format tables: callers do.

use std::io::Write;

/// Why a line did not reach standard output.
#[derive(Debug, thiserror::Error)]
pub enum StdoutError {
    /// The reader closed the pipe (EPIPE): nothing to report.
    #[error("standard output closed")]
    Closed,
    /// Any other write failure.
    #[error("writing to standard output")]
    Write(#[source] std::io::Error),
}

impl StdoutError {
    /// Whether `e` is [`StdoutError::Closed`] (a caller checks each link of its error chain).
    pub fn is_closed(e: &(dyn std::error::Error + 'static)) -> bool {
        matches!(e.downcast_ref::<StdoutError>(), Some(StdoutError::Closed))
    }
}

/// Writes `line` and a newline to standard output.
pub fn line(line: std::fmt::Arguments<'_>) -> Result<(), StdoutError> {
    writeln!(std::io::stdout(), "{line}").map_err(|e| {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            StdoutError::Closed
        } else {
            StdoutError::Write(e)
        }
    })
}

/// `println!` that returns the failure from the enclosing function (`?`) instead of
/// panicking; see [`stdout`](crate::stdout).
#[macro_export]
macro_rules! out {
    () => {
        $crate::stdout::line(format_args!(""))?
    };
    ($($arg:tt)*) => {
        $crate::stdout::line(format_args!($($arg)*))?
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_closed_pipe_counts_as_closed() {
        let closed: Box<dyn std::error::Error> = Box::new(StdoutError::Closed);
        let other: Box<dyn std::error::Error> = Box::new(StdoutError::Write(std::io::Error::from(
            std::io::ErrorKind::WriteZero,
        )));
        let unrelated: Box<dyn std::error::Error> =
            Box::new(std::io::Error::from(std::io::ErrorKind::BrokenPipe));
        assert!(StdoutError::is_closed(closed.as_ref()));
        assert!(!StdoutError::is_closed(other.as_ref()));
        // A broken pipe elsewhere (a socket, a child's stdin) is an error to report.
        assert!(!StdoutError::is_closed(unrelated.as_ref()));
    }
}

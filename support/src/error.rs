//! Where an error happened, for the libraries whose errors carry it: [`error_context!`]
//! gives a crate's error enum (with a variant `Context { context: String, source:
//! Box<Self> }`) the `.context(…)` and `.with_context(|| …)` of anyhow, on any result whose
//! error converts into it, so the enum stays typed and its messages keep their place.

/// Defines the trait `Context` for the error type `$error` in the calling module.
#[macro_export]
macro_rules! error_context {
    ($error:ident) => {
        /// Says where an error happened: the error, inside the `Context` variant.
        pub trait Context<T> {
            /// The error, inside the `Context` variant with `context`.
            fn context(self, context: impl Into<String>) -> Result<T, $error>;
            /// The same, with the context made only on error.
            fn with_context<S: Into<String>>(
                self,
                context: impl FnOnce() -> S,
            ) -> Result<T, $error>;
        }

        impl<T, E: Into<$error>> Context<T> for std::result::Result<T, E> {
            fn context(self, context: impl Into<String>) -> Result<T, $error> {
                self.map_err(|e| $error::Context {
                    context: context.into(),
                    source: Box::new(e.into()),
                })
            }

            fn with_context<S: Into<String>>(
                self,
                context: impl FnOnce() -> S,
            ) -> Result<T, $error> {
                self.map_err(|e| $error::Context {
                    context: context().into(),
                    source: Box::new(e.into()),
                })
            }
        }
    };
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    pub enum Error {
        #[error("{0}")]
        Io(#[from] std::io::Error),
        #[error("{context}")]
        Context {
            context: String,
            #[source]
            source: Box<Error>,
        },
    }

    crate::error_context!(Error);

    #[test]
    fn a_context_is_shown_first_and_the_cause_stays_its_source() {
        let read: std::io::Result<()> = Err(std::io::Error::other("disk on fire"));
        let err = read.context("cannot read x.toml").unwrap_err();
        assert_eq!(err.to_string(), "cannot read x.toml");
        let source = std::error::Error::source(&err).unwrap();
        assert_eq!(source.to_string(), "disk on fire");
        let lazy: std::io::Result<()> = Err(std::io::Error::other("gone"));
        let err = lazy.with_context(|| format!("in {}", "y")).unwrap_err();
        assert!(matches!(&err, Error::Context { context, .. } if context == "in y"));
    }
}

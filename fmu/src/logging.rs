//! The declared log categories and which of them are switched on.
//!
//! The categories are listed in `modelDescription.xml` (`LogCategories`);
//! `fmi2Instantiate`'s `loggingOn` and `fmi2SetDebugLogging` switch them. The
//! FFI layer asks [`LogSettings::enabled`] before calling the importer's
//! logger. Errors are always reported: a call that returns `fmi2Error` or
//! `fmi2Fatal` says why, whatever the debug-logging settings.

use crate::error::FmuError;

/// A log category.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// Why a call returned an error or fatal status.
    StatusError,
    /// Every FMI call that succeeded (debug tracing).
    Calls,
}

impl Category {
    /// Every category, in `LogCategories` order.
    pub const ALL: [Self; 2] = [Self::StatusError, Self::Calls];

    /// The category's name in `modelDescription.xml`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::StatusError => "logStatusError",
            Self::Calls => "logCalls",
        }
    }

    /// What the category holds.
    pub const fn description(self) -> &'static str {
        match self {
            Self::StatusError => {
                "why a call returned fmi2Error or fmi2Fatal (fmi3Error, fmi3Fatal); always reported"
            }
            Self::Calls => "every FMI function call that succeeded",
        }
    }

    /// The category called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// Which categories reach the logger.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogSettings {
    on: bool,
    categories: u8,
}

impl LogSettings {
    /// Debug logging `on` or off, every category selected.
    pub const fn new(on: bool) -> Self {
        Self {
            on,
            categories: 0b11,
        }
    }

    /// Whether a message of `category` goes to the logger.
    pub const fn enabled(&self, category: Category) -> bool {
        matches!(category, Category::StatusError)
            || (self.on && self.categories & category.bit() != 0)
    }

    /// `fmi2SetDebugLogging`: with no categories, switches debug logging on or
    /// off for all of them; with categories, switches exactly those on (and
    /// the others off) when `on`, or those off when not.
    pub fn set(&mut self, on: bool, categories: &[&str]) -> Result<(), FmuError> {
        let mut bits = 0u8;
        for &name in categories {
            let category = Category::from_name(name).ok_or_else(|| FmuError::UnknownCategory {
                name: name.to_owned(),
            })?;
            bits |= category.bit();
        }
        if categories.is_empty() {
            *self = Self::new(on);
        } else if on {
            self.on = true;
            self.categories = bits;
        } else {
            self.categories &= !bits;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_always_reported() {
        let off = LogSettings::new(false);
        assert!(off.enabled(Category::StatusError));
        assert!(!off.enabled(Category::Calls));
        assert!(LogSettings::new(true).enabled(Category::Calls));
    }

    #[test]
    fn set_debug_logging_selects_categories() {
        let mut s = LogSettings::new(false);
        s.set(true, &["logCalls"]).unwrap();
        assert!(s.enabled(Category::Calls));
        s.set(false, &["logCalls"]).unwrap();
        assert!(!s.enabled(Category::Calls));
        s.set(true, &[]).unwrap();
        assert!(s.enabled(Category::Calls));
        s.set(false, &[]).unwrap();
        assert!(!s.enabled(Category::Calls));
        let e = s.set(true, &["logNothing"]).unwrap_err();
        assert!(e.to_string().contains("logNothing"));
    }
}

//! Enumerations a user picks by name — in a pipeline file or on the command line — with their
//! names in one place, so the library parses them without knowing the command line (`cli/`
//! turns [`Choice::ALL`] into clap's possible values).
//! Must not: depend on clap.

/// An enumeration chosen by name.
pub trait Choice: Sized + Copy + PartialEq + 'static {
    /// Every value with its name, in the order help lists them.
    const ALL: &'static [(Self, &'static str)];

    /// The value of a name (exact match), or `None`.
    fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(_, n)| *n == name).map(|(v, _)| *v)
    }

    /// The names, comma-separated (for messages).
    fn names() -> String {
        Self::ALL.iter().map(|(_, n)| *n).collect::<Vec<_>>().join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::Choice;
    use crate::kf::expm::Method;
    use crate::strips::run::AlignModel;
    use crate::strips::Resampling;

    #[test]
    fn every_name_parses_back_to_its_value_and_nothing_else_does() {
        fn round_trip<T: Choice + std::fmt::Debug>() {
            for (v, n) in T::ALL {
                assert_eq!(T::from_name(n), Some(*v), "{n}");
                assert_eq!(T::from_name(&n.to_uppercase()), None, "names are exact: {n}");
            }
            assert_eq!(T::from_name("no-such-name"), None);
        }
        round_trip::<Resampling>();
        round_trip::<AlignModel>();
        round_trip::<Method>();
        assert_eq!(Method::names(), "pade, taylor, closed-form");
        // The serde names of the reports are the same names.
        assert_eq!(serde_json::to_value(Resampling::Bilinear).unwrap(), "bilinear");
        assert_eq!(serde_json::to_value(Method::ClosedForm).unwrap(), "closed-form");
    }
}

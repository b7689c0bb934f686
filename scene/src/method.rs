//! How the blockers of a scene shadow, as `prt render --method` and `prt bench` name it.

use sh_exp::methods::ExpMethod;

/// PSF (every rigid blocker by its occlusion field; deforming blockers keep their spheres
/// and the scene's exp method) or SHEXP for every blocker by its spheres, with an exp method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Precomputed shadow fields for rigid blockers (Zhou 2005).
    Psf,
    /// SH exponentiation of sphere sets (Ren 2006) for every blocker.
    Shexp(ExpMethod),
}

impl Method {
    /// Every method with default parameters: PSF, then the exp methods OL, HYB, PS and
    /// accurate.
    pub const ALL: [Method; 5] = [
        Method::Psf,
        Method::Shexp(ExpMethod::Ol),
        Method::Shexp(ExpMethod::HYB),
        Method::Shexp(ExpMethod::PS),
        Method::Shexp(ExpMethod::Accurate),
    ];

    /// The SHEXP methods alone (what blockers that are only sphere sets can use).
    pub const SHEXP: [Method; 4] = [
        Method::Shexp(ExpMethod::Ol),
        Method::Shexp(ExpMethod::HYB),
        Method::Shexp(ExpMethod::PS),
        Method::Shexp(ExpMethod::Accurate),
    ];

    /// The name on the command line and in reports: `psf`, `ol`, `hyb`, `ps`, `accurate`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Psf => "psf",
            Method::Shexp(exp) => exp.name(),
        }
    }

    /// What the method does, for `--help`.
    pub fn about(self) -> &'static str {
        match self {
            Method::Psf => "rigid blockers by occlusion fields, deforming ones by spheres",
            Method::Shexp(ExpMethod::Ol) => "every blocker by spheres, optimal linear exp",
            Method::Shexp(ExpMethod::Hyb { .. }) => {
                "every blocker by spheres, scaling and squaring around OL"
            }
            Method::Shexp(ExpMethod::Ps { .. }) => "every blocker by spheres, product series exp",
            Method::Shexp(ExpMethod::Accurate) => {
                "every blocker by spheres, eigen-decomposition exp (CPU only)"
            }
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown method '{s}' (psf, ol, hyb, ps, accurate)"))
    }
}

#[cfg(feature = "clap")]
impl clap::ValueEnum for Method {
    fn value_variants<'a>() -> &'a [Self] {
        &Method::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.about()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
        }
        assert!("fast".parse::<Method>().unwrap_err().contains("psf, ol"));
    }
}

//! Physical model: isolator parameters, the QZS spring and the QZS dry-friction element.

pub mod asymmetric;
pub mod element;
pub mod jet;
pub mod params;

/// The accessors of what both harmonic balances ([`crate::hb::Hb1`], [`crate::mhb::Mhb`])
/// hold of the isolator and its excitation, from their fields `iso`, `z`, `c` and `d`.
macro_rules! balance_accessors {
    () => {
        pub fn isolator(&self) -> &$crate::Isolator {
            &self.iso
        }

        /// Base amplitude Z [m].
        pub fn z(&self) -> f64 {
            self.z
        }

        /// Viscous damping coefficient c [N s/m].
        pub fn c(&self) -> f64 {
            self.c
        }

        /// Slip deflection d [m] (infinite without friction).
        pub fn d(&self) -> f64 {
            self.d
        }
    };
}
pub(crate) use balance_accessors;

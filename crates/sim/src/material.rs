//! Material parameters of a hair fibre and the rod stiffnesses derived from them.

use std::f64::consts::PI;

use crate::SettingsError;

/// Which discrete rod model a settle uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// Discrete elastic rod (Bergou et al. 2008/2010).
    #[default]
    Der,
    /// Mass-spring chain (Selle et al. 2008): edge and torsion springs, directional bending.
    MassSpring,
}

impl ModelKind {
    /// The config spelling (`der`, `mass-spring`).
    pub fn label(self) -> &'static str {
        match self {
            ModelKind::Der => "der",
            ModelKind::MassSpring => "mass-spring",
        }
    }
}

/// Physical parameters of a hair fibre (SI units), a circular cross-section of radius `radius`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// Density, kg/m³. Default 1300 (keratin).
    pub density: f64,
    /// Fibre radius, m, used where the groom has no widths. Default 50e-6 (50 µm).
    pub radius: f64,
    /// Young's modulus, Pa. Default 3.5e9.
    pub youngs_modulus: f64,
    /// Shear modulus, Pa. Default 1.3e9.
    pub shear_modulus: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            density: 1300.0,
            radius: 50e-6,
            youngs_modulus: 3.5e9,
            shear_modulus: 1.3e9,
        }
    }
}

/// Stiffnesses and mass per length of a circular rod cross-section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Stretching stiffness EA = E·πr², N.
    pub stretch: f64,
    /// Bending stiffness EI = E·πr⁴/4, N·m² (isotropic: EI₁ = EI₂).
    pub bend: f64,
    /// Twisting stiffness GJ = G·πr⁴/2, N·m².
    pub twist: f64,
    /// Mass per length ρ·πr², kg/m.
    pub mass_per_length: f64,
}

impl Material {
    /// Check every field is finite and positive; the error names the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        crate::check_positive_fields!("material", self;
            density, radius, youngs_modulus, shear_modulus)
    }

    /// The section constants for radius `radius` (m).
    pub fn section(&self, radius: f64) -> Section {
        let area = PI * radius * radius;
        let r4 = radius.powi(4);
        Section {
            stretch: self.youngs_modulus * area,
            bend: self.youngs_modulus * PI * r4 / 4.0,
            twist: self.shear_modulus * PI * r4 / 2.0,
            mass_per_length: self.density * area,
        }
    }
}

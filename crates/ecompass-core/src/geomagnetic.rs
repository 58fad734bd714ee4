//! True north: the Earth's field at a position and date from the World Magnetic Model.
//!
//! Feature `wmm`. A thin layer over the [`world_magnetic_model`] crate (no_std, WMM2020 and
//! WMM2025 coefficients bundled, valid 2020-01-01 … 2029-12-31) that speaks this crate's units:
//! radians and µT. A compass measures the *magnetic* heading; the true heading is
//! `magnetic heading + declination` ([`GeomagneticField::true_heading`]).
//!
//! ```
//! use ecompass_core::geomagnetic::{magnetic_field, FieldWarning};
//! // Minsk (the source paper's city), sea level, mid-2026.
//! let field = magnetic_field(53.9, 27.57, 0.0, 2026.5).unwrap();
//! assert!(field.declination.to_degrees() > 5.0 && field.declination.to_degrees() < 10.0);
//! assert!(field.inclination.to_degrees() > 65.0 && field.inclination.to_degrees() < 72.0);
//! assert!((field.total_intensity - 51.0).abs() < 2.0); // µT
//! assert_eq!(field.warning, None);
//! // A compass reading of 350° there means a true heading of about 357°.
//! let true_heading = field.true_heading(350f32.to_radians()).to_degrees();
//! assert!(true_heading > 355.0 && true_heading < 360.0);
//! ```
use crate::conventions::{wrap_2pi, EarthField};
use crate::gating::MagneticReference;
use core::fmt;
use world_magnetic_model::time::{util::days_in_year, Date};
use world_magnetic_model::uom::si::angle::{degree, radian};
use world_magnetic_model::uom::si::f32::{Angle, Length};
use world_magnetic_model::uom::si::length::kilometer;
use world_magnetic_model::uom::si::magnetic_flux_density::microtesla;
use world_magnetic_model::{Error as WmmError, GeomagneticField as Wmm, WarningZone};

/// Where a compass cannot be trusted (WMM2025 technical report §1.8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FieldWarning {
    /// Caution zone: horizontal intensity 2 µT ≤ H < 6 µT. Compasses may be inaccurate.
    Caution,
    /// Blackout zone around the magnetic poles: H < 2 µT. Compasses are unreliable and the
    /// declination is inaccurate.
    Blackout,
}

impl FieldWarning {
    /// `"caution"` or `"blackout"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            FieldWarning::Caution => "caution",
            FieldWarning::Blackout => "blackout",
        }
    }
}

/// Why the field could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GeomagneticError {
    /// Latitude not finite or outside −90° … 90°.
    InvalidLatitude,
    /// Longitude not finite (any finite longitude is wrapped into −180° … 180°, so 240° is
    /// −120°).
    InvalidLongitude,
    /// Height not finite or outside −1 km … 850 km above the WGS 84 ellipsoid.
    HeightOutOfRange,
    /// Date not finite or outside the bundled models (2020.0 … 2030.0).
    DateOutOfRange,
}

impl fmt::Display for GeomagneticError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GeomagneticError::InvalidLatitude => "latitude must be within -90..90 degrees",
            GeomagneticError::InvalidLongitude => "longitude must be finite",
            GeomagneticError::HeightOutOfRange => "height must be within -1..850 km",
            GeomagneticError::DateOutOfRange => "date outside the World Magnetic Model (2020-2029)",
        })
    }
}

impl core::error::Error for GeomagneticError {}

/// The main geomagnetic field at one place and time, in this crate's units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeomagneticField {
    /// Declination D, rad: angle from true north to the horizontal field, positive east.
    pub declination: f32,
    /// Inclination (dip) I, rad: angle of the field below the horizontal, positive down.
    pub inclination: f32,
    /// Total intensity F, µT.
    pub total_intensity: f32,
    /// Horizontal intensity H, µT.
    pub horizontal_intensity: f32,
    /// North component X, µT.
    pub north: f32,
    /// East component Y, µT.
    pub east: f32,
    /// Down component Z, µT.
    pub down: f32,
    /// 1σ uncertainty of the declination from the WMM error model, rad (grows near the poles).
    pub declination_uncertainty: f32,
    /// Blackout or caution zone, if the position is in one.
    pub warning: Option<FieldWarning>,
}

/// The date of a decimal year (2026.5 ≈ 2 July 2026), rounded to the nearest day as the WMM
/// crate takes whole days.
fn date_of_decimal_year(decimal_year: f32) -> Result<Date, GeomagneticError> {
    if !(decimal_year.is_finite() && (2000.0..2100.0).contains(&decimal_year)) {
        return Err(GeomagneticError::DateOutOfRange);
    }
    let y = decimal_year as f64;
    let year = libm::floor(y) as i32;
    let days = days_in_year(year);
    let ordinal = (libm::floor((y - year as f64) * days as f64 + 0.5) as u16 + 1).min(days);
    Date::from_ordinal_date(year, ordinal).map_err(|_| GeomagneticError::DateOutOfRange)
}

/// The field at geodetic `latitude_deg`, `longitude_deg` (WGS 84, degrees, north and east
/// positive; any finite longitude, e.g. 240° = −120°), `height_km` above the WGS 84 ellipsoid, on the decimal year `decimal_year`
/// (e.g. 2026.5).
///
/// # Errors
/// Out-of-range or non-finite arguments ([`GeomagneticError`]).
pub fn magnetic_field(
    latitude_deg: f32,
    longitude_deg: f32,
    height_km: f32,
    decimal_year: f32,
) -> Result<GeomagneticField, GeomagneticError> {
    let date = date_of_decimal_year(decimal_year)?;
    GeomagneticField::at_date(latitude_deg, longitude_deg, height_km, date)
}

impl GeomagneticField {
    /// The field at a position (degrees, km) on a calendar `date`; see [`magnetic_field`].
    ///
    /// # Errors
    /// Out-of-range or non-finite arguments ([`GeomagneticError`]).
    pub fn at_date(
        latitude_deg: f32,
        longitude_deg: f32,
        height_km: f32,
        date: Date,
    ) -> Result<Self, GeomagneticError> {
        if !longitude_deg.is_finite() {
            return Err(GeomagneticError::InvalidLongitude);
        }
        // The model takes −180° … 180°; tables (like the official test values) use 0° … 360°.
        let longitude_deg = libm::fmodf(longitude_deg, 360.0);
        let longitude_deg = if longitude_deg > 180.0 {
            longitude_deg - 360.0
        } else if longitude_deg < -180.0 {
            longitude_deg + 360.0
        } else {
            longitude_deg
        };
        let wmm = Wmm::new(
            Length::new::<kilometer>(height_km),
            Angle::new::<degree>(latitude_deg),
            Angle::new::<degree>(longitude_deg),
            date,
        )
        .map_err(|e| match e {
            WmmError::InvalidLatitude => GeomagneticError::InvalidLatitude,
            WmmError::InvalidLongitude => GeomagneticError::InvalidLongitude,
            WmmError::HeightOutsideOfValidityRange { .. } => GeomagneticError::HeightOutOfRange,
            WmmError::DateOutsideOfValidityRange { .. } => GeomagneticError::DateOutOfRange,
        })?;
        Ok(Self {
            declination: wmm.declination().get::<radian>(),
            inclination: wmm.inclination().get::<radian>(),
            total_intensity: wmm.f().get::<microtesla>(),
            horizontal_intensity: wmm.h().get::<microtesla>(),
            north: wmm.x().get::<microtesla>(),
            east: wmm.y().get::<microtesla>(),
            down: wmm.z().get::<microtesla>(),
            declination_uncertainty: wmm.declination_uncertainty().get::<radian>(),
            warning: wmm.declination_warning().map(|w| match w {
                WarningZone::BlackoutZone => FieldWarning::Blackout,
                WarningZone::CautionZone => FieldWarning::Caution,
            }),
        })
    }

    /// True heading (rad, `[0, 2π)`) of a magnetic heading (rad): `magnetic + declination`.
    pub fn true_heading(&self, magnetic_heading: f32) -> f32 {
        wrap_2pi(magnetic_heading + self.declination)
    }

    /// The field as the simulator and the estimators describe a site.
    pub fn earth_field(&self) -> EarthField {
        EarthField {
            intensity: self.total_intensity,
            inclination: self.inclination,
            declination: self.declination,
        }
    }

    /// The reference for magnetic disturbance detection
    /// ([`crate::ecompass::ECompassSettings::magnetic_reference`]).
    pub fn magnetic_reference(&self) -> MagneticReference {
        MagneticReference::from_earth_field(&self.earth_field())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_years_map_to_days() {
        let d = date_of_decimal_year(2025.0).unwrap();
        assert_eq!((d.year(), d.ordinal()), (2025, 1));
        // 2027.5: day 182.5 of 365 rounds to ordinal 184 (182 full days elapsed + 1).
        let d = date_of_decimal_year(2027.5).unwrap();
        assert_eq!((d.year(), d.ordinal()), (2027, 184));
        // The last instant of a year stays in that year.
        let d = date_of_decimal_year(2026.9999).unwrap();
        assert_eq!((d.year(), d.ordinal()), (2026, 365));
        assert_eq!(
            date_of_decimal_year(f32::NAN),
            Err(GeomagneticError::DateOutOfRange)
        );
    }

    #[test]
    fn bad_arguments_are_typed_errors() {
        assert_eq!(
            magnetic_field(91.0, 0.0, 0.0, 2026.0),
            Err(GeomagneticError::InvalidLatitude)
        );
        assert_eq!(
            magnetic_field(0.0, f32::NAN, 0.0, 2026.0),
            Err(GeomagneticError::InvalidLongitude)
        );
        assert_eq!(
            magnetic_field(0.0, 0.0, 900.0, 2026.0),
            Err(GeomagneticError::HeightOutOfRange)
        );
        assert_eq!(
            magnetic_field(0.0, 0.0, 0.0, 2035.0),
            Err(GeomagneticError::DateOutOfRange)
        );
    }
}

//! Which chip answers at address 0x1E.
//!
//! Four of the supported chips can sit at 0x1E: the HMC5883L, the LIS3MDL (SA1 high), the
//! LIS2MDL and the LSM303AGR's magnetometer. Their identity registers differ except for the
//! last two (both read 0x40 at 0x4F: the LSM303AGR's magnetometer is an LIS2MDL die); those
//! are told apart by the LSM303AGR's accelerometer answering at 0x19 with `WHO_AM_I_A` = 0x33.
//! The probe only reads registers.
//!
//! ```
//! # use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
//! use ecompass_drivers::probe::{probe_0x1e, Chip0x1E};
//! # let mut i2c = Mock::new(&[
//! #     T::write_read(0x1E, vec![0x0A], vec![0, 0, 0]),
//! #     T::write_read(0x1E, vec![0x0F], vec![0x00]),
//! #     T::write_read(0x1E, vec![0x4F], vec![0x40]),
//! #     T::write_read(0x19, vec![0x0F], vec![0x33]),
//! # ]);
//! assert_eq!(probe_0x1e(&mut i2c)?, Some(Chip0x1E::Lsm303agr));
//! # i2c.done();
//! # Ok::<(), ecompass_drivers::Error<embedded_hal::i2c::ErrorKind>>(())
//! ```
use crate::bus::{block_on, Bus, BusError, RegisterBus, RegisterBusExt};
use crate::{hmc5883l, lis2mdl, lis3mdl, lsm303agr, Error};

/// The chips that can answer at 0x1E.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt-03", derive(defmt::Format))]
pub enum Chip0x1E {
    /// Honeywell HMC5883L (identification "H43").
    Hmc5883l,
    /// ST LIS3MDL (`WHO_AM_I` 0x3D).
    Lis3mdl,
    /// ST LIS2MDL (`WHO_AM_I` 0x40, no LSM303AGR accelerometer at 0x19).
    Lis2mdl,
    /// ST LSM303AGR (`WHO_AM_I_M` 0x40 and `WHO_AM_I_A` 0x33 at 0x19).
    Lsm303agr,
}

const ADDRESS: u8 = 0x1E;

async fn probe<B: RegisterBus>(bus: &mut B) -> Result<Option<Chip0x1E>, BusError<B>> {
    let mut id = [0u8; 3];
    bus.read_registers(ADDRESS, hmc5883l::register::ID_A, &mut id)
        .await?;
    if id == hmc5883l::register::ID_VALUE {
        return Ok(Some(Chip0x1E::Hmc5883l));
    }
    if bus
        .read_register(ADDRESS, lis3mdl::register::WHO_AM_I)
        .await?
        == lis3mdl::register::WHO_AM_I_VALUE
    {
        return Ok(Some(Chip0x1E::Lis3mdl));
    }
    if bus
        .read_register(ADDRESS, lis2mdl::register::WHO_AM_I)
        .await?
        != lis2mdl::register::WHO_AM_I_VALUE
    {
        return Ok(None);
    }
    // A NACK at 0x19 just means no LSM303AGR accelerometer there.
    let accel = bus
        .read_register(
            lsm303agr::register::ACCEL_ADDRESS,
            lsm303agr::register::WHO_AM_I_A,
        )
        .await;
    Ok(Some(match accel {
        Ok(v) if v == lsm303agr::register::WHO_AM_I_A_VALUE => Chip0x1E::Lsm303agr,
        _ => Chip0x1E::Lis2mdl,
    }))
}

/// Identifies the chip at 0x1E on a blocking bus: `Ok(None)` if something answers but is none of
/// the four; [`Error::Bus`] if nothing answers (NACK).
pub fn probe_0x1e<I: embedded_hal::i2c::I2c>(
    i2c: &mut I,
) -> Result<Option<Chip0x1E>, Error<I::Error>> {
    let mut bus: Bus<&mut I, crate::Blocking> = Bus::new(i2c);
    block_on(probe(&mut bus))
}

/// [`probe_0x1e`] on an async bus (feature `async`).
#[cfg(feature = "async")]
pub async fn probe_0x1e_async<I: embedded_hal_async::i2c::I2c>(
    i2c: &mut I,
) -> Result<Option<Chip0x1E>, Error<I::Error>> {
    let mut bus: Bus<&mut I, crate::Async> = Bus::new(i2c);
    probe(&mut bus).await
}

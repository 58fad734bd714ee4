//! Range settings shared by the InvenSense accelerometer/gyroscopes (MPU-6050, ICM-20948):
//! both chips code the accelerometer and gyroscope full scales identically (MPU-6000/6050
//! Register Map rev. 4.2 §4.4–4.5; ICM-20948 datasheet DS-000189 rev. 1.3 §14.1, §15.1).
use crate::decode::si;

/// Accelerometer full scale: `AFS_SEL` (MPU-6050, register 0x1C bits 4:3) and
/// `ACCEL_FS_SEL` (ICM-20948, bank 2 register 0x14 bits 2:1) code the same four ranges.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt-03", derive(defmt::Format))]
pub enum AccelRange {
    /// ±2 g, 16384 LSB/g.
    G2 = 0,
    /// ±4 g, 8192 LSB/g.
    #[default]
    G4 = 1,
    /// ±8 g, 4096 LSB/g.
    G8 = 2,
    /// ±16 g, 2048 LSB/g.
    G16 = 3,
}

impl AccelRange {
    /// m/s² per LSB.
    pub fn mps2_per_lsb(self) -> f32 {
        si::MPS2_PER_G / (16384u32 >> self as u32) as f32
    }
}

/// Gyroscope full scale: `FS_SEL` (MPU-6050, register 0x1B bits 4:3) and `GYRO_FS_SEL`
/// (ICM-20948, bank 2 register 0x01 bits 2:1) code the same four ranges.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt-03", derive(defmt::Format))]
pub enum GyroRange {
    /// ±250 °/s, 131 LSB/(°/s).
    Dps250 = 0,
    /// ±500 °/s, 65.5 LSB/(°/s).
    #[default]
    Dps500 = 1,
    /// ±1000 °/s, 32.8 LSB/(°/s).
    Dps1000 = 2,
    /// ±2000 °/s, 16.4 LSB/(°/s).
    Dps2000 = 3,
}

impl GyroRange {
    /// rad/s per LSB.
    pub fn radps_per_lsb(self) -> f32 {
        const LSB_PER_DPS: [f32; 4] = [131.0, 65.5, 32.8, 16.4];
        si::RADPS_PER_DPS / LSB_PER_DPS[self as usize]
    }
}

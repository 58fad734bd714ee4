//! One driver body for blocking and async buses.
//!
//! Each driver's logic is written once, as `async` code over [`RegisterBus`]. The async flavour
//! awaits it on an `embedded-hal-async` bus; the blocking flavour runs the same future on an
//! `embedded-hal` bus, where every bus call completes synchronously, so the future is ready at
//! its first poll (see `block_on`). The register decoding lives in pure functions that both
//! flavours share, and the mode is a type parameter (`Blocking` or `Async`), so both flavours
//! exist in the same build.
use core::future::Future;
use core::marker::PhantomData;
use core::pin::pin;
use core::task::{Context, Poll, Waker};

use crate::Error;

/// Marker: the driver runs on a blocking `embedded_hal::i2c::I2c`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Blocking;

/// Marker: the driver runs on an async `embedded_hal_async::i2c::I2c` (feature `async`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Async;

mod sealed {
    pub trait Sealed {}
}

/// The register access a driver needs, implemented for [`Bus`] in both modes. Sealed.
#[allow(async_fn_in_trait)]
pub trait RegisterBus: sealed::Sealed {
    /// The bus's own error.
    type Error;
    /// Writes `bytes` to the device at 7-bit `address`.
    async fn write(&mut self, address: u8, bytes: &[u8]) -> Result<(), Self::Error>;
    /// Writes `bytes`, then (repeated start) reads `buffer`.
    async fn write_read(
        &mut self,
        address: u8,
        bytes: &[u8],
        buffer: &mut [u8],
    ) -> Result<(), Self::Error>;
}

/// An I2C bus in a mode (`Blocking` or `Async`). Drivers own one; `destroy()` gives the bus back.
#[derive(Debug)]
pub struct Bus<I2C, M> {
    pub(crate) i2c: I2C,
    mode: PhantomData<M>,
}

impl<I2C, M> Bus<I2C, M> {
    pub(crate) fn new(i2c: I2C) -> Self {
        Self {
            i2c,
            mode: PhantomData,
        }
    }
}

impl<I2C, M> sealed::Sealed for Bus<I2C, M> {}

impl<I: embedded_hal::i2c::I2c> RegisterBus for Bus<I, Blocking> {
    type Error = I::Error;
    async fn write(&mut self, address: u8, bytes: &[u8]) -> Result<(), I::Error> {
        self.i2c.write(address, bytes)
    }
    async fn write_read(
        &mut self,
        address: u8,
        bytes: &[u8],
        buffer: &mut [u8],
    ) -> Result<(), I::Error> {
        self.i2c.write_read(address, bytes, buffer)
    }
}

#[cfg(feature = "async")]
impl<I: embedded_hal_async::i2c::I2c> RegisterBus for Bus<I, Async> {
    type Error = I::Error;
    async fn write(&mut self, address: u8, bytes: &[u8]) -> Result<(), I::Error> {
        self.i2c.write(address, bytes).await
    }
    async fn write_read(
        &mut self,
        address: u8,
        bytes: &[u8],
        buffer: &mut [u8],
    ) -> Result<(), I::Error> {
        self.i2c.write_read(address, bytes, buffer).await
    }
}

/// The driver error for bus `B`.
pub(crate) type BusError<B> = Error<<B as RegisterBus>::Error>;

impl<B: RegisterBus> RegisterBusExt for B {}

/// Register-level helpers on top of [`RegisterBus`], mapping bus errors into [`Error::Bus`].
pub(crate) trait RegisterBusExt: RegisterBus {
    async fn read_register(&mut self, address: u8, register: u8) -> Result<u8, BusError<Self>> {
        let mut b = [0u8];
        self.write_read(address, &[register], &mut b)
            .await
            .map_err(Error::Bus)?;
        Ok(b[0])
    }
    async fn read_registers(
        &mut self,
        address: u8,
        register: u8,
        buffer: &mut [u8],
    ) -> Result<(), BusError<Self>> {
        self.write_read(address, &[register], buffer)
            .await
            .map_err(Error::Bus)
    }
    async fn write_register(
        &mut self,
        address: u8,
        register: u8,
        value: u8,
    ) -> Result<(), BusError<Self>> {
        self.write(address, &[register, value])
            .await
            .map_err(Error::Bus)
    }
    /// Checks an identity register.
    async fn check_identity(
        &mut self,
        address: u8,
        register: u8,
        expected: u8,
    ) -> Result<(), BusError<Self>> {
        let found = self.read_register(address, register).await?;
        if found == expected {
            Ok(())
        } else {
            Err(Error::WrongDevice { found, expected })
        }
    }
}

/// Runs a driver future on the blocking bus. Every `.await` inside is a synchronous
/// `embedded-hal` call, so the future is ready at its first poll; the loop only exists so that
/// there is no panic path if that ever changed.
pub(crate) fn block_on<F: Future>(future: F) -> F::Output {
    let mut future = pin!(future);
    let mut cx = Context::from_waker(Waker::noop());
    loop {
        if let Poll::Ready(out) = future.as_mut().poll(&mut cx) {
            return out;
        }
    }
}

/// Generates the public blocking and async methods of a driver from its private async bodies.
macro_rules! dual_api {
    (
        $ty:ident;
        $(
            $(#[$attr:meta])*
            fn $name:ident(&mut self $(, $arg:ident: $argty:ty)*) -> $ret:ty = $inner:ident;
        )*
    ) => {
        impl<I2C: embedded_hal::i2c::I2c> $ty<I2C, $crate::bus::Blocking> {
            $(
                $(#[$attr])*
                pub fn $name(&mut self $(, $arg: $argty)*)
                    -> Result<$ret, $crate::Error<I2C::Error>> {
                    $crate::bus::block_on(self.$inner($($arg),*))
                }
            )*
        }
        #[cfg(feature = "async")]
        impl<I2C: embedded_hal_async::i2c::I2c> $ty<I2C, $crate::bus::Async> {
            $(
                $(#[$attr])*
                pub async fn $name(&mut self $(, $arg: $argty)*)
                    -> Result<$ret, $crate::Error<I2C::Error>> {
                    self.$inner($($arg),*).await
                }
            )*
        }
    };
}
pub(crate) use dual_api;

/// Implements a sensor trait (blocking and async) by forwarding to the driver's method.
macro_rules! impl_sensor {
    ($ty:ident, $tr:ident, $method:ident) => {
        impl<I2C: embedded_hal::i2c::I2c> $crate::traits::$tr for $ty<I2C, $crate::bus::Blocking> {
            type Error = $crate::Error<I2C::Error>;
            fn $method(&mut self) -> Result<glam::Vec3, Self::Error> {
                $ty::<I2C, $crate::bus::Blocking>::$method(self)
            }
        }
        #[cfg(feature = "async")]
        impl<I2C: embedded_hal_async::i2c::I2c> $crate::traits::asynch::$tr
            for $ty<I2C, $crate::bus::Async>
        {
            type Error = $crate::Error<I2C::Error>;
            async fn $method(&mut self) -> Result<glam::Vec3, Self::Error> {
                $ty::<I2C, $crate::bus::Async>::$method(self).await
            }
        }
    };
}
pub(crate) use impl_sensor;

/// Generates `new` (blocking) and `new_async` constructors.
macro_rules! constructors {
    ($ty:ident, ($($arg:ident: $argty:ty),*), $build:expr) => {
        impl<I2C: embedded_hal::i2c::I2c> $ty<I2C, $crate::bus::Blocking> {
            /// A driver on a blocking `embedded_hal::i2c::I2c` bus. Talks to the chip only
            /// when a method is called (start with `init`).
            pub fn new(i2c: I2C $(, $arg: $argty)*) -> Self {
                let build: fn($crate::bus::Bus<I2C, $crate::bus::Blocking> $(, $argty)*) -> Self = $build;
                build($crate::bus::Bus::new(i2c) $(, $arg)*)
            }
        }
        #[cfg(feature = "async")]
        impl<I2C: embedded_hal_async::i2c::I2c> $ty<I2C, $crate::bus::Async> {
            /// A driver on an async `embedded_hal_async::i2c::I2c` bus. Talks to the chip
            /// only when a method is called (start with `init`).
            pub fn new_async(i2c: I2C $(, $arg: $argty)*) -> Self {
                let build: fn($crate::bus::Bus<I2C, $crate::bus::Async> $(, $argty)*) -> Self = $build;
                build($crate::bus::Bus::new(i2c) $(, $arg)*)
            }
        }
    };
}
pub(crate) use constructors;

//! The reader's side of the sensor channels: the latest F/T and IMU samples, cached per
//! sensor so that a reader holding the joint state of tick `k` finds the samples of the
//! same tick (matched by `header.seq`) even after the plant published tick `k + 1`.

use crate::msg::{FtMeasure, ImuMeasure};
use crate::names::{ChannelNames, FtSensor};
use crate::service::{ft_measure, imu_measure, IpcNode, Rx};
use crate::IpcError;

/// Depth of the per-sensor cache of [`FtInputs`], in ticks.
pub const FT_CACHE_DEPTH: usize = 8;

/// The four F/T subscribers plus a small per-sensor cache, so a reader that got state
/// `seq = k` can fetch the F/T samples with `seq = k` even if the plant already
/// published those of tick `k + 1`. Allocation-free after construction.
#[derive(Debug)]
pub struct FtInputs {
    rx: [Rx<FtMeasure>; 4],
    cache: [[Option<FtMeasure>; FT_CACHE_DEPTH]; 4],
    next: [usize; 4],
}

impl FtInputs {
    /// Opens the four F/T channels and subscribes to them.
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        let sub = |s: FtSensor| ft_measure(node, names, s)?.subscriber();
        Ok(Self {
            rx: [
                sub(FtSensor::LeftFoot)?,
                sub(FtSensor::RightFoot)?,
                sub(FtSensor::LeftLeg)?,
                sub(FtSensor::RightLeg)?,
            ],
            cache: [[None; FT_CACHE_DEPTH]; 4],
            next: [0; 4],
        })
    }

    /// Moves every pending sample into the cache; returns how many arrived.
    pub fn poll(&mut self) -> Result<usize, IpcError> {
        let mut total = 0;
        for (k, rx) in self.rx.iter().enumerate() {
            let (cache, next) = (&mut self.cache[k], &mut self.next[k]);
            total += rx.for_each(|m| {
                cache[*next] = Some(*m);
                *next = (*next + 1) % FT_CACHE_DEPTH;
            })?;
        }
        Ok(total)
    }

    /// The cached sample of `sensor` with `header.seq == seq`.
    pub fn get(&self, sensor: FtSensor, seq: u64) -> Option<&FtMeasure> {
        self.cache[sensor.index()]
            .iter()
            .flatten()
            .find(|m| m.header.seq == seq)
    }

    /// The four samples with `header.seq == seq`, in [`FtSensor::ALL`] order, if all
    /// are cached.
    pub fn get_all(&self, seq: u64) -> Option<[FtMeasure; 4]> {
        Some([
            *self.get(FtSensor::LeftFoot, seq)?,
            *self.get(FtSensor::RightFoot, seq)?,
            *self.get(FtSensor::LeftLeg, seq)?,
            *self.get(FtSensor::RightLeg, seq)?,
        ])
    }

    /// The most recently received sample of `sensor`.
    pub fn latest(&self, sensor: FtSensor) -> Option<&FtMeasure> {
        let k = sensor.index();
        let last = (self.next[k] + FT_CACHE_DEPTH - 1) % FT_CACHE_DEPTH;
        self.cache[k][last].as_ref()
    }
}

/// The head-IMU subscriber plus a cache like [`FtInputs`]'s, so a reader that got state
/// `seq = k` finds the IMU sample of tick `k`. Allocation-free after construction.
#[derive(Debug)]
pub struct ImuInputs {
    rx: Rx<ImuMeasure>,
    cache: [Option<ImuMeasure>; FT_CACHE_DEPTH],
    next: usize,
    received: u64,
}

impl ImuInputs {
    /// Opens (or creates) the IMU channel and subscribes to it. A robot without an IMU
    /// simply never publishes on it.
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        Ok(Self {
            rx: imu_measure(node, names)?.subscriber()?,
            cache: [None; FT_CACHE_DEPTH],
            next: 0,
            received: 0,
        })
    }

    /// Moves every pending sample into the cache; returns how many arrived.
    pub fn poll(&mut self) -> Result<usize, IpcError> {
        let (cache, next) = (&mut self.cache, &mut self.next);
        let n = self.rx.for_each(|m| {
            cache[*next] = Some(*m);
            *next = (*next + 1) % FT_CACHE_DEPTH;
        })?;
        self.received += n as u64;
        Ok(n)
    }

    /// The cached sample with `header.seq == seq`.
    pub fn get(&self, seq: u64) -> Option<&ImuMeasure> {
        self.cache.iter().flatten().find(|m| m.header.seq == seq)
    }

    /// Samples received since construction.
    pub fn received(&self) -> u64 {
        self.received
    }
}

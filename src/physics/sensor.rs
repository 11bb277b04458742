//! The rig's sensors: what the gap sensor, the Hall sensor and the accelerometer read given
//! the physical gap, flux density and acceleration (effects `sensor_bias`, `sensor_delay` and
//! the gains and offsets). Each acts on its plant output only; the physics sees the true
//! values (outputs `gap_true`, `B_true`). Every error is off by default (gain 1, bias,
//! offset and delay 0), and then a reading is its true value.
//!
//! Readings, vertical quantities positive downward ([`crate::physics`]):
//! - gap sensor: `gap_meas(t) = k_g δ(t − τ) + b_g` with gain `k_g` [-], bias `b_g` [m] and
//!   delay `τ` [s] (`gap_sensor_gain`, `gap_sensor_bias`, `gap_sensor_delay`);
//! - Hall sensor: `B_meas = k_H B + B_off` with gain `k_H` [-] and offset `B_off` [T]
//!   (`hall_gain`, `hall_offset`);
//! - accelerometer: `a_meas = k_a a + b_a` with gain `k_a` [-] and bias `b_a` [m/s²]
//!   (`accel_gain`, `accel_bias`; seed 000 section 4.3 discusses the bias), `a` the magnet's
//!   absolute acceleration.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Gap sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GapSensor {
    /// Gain `k_g` [-] (scale-factor error; 1 = ideal).
    pub gain: f64,
    /// Bias `b` [m]: the sensor reads `b` more than `k_g` times the gap.
    pub bias: f64,
    /// Delay `τ` [s] (transport lag of the sensor and its filter).
    pub delay: f64,
}

impl Default for GapSensor {
    /// The ideal sensor: gain 1, no bias, no delay.
    fn default() -> Self {
        GapSensor { gain: 1.0, bias: 0.0, delay: 0.0 }
    }
}

impl GapSensor {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.bias.is_finite() && self.delay >= 0.0 && self.delay.is_finite()) {
            return Err(format!("gap sensor: need a finite bias and a delay >= 0 (got bias {}, delay {})", self.bias, self.delay));
        }
        positive_gain("gap_sensor_gain", self.gain)
    }

    /// The reading from the (already delayed) true gap: `k_g δ(t − τ) + b` [m].
    #[inline]
    pub fn reading(&self, delayed_gap: f64) -> f64 {
        self.gain * delayed_gap + self.bias
    }
}

/// Hall sensor (the flux density of the air gap) parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HallSensor {
    /// Gain `k_H` [-] (1 = ideal).
    pub gain: f64,
    /// Offset `B_off` [T] (0 = ideal).
    pub offset: f64,
}

impl Default for HallSensor {
    /// The ideal sensor: gain 1, no offset.
    fn default() -> Self {
        HallSensor { gain: 1.0, offset: 0.0 }
    }
}

impl HallSensor {
    pub fn validate(&self) -> Result<(), String> {
        if !self.offset.is_finite() {
            return Err(format!("hall_offset = {} T must be finite", self.offset));
        }
        positive_gain("hall_gain", self.gain)
    }

    /// The reading from the true flux density: `B_meas = k_H B + B_off` [T].
    #[inline]
    pub fn reading(&self, b_t: f64) -> f64 {
        self.gain * b_t + self.offset
    }

    /// The true flux density a reading stands for (the reading's relation inverted) [T].
    #[inline]
    pub fn true_flux(&self, reading: f64) -> f64 {
        (reading - self.offset) / self.gain
    }
}

/// Accelerometer (the magnet's absolute vertical acceleration, downward positive) parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Accelerometer {
    /// Gain `k_a` [-] (scale-factor error; 1 = ideal).
    pub gain: f64,
    /// Bias `b_a` [m/s²] (0 = ideal).
    pub bias: f64,
}

impl Default for Accelerometer {
    /// The ideal accelerometer: gain 1, no bias.
    fn default() -> Self {
        Accelerometer { gain: 1.0, bias: 0.0 }
    }
}

impl Accelerometer {
    pub fn validate(&self) -> Result<(), String> {
        if !self.bias.is_finite() {
            return Err(format!("accel_bias = {} m/s2 must be finite", self.bias));
        }
        positive_gain("accel_gain", self.gain)
    }

    /// The reading from the true acceleration: `a_meas = k_a a + b_a` [m/s²].
    #[inline]
    pub fn reading(&self, a_ms2: f64) -> f64 {
        self.gain * a_ms2 + self.bias
    }
}

/// The rig's three sensors together, as the plant reads them at every communication point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    gap: GapSensor,
    hall: HallSensor,
    accel: Accelerometer,
    /// Every gain 1, the Hall offset and the gap sensor's delay 0 (the defaults): the
    /// readings are the true values plus the biases.
    plain: bool,
}

impl Default for Sensors {
    /// The ideal sensors.
    fn default() -> Self {
        Sensors { gap: GapSensor::default(), hall: HallSensor::default(), accel: Accelerometer::default(), plain: true }
    }
}

impl Sensors {
    /// The sensors, validated.
    pub fn new(gap: GapSensor, hall: HallSensor, accel: Accelerometer) -> Result<Sensors, String> {
        gap.validate()?;
        hall.validate()?;
        accel.validate()?;
        let plain = gap.gain == 1.0 && gap.delay == 0.0 && hall.gain == 1.0 && hall.offset == 0.0 && accel.gain == 1.0;
        Ok(Sensors { gap, hall, accel, plain })
    }

    /// The gap sensor.
    #[inline(always)]
    pub fn gap(&self) -> &GapSensor {
        &self.gap
    }

    /// The Hall sensor.
    pub fn hall(&self) -> &HallSensor {
        &self.hall
    }

    /// The accelerometer.
    pub fn accel(&self) -> &Accelerometer {
        &self.accel
    }

    /// No gain, Hall offset or delay (the defaults; biases allowed): then the readings are
    /// [`Sensors::plain_readings`].
    #[inline(always)]
    pub fn is_plain(&self) -> bool {
        self.plain
    }

    /// The readings of [`Sensors::readings`] when [`Sensors::is_plain`]: `δ + b_g`, `B`,
    /// `a + b_a` (the same numbers as gain 1 times the value plus the bias).
    #[inline(always)]
    pub fn plain_readings(&self, gap: f64, b_t: f64, a_ms2: f64) -> (f64, f64, f64) {
        (gap + self.gap.bias, b_t, a_ms2 + self.accel.bias)
    }

    /// The readings `(gap_meas, B_meas, a_meas)` of [`GapSensor::reading`],
    /// [`HallSensor::reading`] and [`Accelerometer::reading`] from the delayed true gap [m],
    /// the true flux density [T] and the true acceleration [m/s²].
    #[inline]
    pub fn readings(&self, delayed_gap: f64, b_t: f64, a_ms2: f64) -> (f64, f64, f64) {
        (self.gap.reading(delayed_gap), self.hall.reading(b_t), self.accel.reading(a_ms2))
    }
}

/// A sensor gain must be finite and > 0 (a reversed or dead sensor is another fault).
fn positive_gain(name: &str, gain: f64) -> Result<(), String> {
    if gain > 0.0 && gain.is_finite() {
        Ok(())
    } else {
        Err(format!("{name} = {gain} must be finite and > 0"))
    }
}

/// A history of `(t, value)` at communication points, read back at `t − τ` by linear
/// interpolation (before the first point: the first value). Old points are dropped as time
/// goes on; the buffer grows only until it spans the delay (no allocation after that).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DelayLine {
    points: VecDeque<(f64, f64)>,
}

impl DelayLine {
    pub fn new() -> DelayLine {
        DelayLine { points: VecDeque::with_capacity(64) }
    }

    pub fn clear(&mut self) {
        self.points.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Record the value at time `t` (times must not decrease; an equal time replaces the
    /// last point) and drop the points no longer needed for reading at `t − delay`.
    pub fn push(&mut self, t: f64, value: f64, delay: f64) {
        if let Some(last) = self.points.back_mut() {
            if t <= last.0 {
                *last = (t, value);
                return;
            }
        }
        self.points.push_back((t, value));
        let t_read = t - delay;
        // Keep one point at or before t_read so interpolation has its left end.
        while self.points.len() >= 2 && self.points[1].0 <= t_read {
            self.points.pop_front();
        }
    }

    /// The value at time `t` by linear interpolation between recorded points.
    pub fn value_at(&self, t: f64) -> Option<f64> {
        let first = *self.points.front()?;
        if t <= first.0 {
            return Some(first.1);
        }
        for k in 1..self.points.len() {
            let (t1, v1) = self.points[k];
            if t <= t1 {
                let (t0, v0) = self.points[k - 1];
                return Some(v0 + (v1 - v0) * (t - t0) / (t1 - t0));
            }
        }
        self.points.back().map(|p| p.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each reading is gain × true value + offset, and the ideal sensors (the defaults)
    /// return the true value bit for bit.
    #[test]
    fn readings_are_gain_times_the_true_value_plus_the_offset() {
        let g = GapSensor { gain: 1.04, bias: 1e-4, delay: 0.0 };
        assert_eq!(g.reading(5e-3), 1.04 * 5e-3 + 1e-4);
        let h = HallSensor { gain: 0.95, offset: 3e-3 };
        assert_eq!(h.reading(0.2), 0.95 * 0.2 + 3e-3);
        let a = Accelerometer { gain: 1.1, bias: 0.05 };
        assert_eq!(a.reading(-2.0), 1.1 * -2.0 + 0.05);
        for x in [0.0, 5e-3, -0.37, 1.234567890123e-7, 9.81] {
            assert_eq!(GapSensor::default().reading(x).to_bits(), x.to_bits());
            assert_eq!(HallSensor::default().reading(x).to_bits(), x.to_bits());
            assert_eq!(Accelerometer::default().reading(x).to_bits(), x.to_bits());
        }
        for (e, name) in [
            (GapSensor { gain: 0.0, ..GapSensor::default() }.validate(), "gap_sensor_gain"),
            (HallSensor { gain: -1.0, offset: 0.0 }.validate(), "hall_gain"),
            (HallSensor { gain: 1.0, offset: f64::NAN }.validate(), "hall_offset"),
            (Accelerometer { gain: f64::INFINITY, bias: 0.0 }.validate(), "accel_gain"),
        ] {
            assert!(e.as_ref().is_err_and(|m| m.contains(name)), "{e:?} should name {name}");
        }
    }

    /// The grouped readings are the sensors' own, and the plain ones the same numbers.
    #[test]
    fn grouped_readings_are_each_sensors_reading() {
        let cases = [
            (GapSensor { bias: 2e-4, ..GapSensor::default() }, HallSensor::default(), Accelerometer { gain: 1.0, bias: -0.3 }),
            (
                GapSensor { gain: 0.97, bias: 2e-4, delay: 0.0 },
                HallSensor { gain: 1.02, offset: -4e-3 },
                Accelerometer { gain: 1.1, bias: 0.05 },
            ),
            (GapSensor::default(), HallSensor { gain: 1.0, offset: 1e-3 }, Accelerometer::default()),
        ];
        for (g, h, a) in cases {
            let s = Sensors::new(g, h, a).unwrap();
            for (d, b, acc) in [(5e-3, 0.15, 0.2), (7.9e-3, -0.01, -9.81)] {
                assert_eq!(s.readings(d, b, acc), (g.reading(d), h.reading(b), a.reading(acc)), "{s:?}");
                if s.is_plain() {
                    assert_eq!(s.plain_readings(d, b, acc), s.readings(d, b, acc));
                }
            }
        }
        assert_eq!(Sensors::default(), Sensors::new(GapSensor::default(), HallSensor::default(), Accelerometer::default()).unwrap());
        assert!(Sensors::new(GapSensor::default(), HallSensor { gain: 0.0, offset: 0.0 }, Accelerometer::default()).is_err());
    }

    #[test]
    fn delay_line_interpolates_a_ramp_and_drops_old_points() {
        let mut d = DelayLine::new();
        let tau = 2.5e-4;
        for k in 0..1000 {
            let t = k as f64 * 1e-4;
            d.push(t, 3.0 * t, tau);
            if t >= tau {
                assert!((d.value_at(t - tau).unwrap() - 3.0 * (t - tau)).abs() < 1e-12);
            } else {
                assert_eq!(d.value_at(t - tau).unwrap(), 0.0);
            }
        }
        assert!(d.points.len() <= 5, "{} points kept", d.points.len());
    }
}

//! Consumes the validated `[[emitter]]` and `[[sink]]` entries of a scene
//! and produces the particles they let in and take out: an inflow through a
//! disc or a rectangle, a lattice layer at a time, so that the volume rate
//! is area x speed; and box regions that remove the fluid entering them.

use glam::DVec3;

use crate::solids::frame_of;

/// A box region that removes every particle inside it at the end of a
/// step, counted as removed like one that left through an open side: a
/// drain, a plughole, the far end of a channel.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sink {
    /// Lower corner (m).
    pub min: DVec3,
    /// Upper corner (m), above `min` on every axis.
    pub max: DVec3,
}

impl Sink {
    /// True when `x` lies in the box (its faces included).
    #[inline]
    pub fn contains(&self, x: DVec3) -> bool {
        x.cmpge(self.min).all() && x.cmple(self.max).all()
    }
}

/// The opening an emitter lets fluid in through.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Opening {
    /// A disc of `radius` (m).
    Disc {
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle `width` x `height` (m); the height runs along `up`
    /// (made perpendicular to the normal).
    Rectangle {
        /// Side across `up` (m).
        width: f64,
        /// Side along `up` (m).
        height: f64,
        /// The direction of the height side.
        up: DVec3,
    },
}

/// An inflow: fluid crosses the opening at `center`, along the unit
/// `normal`, at `speed`, from `start` to `stop`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Emitter {
    /// Centre of the opening (m).
    pub center: DVec3,
    /// Unit direction of the flow.
    pub normal: DVec3,
    /// The opening's shape.
    pub opening: Opening,
    /// Speed of the inflow (m/s), > 0.
    pub speed: f64,
    /// When the inflow begins (s).
    pub start: f64,
    /// When it ends (s), after `start`.
    pub stop: f64,
}

impl Emitter {
    /// The points of one layer on the opening, on a square lattice of
    /// `spacing` centred on `center` (cell centres inside the opening), in
    /// a fixed order.
    pub fn layer(&self, spacing: f64) -> Vec<DVec3> {
        let (u, v) = self.axes();
        let (half_u, half_v) = match self.opening {
            Opening::Disc { radius } => (radius, radius),
            Opening::Rectangle { width, height, .. } => (0.5 * width, 0.5 * height),
        };
        let nu = (2.0 * half_u / spacing).round().max(1.0) as i64;
        let nv = (2.0 * half_v / spacing).round().max(1.0) as i64;
        let mut points = Vec::new();
        for j in 0..nv {
            for i in 0..nu {
                let a = (i as f64 + 0.5 - 0.5 * nu as f64) * spacing;
                let b = (j as f64 + 0.5 - 0.5 * nv as f64) * spacing;
                let inside = match self.opening {
                    Opening::Disc { radius } => a * a + b * b < radius * radius,
                    Opening::Rectangle { .. } => true,
                };
                if inside {
                    points.push(self.center + a * u + b * v);
                }
            }
        }
        points
    }

    /// Two unit vectors spanning the opening's plane: for a rectangle, the
    /// width's direction and `up` made perpendicular to the normal.
    fn axes(&self) -> (DVec3, DVec3) {
        match self.opening {
            Opening::Rectangle { up, .. } => {
                let v = (up - up.dot(self.normal) * self.normal).normalize();
                (v.cross(self.normal), v)
            }
            Opening::Disc { .. } => frame_of(self.normal),
        }
    }

    /// True when the inflow drives the particle at `x` at time `t`: it lies
    /// in the opening's channel, within `buffer` (m) downstream of the
    /// opening, while the inflow runs (and until its last layer has left
    /// the channel). Driven particles feel gravity alone, whatever the
    /// fluid ahead of them does, as the buffer layers of an inlet move as
    /// prescribed (Federico et al. 2012, Eur. J. Mech. B/Fluids 34:35):
    /// without that the pressure of the fluid ahead pushed the newest
    /// layers back onto the next ones (a jet at 3 m/s reached 1.23 `rho0`
    /// within 0.04 s).
    pub fn drives(&self, x: DVec3, t: f64, buffer: f64) -> bool {
        if t < self.start || t > self.stop + buffer / self.speed {
            return false;
        }
        let d = x - self.center;
        let along = d.dot(self.normal);
        if !(0.0..buffer).contains(&along) {
            return false;
        }
        let across = d - along * self.normal;
        match self.opening {
            Opening::Disc { radius } => across.length() < radius,
            Opening::Rectangle { width, height, .. } => {
                let (u, v) = self.axes();
                across.dot(u).abs() < 0.5 * width && across.dot(v).abs() < 0.5 * height
            }
        }
    }

    /// The points of a layer, counted without building it (an upper bound:
    /// the opening's bounding square of lattice cells).
    pub fn layer_bound(&self, spacing: f64) -> f64 {
        let (a, b) = match self.opening {
            Opening::Disc { radius } => (2.0 * radius, 2.0 * radius),
            Opening::Rectangle { width, height, .. } => (width, height),
        };
        (a / spacing).round().max(1.0) * (b / spacing).round().max(1.0)
    }

    /// The layers of the whole inflow, counted without the rule's loop:
    /// `(stop - start) / interval`, rounded up.
    pub fn layer_count_bound(&self, spacing: f64) -> f64 {
        ((self.stop - self.start) / self.interval(spacing)).ceil() + 1.0
    }

    /// The time between two layers (s): one spacing of travel.
    pub fn interval(&self, spacing: f64) -> f64 {
        spacing / self.speed
    }

    /// Layers let in by time `t` (s): those whose crossing time
    /// `start + k * interval` is at most `t` and before `stop`. A function
    /// of the time alone, so a resumed run lets in the same layers.
    pub fn layers_by(&self, t: f64, spacing: f64) -> u64 {
        let horizon = t.min(self.stop);
        if horizon < self.start {
            return 0;
        }
        let counted = |k: u64| {
            let c = self.crossing(k, spacing);
            c <= t && c < self.stop
        };
        // A first guess from the division, settled on the rule itself.
        let mut k = ((horizon - self.start) / self.interval(spacing)).floor() as u64 + 1;
        while k > 0 && !counted(k - 1) {
            k -= 1;
        }
        while counted(k) {
            k += 1;
        }
        k
    }

    /// When layer `k` crosses the opening (s).
    pub fn crossing(&self, k: u64, spacing: f64) -> f64 {
        self.start + k as f64 * self.interval(spacing)
    }

    /// The most particles the emitter lets in over the whole inflow.
    pub fn total(&self, spacing: f64) -> u64 {
        self.layers_by(self.stop, spacing) * self.layer(spacing).len() as u64
    }

    /// The layer's area (m^2): its points times `spacing^2`.
    pub fn area(&self, spacing: f64) -> f64 {
        self.layer(spacing).len() as f64 * spacing * spacing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc() -> Emitter {
        Emitter {
            center: DVec3::new(0.5, 1.0, 0.2),
            normal: DVec3::new(1.0, 0.0, 0.0),
            opening: Opening::Disc { radius: 0.05 },
            speed: 2.0,
            start: 0.1,
            stop: 0.6,
        }
    }

    #[test]
    fn a_layer_lies_on_the_opening_and_fills_its_area() {
        let e = disc();
        let s = 0.005;
        let layer = e.layer(s);
        for p in &layer {
            assert!((*p - e.center).dot(e.normal).abs() < 1e-12);
            assert!((*p - e.center).length() < 0.05);
        }
        let area = std::f64::consts::PI * 0.05 * 0.05;
        assert!(
            (e.area(s) / area - 1.0).abs() < 0.03,
            "{}",
            e.area(s) / area
        );
        let r = Emitter {
            opening: Opening::Rectangle {
                width: 0.1,
                height: 0.04,
                up: DVec3::Y,
            },
            ..e
        };
        assert_eq!(r.layer(0.01).len(), 40);
        assert!((r.area(0.01) - 0.004).abs() < 1e-12);
    }

    #[test]
    fn layers_are_let_in_one_spacing_of_travel_apart_from_start_to_stop() {
        let e = disc();
        let s = 0.01;
        assert_eq!(e.layers_by(0.0, s), 0);
        assert_eq!(e.layers_by(0.1, s), 1);
        assert_eq!(e.layers_by(0.1 + 0.0049, s), 1);
        assert_eq!(e.layers_by(0.1 + 0.0051, s), 2);
        // 0.5 s at 2 m/s is 100 spacings: layers 0..99 cross before stop.
        assert_eq!(e.layers_by(10.0, s), 100);
        assert_eq!(e.total(s), 100 * e.layer(s).len() as u64);
        for k in 0..100 {
            let t = e.crossing(k, s);
            assert_eq!(e.layers_by(t, s), k + 1, "layer {k} at its crossing");
        }
    }
}

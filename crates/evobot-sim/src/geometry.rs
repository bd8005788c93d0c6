//! Plane geometry for the simulated worlds: just what collision tests and
//! range sensors need.

use serde::{Deserialize, Serialize};

/// A point or vector in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vec2 {
    /// x coordinate.
    pub x: f64,
    /// y coordinate.
    pub y: f64,
}

impl Vec2 {
    /// The point `(x, y)`.
    pub const fn new(x: f64, y: f64) -> Self {
        Vec2 { x, y }
    }

    /// Distance to `other`.
    pub fn distance(self, other: Vec2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// The unit vector at angle `theta` (radians, counter-clockwise from +x).
    pub fn from_angle(theta: f64) -> Self {
        Vec2::new(theta.cos(), theta.sin())
    }

    /// `self + t * d`.
    pub fn along(self, d: Vec2, t: f64) -> Self {
        Vec2::new(self.x + t * d.x, self.y + t * d.y)
    }
}

/// An axis-aligned rectangle `[x0, x1] x [y0, y1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Lower-left corner.
    pub min: Vec2,
    /// Upper-right corner.
    pub max: Vec2,
}

impl Rect {
    /// The rectangle with corners `(x0, y0)` and `(x1, y1)`, `x0 < x1`, `y0 < y1`.
    pub const fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Rect {
            min: Vec2::new(x0, y0),
            max: Vec2::new(x1, y1),
        }
    }

    /// Whether `p` lies inside or on the boundary.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// The distance along the ray `origin + t d` (`d` a unit vector, `t >= 0`)
    /// to the rectangle's boundary, or `None` if the ray misses it. A ray
    /// starting inside hits at `t = 0`. (The slab method.)
    pub fn ray_hit(&self, origin: Vec2, d: Vec2) -> Option<f64> {
        let mut t0 = 0.0f64;
        let mut t1 = f64::INFINITY;
        for (o, dir, lo, hi) in [
            (origin.x, d.x, self.min.x, self.max.x),
            (origin.y, d.y, self.min.y, self.max.y),
        ] {
            if dir == 0.0 {
                if o < lo || o > hi {
                    return None;
                }
            } else {
                let (a, b) = ((lo - o) / dir, (hi - o) / dir);
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                t0 = t0.max(a);
                t1 = t1.min(b);
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some(t0)
    }

    /// Whether the segment from `a` to `b` touches the rectangle.
    pub fn hits_segment(&self, a: Vec2, b: Vec2) -> bool {
        let len = a.distance(b);
        if len == 0.0 {
            return self.contains(a);
        }
        let d = Vec2::new((b.x - a.x) / len, (b.y - a.y) / len);
        self.ray_hit(a, d).is_some_and(|t| t <= len)
    }
}

/// A disc.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Circle {
    /// Centre.
    pub centre: Vec2,
    /// Radius.
    pub radius: f64,
}

impl Circle {
    /// The disc of `radius` around `(x, y)`.
    pub const fn new(x: f64, y: f64, radius: f64) -> Self {
        Circle {
            centre: Vec2::new(x, y),
            radius,
        }
    }

    /// Whether `p` lies inside or on the circle.
    pub fn contains(&self, p: Vec2) -> bool {
        p.distance(self.centre) <= self.radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_and_miss() {
        let r = Rect::new(1.0, 1.0, 2.0, 2.0);
        let hit = r.ray_hit(Vec2::new(0.0, 1.5), Vec2::new(1.0, 0.0));
        assert_eq!(hit, Some(1.0));
        assert_eq!(r.ray_hit(Vec2::new(0.0, 3.0), Vec2::new(1.0, 0.0)), None);
        assert_eq!(
            r.ray_hit(Vec2::new(1.5, 1.5), Vec2::new(0.0, 1.0)),
            Some(0.0)
        );
        assert_eq!(r.ray_hit(Vec2::new(3.0, 1.5), Vec2::new(1.0, 0.0)), None);
        assert!(r.hits_segment(Vec2::new(0.0, 0.0), Vec2::new(3.0, 3.0)));
        assert!(!r.hits_segment(Vec2::new(0.0, 0.0), Vec2::new(0.9, 0.9)));
    }
}

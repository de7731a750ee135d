//! Where the other sensors looked past (`perception.map.cross_check`).
//!
//! An echo came from somewhere on its arc, and the map judges every unknown point of
//! the arc as if the echo came from there. But a point θ off the sensor's axis can only
//! have echoed from a target whose beam pattern reaches θ: the MB1000's patterns widen
//! with the target's size, from a quarter-inch dowel's to a board's (SPEC §11.1,
//! the datasheet's patterns A–D), so a target heard θ off one sensor's axis is heard
//! by any sensor that sees it at most θ off its own, at no greater range. If such a
//! sensor's current reading is longer than the point's distance from it, by the band,
//! nothing was there for it to hear: the echo did not come from that point, and the
//! point is not judged as an unknown point of the arc.
//!
//! The cone's far edge is where it matters. Off the axis an arc curls back towards the
//! platform, and its ends, in pattern D's stripe, lie beside the platform's sides and
//! corners, where no cone's free evidence ever reaches well (γ falls to 0 at the free
//! cone's edge): a wall heard squarely 0.43 m away by a corner sensor put its arc's end
//! 6 cm off the platform's side, on the path of a turn in place, while the neighbour
//! sensor that looked straight through that spot read 30 in, 0.76 m (`spin_beside_box`).
//!
//! Only the arc's unknown points are judged this way, at the time the threat is
//! judged, and only against the readings the arc itself is judged with (within
//! `perception.stale_after`). The cells' evidence is unchanged: an occupied cell stays
//! judged as occupied whatever a neighbour reads.
//!
//! What it gives up: a target that steps in between a neighbour's reading and the
//! echo's own (at most one firing cycle, 98 ms at two groups) is judged at its arc's
//! other points until the neighbour reads again; one the neighbour missed (a dropout
//! reads as nothing) likewise. And a smooth surface is heard only along its normal
//! (SPEC §11.1): one that faces the echo's sensor squarely may lie too obliquely for
//! the neighbour to hear, so the neighbour looks past it. The echo's own band still
//! raises the cells there (most surely near its axis), and those are judged as cells;
//! `perception.map.specular` keeps the neighbour's free evidence off them once they are
//! occupied. On the course this rule alone let the platform turn on beside a smooth
//! box until a rear corner met it, where the box's cells had been cleared by cones
//! that passed through it obliquely; with `specular` as well it does not (README).

use super::Placed;
use crate::config::MAX_SENSORS_IN_RING;
use nalgebra::{Point2, Vector2};

/// A current reading as a look through its cone: where from, along which axis, and how
/// far it saw nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lookout {
    from: Point2<f64>,
    axis: Vector2<f64>,
    /// The reading's range (at most the reliable range) less the band: nearer than
    /// this, nothing the sensor would hear was there.
    clear_to: f64,
}

impl Lookout {
    /// The look of a reading placed at `placed`, seeing nothing nearer than its range
    /// (at most `reliable_range`) less `band`; none if that leaves nothing.
    pub fn of(placed: &Placed, reliable_range: f64, band: f64) -> Option<Self> {
        let clear_to = placed.range_m.min(reliable_range) - band;
        (clear_to > 0.0).then(|| Self {
            from: Point2::from(placed.pose.translation.vector),
            axis: placed.pose.rotation * Vector2::x(),
            clear_to,
        })
    }

    /// Whether this look would have heard a target at `q` (odometry frame) that another
    /// sensor heard `cos_off` off its axis (the cosine) at `range`, and heard nothing:
    /// `q` lies short of its clear range, no farther from it than `range`, and at most
    /// as far off its axis.
    #[inline]
    pub fn looked_past(&self, q: Point2<f64>, cos_off: f64, range: f64) -> bool {
        let d = q - self.from;
        let dd = d.norm();
        dd < self.clear_to && dd <= range && d.dot(&self.axis) >= cos_off * dd
    }
}

/// The looks of the readings in `latest` that are current at `now_ns` (no older than
/// `stale_after_ns`), by sensor slot.
pub fn current(
    latest: &[Option<Placed>; MAX_SENSORS_IN_RING],
    now_ns: u64,
    stale_after_ns: u64,
    (reliable_range, band): (f64, f64),
) -> [Option<Lookout>; MAX_SENSORS_IN_RING] {
    latest.map(|placed| {
        placed
            .filter(|pl| now_ns.saturating_sub(pl.stamp_ns) <= stale_after_ns)
            .and_then(|pl| Lookout::of(&pl, reliable_range, band))
    })
}

/// Whether a look other than slot `own`'s in `looks` looked past `q`, heard `cos_off`
/// off its own sensor's axis at `range` ([`Lookout::looked_past`]).
pub fn any_looked_past(
    looks: &[Option<Lookout>; MAX_SENSORS_IN_RING],
    own: usize,
    q: Point2<f64>,
    cos_off: f64,
    range: f64,
) -> bool {
    looks
        .iter()
        .enumerate()
        .any(|(j, l)| j != own && l.is_some_and(|l| l.looked_past(q, cos_off, range)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry2;

    fn placed(x: f64, y: f64, heading_deg: f64, range_m: f64) -> Placed {
        Placed {
            range_m,
            stamp_ns: 0,
            pose: Isometry2::new(Vector2::new(x, y), heading_deg.to_radians()),
        }
    }

    #[test]
    fn a_look_clears_its_cone_out_to_its_range_less_the_band_at_most_as_far_off_its_axis() {
        // A sensor at the origin facing +x, reading 1 m; the band 0.1 m.
        let l = Lookout::of(&placed(0.0, 0.0, 0.0, 1.0), 4.0, 0.1).unwrap();
        let at =
            |r: f64, deg: f64| Point2::new(r * deg.to_radians().cos(), r * deg.to_radians().sin());
        let cos = |deg: f64| deg.to_radians().cos();
        // 20° off its axis, 0.5 m out: past it for an echo heard 30° off another axis,
        // not for one heard 10° off (a thin target this sensor may not hear at 20°).
        assert!(l.looked_past(at(0.5, 20.0), cos(30.0), 0.6));
        assert!(!l.looked_past(at(0.5, 20.0), cos(10.0), 0.6));
        // At its range, or within the band of it: it may have heard that very target.
        assert!(!l.looked_past(at(0.95, 0.0), cos(30.0), 2.0));
        assert!(l.looked_past(at(0.85, 0.0), cos(30.0), 2.0));
        // Farther from it than the echo's own range: a pattern narrows with range, so
        // it says nothing.
        assert!(!l.looked_past(at(0.5, 0.0), cos(30.0), 0.4));
        // Behind it, or beside it.
        assert!(!l.looked_past(at(0.5, 180.0), cos(30.0), 2.0));
        assert!(!l.looked_past(at(0.5, 89.0), cos(80.0), 2.0));
    }

    #[test]
    fn a_reading_within_the_band_of_the_sensor_or_stale_looks_past_nothing() {
        assert_eq!(Lookout::of(&placed(0.0, 0.0, 0.0, 0.1524), 4.0, 0.2), None);
        let mut latest = [None; MAX_SENSORS_IN_RING];
        latest[0] = Some(placed(0.0, 0.0, 0.0, 1.0));
        latest[1] = Some(Placed {
            stamp_ns: 1_000_000_000,
            ..placed(0.0, 0.0, 0.0, 1.0)
        });
        let looks = current(&latest, 1_200_000_000, 300_000_000, (4.0, 0.1));
        assert!(looks[0].is_none() && looks[1].is_some());
        // Its own look does not count against an echo.
        let q = Point2::new(0.5, 0.0);
        assert!(!any_looked_past(&looks, 1, q, 0.5, 1.0));
        assert!(any_looked_past(&looks, 2, q, 0.5, 1.0));
    }

    #[test]
    fn a_reading_beyond_the_reliable_range_clears_out_to_it() {
        let l = Lookout::of(&placed(0.0, 0.0, 0.0, 6.0), 4.0, 0.1).unwrap();
        assert!(l.looked_past(Point2::new(3.8, 0.0), 1.0, 5.0));
        assert!(!l.looked_past(Point2::new(3.95, 0.0), 1.0, 5.0));
    }
}

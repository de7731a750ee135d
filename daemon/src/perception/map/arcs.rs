//! The directions at which the map samples a sonar's cone, computed once per
//! configuration rather than once per reading.
//!
//! Every reading sweeps its cone in arcs of `n` points, where `n` depends only on the
//! arc's radius, and every arc of `n` points has the same directions and the same
//! angle weights γ(θ) = 1 − (θ/half-angle)². So the sines, cosines and weights, and
//! the evidence each point weighs (`free · γ`, `occupied · γ · γ`), are tabled per `n`,
//! by the very same floating-point operations that made them per reading, and the map
//! computes exactly what it computed before, bit for bit. An `n`
//! beyond the tables (a configuration with a very fine grid or a very long reliable
//! range) is computed on the spot, the same way.

/// One point of an arc that [`super::EvidenceMap::insert`] sweeps: the unit direction
/// from the sensor, by the rotation recurrence, the angle weight there, and the
/// evidence it weighs (before the range's weight).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SweepPoint {
    /// (cos θ, sin θ), θ off the beam axis.
    pub dir: (f64, f64),
    /// γ(θ) = 1 − (θ/half-angle)²; ≤ 0 at the cone's edges, which carry no evidence.
    pub gamma: f64,
    /// `free · γ`: the free evidence here.
    pub free: f64,
    /// `occupied · γ · γ`: the occupied evidence here (γ², see [`super`]).
    pub occupied: f64,
}

/// The evidence a reading adds on its axis: inside the cone before the range, and on
/// the band at the range (`perception.map.free_evidence`, `occupied_evidence`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Evidence {
    pub free: f64,
    pub occupied: f64,
}

/// The most points per arc that are tabled; beyond, arcs are computed on the spot.
/// 256 keeps the tables under 1 MB whatever the configuration (the default needs 86
/// and 169 points).
const MAX_TABLED: usize = 256;

/// The index of point 0 of the arcs of `n` ≥ 2 points in a table holding the arcs of
/// 2, 3, … points one after the other.
fn start(n: usize) -> usize {
    n * (n - 1) / 2 - 1
}

/// The angle step of an arc of `n` ≥ 2 points over the cone `[−a, a]`.
fn step(a: f64, n: usize) -> f64 {
    2.0 * a / (n - 1) as f64
}

/// Appends the arc of `n` ≥ 2 points of a cone of half-angle `a`, as the sweep takes
/// it: the direction of point k by rotating that of point k − 1 by the step, and the
/// evidence `e` weighed there.
pub(super) fn sweep_into(a: f64, n: usize, e: Evidence, out: &mut Vec<SweepPoint>) {
    let d_theta = step(a, n);
    let (s0, c0) = (-a).sin_cos();
    let (sd, cd) = d_theta.sin_cos();
    let mut dir = (c0, s0);
    for k in 0..n {
        let theta = -a + d_theta * k as f64;
        let u = theta / a;
        let gamma = 1.0 - u * u;
        out.push(SweepPoint {
            dir,
            gamma,
            free: e.free * gamma,
            occupied: e.occupied * gamma * gamma,
        });
        dir = (dir.0 * cd - dir.1 * sd, dir.0 * sd + dir.1 * cd);
    }
}

/// (sin θ, cos θ) of point `k` of an arc of `n` ≥ 2 points of a cone of half-angle
/// `a`, each taken directly (the arcs that are looked at rather than swept).
pub(super) fn direct(a: f64, n: usize, k: usize) -> (f64, f64) {
    let theta = -a + step(a, n) * k as f64;
    theta.sin_cos()
}

/// The tabled arcs of one cone (none by default).
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Arcs {
    half_angle: f64,
    /// The swept arcs of 2 ..= `sweep_max` points.
    sweep: Vec<SweepPoint>,
    sweep_max: usize,
    /// (sin θ, cos θ) of the looked-at arcs of 2 ..= `direct_max` points.
    direct: Vec<(f64, f64)>,
    direct_max: usize,
}

impl Arcs {
    /// The arcs of a cone of half-angle `a`: swept ones up to `sweep_points` points,
    /// weighing the evidence `e`, and looked-at ones up to `direct_points`, both capped
    /// at [`MAX_TABLED`].
    pub fn new(a: f64, e: Evidence, sweep_points: usize, direct_points: usize) -> Self {
        let sweep_max = sweep_points.clamp(1, MAX_TABLED);
        let direct_max = direct_points.clamp(1, MAX_TABLED);
        let mut sweep = Vec::with_capacity((sweep_max + 1) * sweep_max / 2);
        for n in 2..=sweep_max {
            sweep_into(a, n, e, &mut sweep);
        }
        let mut table = Vec::with_capacity((direct_max + 1) * direct_max / 2);
        for n in 2..=direct_max {
            table.extend((0..n).map(|k| direct(a, n, k)));
        }
        Self {
            half_angle: a,
            sweep,
            sweep_max,
            direct: table,
            direct_max,
        }
    }

    /// The swept arc of `n` ≥ 2 points, if it is tabled.
    pub fn sweep(&self, n: usize) -> Option<&[SweepPoint]> {
        (2..=self.sweep_max)
            .contains(&n)
            .then(|| &self.sweep[start(n)..start(n) + n])
    }

    /// The swept arc of `n` ≥ 2 points: the tabled one, or one computed on the spot
    /// into `spare`, weighing `e` (the evidence the tables weigh).
    pub fn sweep_or<'a>(
        &'a self,
        n: usize,
        e: Evidence,
        spare: &'a mut Vec<SweepPoint>,
    ) -> &'a [SweepPoint] {
        match self.sweep(n) {
            Some(arc) => arc,
            None => {
                spare.clear();
                sweep_into(self.half_angle, n, e, spare);
                &spare[..]
            }
        }
    }

    /// (sin θ, cos θ) of point `k` < `n` of the looked-at arc of `n` ≥ 2 points.
    pub fn direct(&self, n: usize, k: usize) -> (f64, f64) {
        if (2..=self.direct_max).contains(&n) {
            self.direct[start(n) + k]
        } else {
            direct(self.half_angle, n, k)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const E: Evidence = Evidence {
        free: -0.6,
        occupied: 1.2,
    };

    #[test]
    fn tabled_arcs_are_the_arcs_computed_on_the_spot_bit_for_bit() {
        let a = 30f64.to_radians();
        let arcs = Arcs::new(a, E, 90, 170);
        for n in 2..=90 {
            let mut spot = Vec::new();
            sweep_into(a, n, E, &mut spot);
            assert_eq!(arcs.sweep(n).unwrap(), &spot[..], "n {n}");
        }
        assert!(arcs.sweep(91).is_none() && arcs.sweep(1).is_none());
        for n in 2..=200 {
            for k in 0..n {
                let (s, c) = arcs.direct(n, k);
                let (s0, c0) = direct(a, n, k);
                assert_eq!((s.to_bits(), c.to_bits()), (s0.to_bits(), c0.to_bits()));
            }
        }
    }

    #[test]
    fn an_arc_spans_the_cone_and_weighs_its_edges_nothing() {
        let a = 0.4;
        let mut arc = Vec::new();
        sweep_into(a, 9, E, &mut arc);
        assert_eq!(arc.len(), 9);
        assert_eq!(arc[0].gamma, 0.0);
        assert!(arc[8].gamma.abs() < 1e-12);
        assert!((arc[4].gamma - 1.0).abs() < 1e-12);
        assert!((arc[4].dir.0 - 1.0).abs() < 1e-12 && arc[4].dir.1.abs() < 1e-12);
        assert!((arc[8].dir.1 - a.sin()).abs() < 1e-12);
    }

    #[test]
    fn the_tables_are_capped() {
        let arcs = Arcs::new(1.0, E, 10_000, 10_000);
        assert!(arcs.sweep(MAX_TABLED).is_some());
        assert!(arcs.sweep(MAX_TABLED + 1).is_none());
        let (s, c) = arcs.direct(MAX_TABLED + 7, 3);
        let (s0, c0) = direct(1.0, MAX_TABLED + 7, 3);
        assert_eq!((s, c), (s0, c0));
    }
}

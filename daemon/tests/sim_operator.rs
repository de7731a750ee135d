//! The virtual operator: it drives each kind of leg, keeps within the base's limits,
//! eases off in proportion to the force it felt a reaction time ago, and stops at the
//! end of its course.

use hapticd::collision::Twist;
use hapticd::config::Config;
use hapticd::sim::Simulator;
use hapticd::sim::operator::Operator;
use hapticd::sim::scenario::{Leg, Scenario};
use hapticd::sim::world::World;
use ipc_types::force::ForceSample;
use nalgebra::{Isometry2, Point2};

const MS: u64 = 1_000_000;

fn scenario(course: Vec<Leg>) -> Scenario {
    Scenario::from_parts("op", Isometry2::identity(), World::default(), course, 60.0)
}

fn force(n: f32) -> ForceSample {
    ForceSample {
        magnitude_n: n,
        ..ForceSample::default()
    }
}

/// Drives `scenario` with the force `felt(t_ms)` for at most `ms` ms; returns the
/// commands and the simulator.
fn drive(
    scenario: &Scenario,
    config: &Config,
    ms: u64,
    felt: impl Fn(u64) -> f32,
) -> (Vec<Twist>, Simulator, Operator) {
    let mut sim = Simulator::new(scenario, config).unwrap();
    let mut op = Operator::new(scenario, config);
    let mut out = Vec::new();
    for t in 0..ms {
        let cmd = op.command(sim.time_ns(), &sim.pose(), &force(felt(t)));
        out.push(cmd);
        sim.step(MS, cmd);
    }
    (out, sim, op)
}

#[test]
fn it_drives_forwards_backwards_spins_and_plays_twists() {
    let config = Config::default();
    let s = scenario(vec![
        Leg::Drive(Point2::new(2.0, 0.0)),
        Leg::Spin(std::f64::consts::PI),
        Leg::Reverse(Point2::new(3.0, 0.0)),
        Leg::Twist {
            twist: Twist::new(0.2, 0.0, 0.3),
            seconds: 2.0,
        },
    ]);
    let (cmds, sim, op) = drive(&s, &config, 40_000, |_| 0.0);
    assert!(op.done());
    // Cruise forwards, then a pure turn, then backwards, then the scripted twist.
    let cruise = config.sim.speed;
    assert!(
        cmds.iter()
            .any(|c| (c.vx - cruise).abs() < 1e-9 && c.wz.abs() < 1e-6)
    );
    assert!(cmds.iter().any(|c| c.vx == 0.0 && c.wz > 0.5));
    assert!(cmds.iter().any(|c| c.vx < -0.4));
    assert!(
        cmds.iter()
            .any(|c| (c.vx - 0.2).abs() < 1e-9 && (c.wz - 0.3).abs() < 1e-9)
    );
    // The spin turned the platform round, so backing to x = 3 moved it on along +x.
    let p = sim.pose();
    let after_reverse = Point2::new(3.0, 0.0);
    assert!(
        (p.translation.vector.x - after_reverse.x).abs() < 0.7,
        "{p}"
    );
    // At rest at the end.
    assert_eq!(*cmds.last().unwrap(), Twist::default());
    // Never past the wheels' limit, never a step faster than the hand allows.
    let wb = 0.439;
    for w in cmds.windows(2) {
        let c = w[1];
        assert!(
            c.vx.abs() + c.vy.abs() + wb * c.wz.abs() <= 0.8294 + 1e-9,
            "{c:?}"
        );
        assert!((c.vx - w[0].vx).abs() <= config.sim.operator_accel * 1e-3 + 1e-12);
        assert!((c.wz - w[0].wz).abs() <= 2.0 * config.sim.operator_accel * 1e-3 + 1e-12);
    }
}

#[test]
fn it_eases_off_in_proportion_to_the_force() {
    let config = Config::default();
    let g = config.sim.operator_gain;
    let s = scenario(vec![Leg::Drive(Point2::new(50.0, 0.0))]);
    for f in [0.0f32, 1.0, 2.5, 4.0, 5.0, 7.0] {
        let (cmds, _, _) = drive(&s, &config, 3000, |_| f);
        let v = cmds.last().unwrap().vx;
        let expect = config.sim.speed * (1.0 - g * f64::from(f)).max(0.0);
        assert!((v - expect).abs() < 1e-9, "F = {f}: {v} vs {expect}");
    }
}

#[test]
fn it_reacts_after_its_reaction_time() {
    let mut config = Config::default();
    config.sim.operator_delay = 0.2;
    let s = scenario(vec![Leg::Drive(Point2::new(50.0, 0.0))]);
    // Cruising from 1 s; a 4 N push from 2.000 s on.
    let (cmds, _, op) = drive(&s, &config, 3000, |t| if t >= 2000 { 4.0 } else { 0.0 });
    let cruise = config.sim.speed;
    assert!((cmds[2199].vx - cruise).abs() < 1e-12, "{:?}", cmds[2199]);
    assert!(cmds[2201].vx < cruise);
    let eased = cruise * (1.0 - config.sim.operator_gain * 4.0);
    assert!((cmds[2999].vx - eased).abs() < 1e-9);
    assert!((op.felt_n() - 4.0).abs() < 1e-6);
}

#[test]
fn it_stops_when_time_is_up() {
    let config = Config::default();
    let mut s = scenario(vec![Leg::Drive(Point2::new(50.0, 0.0))]);
    s.time_limit_s = 2.0;
    let (cmds, sim, op) = drive(&s, &config, 4000, |_| 0.0);
    assert!(!op.done());
    assert_eq!(*cmds.last().unwrap(), Twist::default());
    // 1 m/s² down from 0.5 m/s: stopped within half a second of the limit.
    assert!(cmds[2501..].iter().all(|c| c.vx.abs() < 1e-12));
    // Half a second up to speed, 1.5 s at 0.5 m/s, half a second down: 1 m.
    assert!(
        (sim.pose().translation.x - 1.0).abs() < 0.01,
        "{}",
        sim.pose()
    );
}

#[test]
fn it_turns_to_a_waypoint_behind_it_before_driving() {
    let config = Config::default();
    let s = scenario(vec![Leg::Drive(Point2::new(-2.0, 0.5))]);
    let (cmds, sim, op) = drive(&s, &config, 20_000, |_| 0.0);
    assert!(op.done());
    assert!(cmds[..500].iter().all(|c| c.vx == 0.0));
    assert!((sim.pose().translation.vector - nalgebra::Vector2::new(-2.0, 0.5)).norm() < 0.15);
}

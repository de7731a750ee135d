//! Inputs that must never reach the hand wrongly (issue 11): absurd twists are
//! refused and flagged, configuration reloads wait for a whole file, numbers on the
//! command line are validated, and the tools exit when they should.

mod support;

use ipc_types::force::flags;
use std::time::Duration;
use support::daemon::{Rig, SPEED, flags_of, magnitude, pushing};

/// Item 8: with `--vx 9e307` for 2.5 s and then a sane twist again, the force stayed
/// at 0 N with NO_THREAT until a restart. Now the absurd twist is refused, counted and
/// flagged FAULT, and the force comes back with the sane twist.
#[test]
fn an_absurd_twist_is_refused_flagged_and_does_not_poison_the_dead_reckoning() {
    let rig = Rig::start("twist", "", &[]);
    let listener = rig.listener(0.05);
    listener.until("pushing back", pushing);
    for (vx, wz) in [(9e307, 0.0), (f64::NAN, 0.0), (0.3, f64::INFINITY)] {
        rig.twist.set(vx, 0.0, wz);
        let faulted = listener.until("flagged FAULT", |v| flags_of(v) & flags::FAULT != 0);
        let v = faulted.last().unwrap();
        assert!(magnitude(v).is_finite(), "{v}");
        // Let it last, as in the report (2.5 s), so dead reckoning would have run on it.
        std::thread::sleep(Duration::from_millis(2500));
        rig.twist.set(SPEED, 0.0, 0.0);
        // The samples of the refusal are still queued; then the fault clears, and the
        // force is what it was before.
        listener.until("without FAULT", |v| flags_of(v) & flags::FAULT == 0);
        listener.until("pushing back again", pushing);
    }
    let line = rig.daemon.log.wait_for("a report counting refusals", |l| {
        l.contains("stats #") && !l.contains("twists_refused=0")
    });
    assert!(line.contains("twists_refused="), "{line}");
    rig.daemon
        .log
        .seen
        .lock()
        .unwrap()
        .iter()
        .find(|l| l.contains("twist refused"))
        .expect("the refusal is logged");
}

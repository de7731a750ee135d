//! How long publishing one ForceSample takes, split into loan and write + send, in a
//! tight loop and at 1 kHz (caches cold between sends, as in the daemon's loop).
//!
//! `cargo run -p hapticd --release --example publish_cost`
use hapticd::ipc::{Ipc, receive_newest};
use hapticd::time::monotonic_ns;
use ipc_types::force::ForceSample;

fn main() {
    let domain = format!("pubcost{}", std::process::id());
    let ipc = Ipc::open("pubcost", &domain, "pubcost").expect("node");
    let publisher = ipc.force_publisher().expect("publisher");
    let sub = ipc.force_subscriber().expect("subscriber");
    for (name, pause_ns) in [("tight loop", 0u64), ("1 kHz", 1_000_000)] {
        let n = if pause_ns == 0 { 100_000 } else { 3_000 };
        let (mut loan, mut send) = (Vec::new(), Vec::new());
        let mut deadline = monotonic_ns();
        for k in 0..n {
            if pause_ns > 0 {
                deadline += pause_ns;
                hapticd::rt::sleep_until(deadline);
            }
            let t0 = monotonic_ns();
            let sample = publisher.loan_uninit().expect("loan");
            let t1 = monotonic_ns();
            sample
                .write_payload(ForceSample {
                    seq: k,
                    ..ForceSample::default()
                })
                .send()
                .expect("send");
            let t2 = monotonic_ns();
            loan.push(t1 - t0);
            send.push(t2 - t1);
            let _ = receive_newest(&sub);
        }
        for (what, v) in [("loan", &mut loan), ("write+send", &mut send)] {
            v.sort_unstable();
            let q = |p: f64| v[((v.len() - 1) as f64 * p) as usize];
            println!("{name}: {what} p50 {} ns p99 {} ns", q(0.5), q(0.99));
        }
    }
}

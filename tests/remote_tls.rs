//! Issue 12 §3, security: with `[remote.tls]` both sides speak mutual TLS. A throwaway
//! CA (rcgen) signs the robot's and the operator's certificates; a second CA signs an
//! impostor's. The test proves three things at once, with the three operators and the
//! robot running side by side:
//! - a peer without a valid certificate (the impostor, and a plain-TCP peer) gets no
//!   data: its loop never sees a fresh link, it never logs a snapshot;
//! - that peer cannot command the robot: its command never appears on the robot's
//!   `<prefix>/command`;
//! - the rightful pair works: snapshots to the operator, its command to the robot.

mod support;

use rcgen::{
    BasicConstraints, CertificateParams, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use std::path::Path;
use std::time::Duration;
use support::daemon::Scene;
use support::remote::{CommandSource, command_watch, config, force_watch, free_port, stale_link};

const PATIENCE: Duration = Duration::from_secs(30);

/// A CA: its certificate's PEM and the issuer that signs with it.
fn ca(name: &str) -> (String, Issuer<'static, KeyPair>) {
    let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
    params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    params
        .distinguished_name
        .push(rcgen::DnType::CommonName, name);
    params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let key = KeyPair::generate().unwrap();
    let cert = params.self_signed(&key).unwrap();
    (cert.pem(), Issuer::new(params, key))
}

/// A certificate for 127.0.0.1 and localhost signed by `issuer`, usable as both TLS
/// server and client (Zenoh's peers are both); writes `<name>.pem` and `<name>.key`.
fn leaf(dir: &Path, name: &str, issuer: &Issuer<'static, KeyPair>) {
    let mut params =
        CertificateParams::new(vec!["127.0.0.1".to_owned(), "localhost".to_owned()]).unwrap();
    params
        .distinguished_name
        .push(rcgen::DnType::CommonName, name);
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    let key = KeyPair::generate().unwrap();
    let cert = params.signed_by(&key, issuer).unwrap();
    std::fs::write(dir.join(format!("{name}.pem")), cert.pem()).unwrap();
    std::fs::write(dir.join(format!("{name}.key")), key.serialize_pem()).unwrap();
}

fn tls_table(dir: &Path, name: &str) -> String {
    format!(
        "[remote.tls]\nca = \"{}\"\ncert = \"{}\"\nkey = \"{}\"\n",
        dir.join("ca.pem").display(),
        dir.join(format!("{name}.pem")).display(),
        dir.join(format!("{name}.key")).display()
    )
}

#[test]
fn only_the_rightful_pair_links_over_mutual_tls() {
    let (robot, operator, impostor, plain) = (
        Scene::new("trob"),
        Scene::new("top"),
        Scene::new("timp"),
        Scene::new("tpla"),
    );
    let dir = &robot.dir;
    let (ca_pem, issuer) = ca("hapticd test CA");
    std::fs::write(dir.join("ca.pem"), &ca_pem).unwrap();
    leaf(dir, "robot", &issuer);
    leaf(dir, "operator", &issuer);
    // The impostor trusts the right CA (its certificate is public) but holds a
    // certificate of its own CA.
    let (_, rogue) = ca("not the hapticd CA");
    leaf(dir, "impostor", &rogue);

    let port = free_port();
    let key = format!("{}/link", robot.domain);
    let side = |scene: &Scene, name: &str, role: &str, endpoint: &str, tls: &str| {
        let ends = if role == "robot" { "listen" } else { "connect" };
        config(
            scene,
            name,
            &format!("role = \"{role}\"\n{ends} = [\"{endpoint}\"]\nkey_prefix = \"{key}\"\n{tls}"),
            "",
        )
    };
    let tls_end = format!("tls/127.0.0.1:{port}");
    let robot_daemon = robot.daemon(
        &side(&robot, "robot", "robot", &tls_end, &tls_table(dir, "robot")),
        &[],
    );
    robot_daemon
        .log
        .wait_for("the robot's link", |l| l.contains("remote: robot on"));
    let impostor_daemon = impostor.daemon(
        &side(
            &impostor,
            "impostor",
            "operator",
            &tls_end,
            &tls_table(dir, "impostor"),
        ),
        &[],
    );
    let plain_daemon = plain.daemon(
        &side(
            &plain,
            "plain",
            "operator",
            &format!("tcp/127.0.0.1:{port}"),
            "",
        ),
        &[],
    );
    let impostor_forces = force_watch(&impostor.prefix, &impostor.domain);
    let plain_forces = force_watch(&plain.prefix, &plain.domain);
    let _impostor_handle = CommandSource::start(&impostor.prefix, &impostor.domain, 0.9);
    let _plain_handle = CommandSource::start(&plain.prefix, &plain.domain, 0.8);
    let at_robot = command_watch(&robot.prefix, &robot.domain);

    // The rightful operator.
    let operator_daemon = operator.daemon(
        &side(
            &operator,
            "operator",
            "operator",
            &tls_end,
            &tls_table(dir, "operator"),
        ),
        &[],
    );
    operator_daemon.log.wait_for("the snapshots", |l| {
        l.contains("remote: snapshots from the robot")
    });
    let forces = force_watch(&operator.prefix, &operator.domain);
    let _handle = CommandSource::start(&operator.prefix, &operator.domain, 0.3);
    forces.until("a fresh link at the rightful operator", PATIENCE, |s| {
        s.iter()
            .filter(|s| !stale_link(s) && s.range_seq > 0)
            .count()
            > 500
    });
    at_robot.until("the rightful command at the robot", PATIENCE, |c| {
        c.iter().filter(|c| (c.vx_mps - 0.3).abs() < 1e-9).count() > 100
    });

    // Meanwhile, for all that time, the others got nothing and commanded nothing.
    let commands = at_robot.all();
    assert!(
        commands
            .iter()
            .all(|c| (c.vx_mps - 0.3).abs() < 1e-9 || c.vx_mps == 0.0),
        "a command that is not the rightful operator's reached the robot"
    );
    for (who, watch) in [("impostor", &impostor_forces), ("plain", &plain_forces)] {
        // Its loop has run for as long as the rightful link's took (the watches started
        // later than the daemons, and a loaded machine starts them later still).
        let samples = watch.until(&format!("{who}'s loop running"), PATIENCE, |s| {
            s.len() > 500
        });
        assert!(samples.len() > 500, "{who}'s loop runs: {}", samples.len());
        assert!(
            samples.iter().all(stale_link),
            "{who} saw a fresh link: it got data"
        );
    }
    for (who, daemon) in [("impostor", &impostor_daemon), ("plain", &plain_daemon)] {
        while let Some(l) = daemon.log.next(Duration::from_millis(50)) {
            assert!(
                !l.contains("remote: snapshots from the robot")
                    && !l.contains("remote: clock synchronised"),
                "{who}: {l}"
            );
        }
    }
}

//! The ROS 2 thread: hapticd's data out to ROS 2, and a ROS 2 twist in.
//!
//! Out, each at its own pace:
//! - one `Range` per sonar per range frame (the frames are handed over by the
//!   perception thread);
//! - the force as `WrenchStamped` at `ros2.force_rate`, read off `<prefix>/force`
//!   (nothing is added to the 1 kHz tick);
//! - the obstacles as `PointCloud2` and the evidence map as `OccupancyGrid`, each new
//!   one read off `<prefix>/obstacles` and `<prefix>/map`;
//! - the operator's command (`<prefix>/command`) as `Twist`, each new one as it comes
//!   (woken by the command's event service, at the operator's `command_hz`, not at
//!   `force_rate`), while it is fresh and within `source.twist_limit`, and one zero
//!   twist when it goes stale, so the base stops rather than coasting;
//! - the sonar frames on `/tf_static`, once, transient local.
//!
//! In, with `source.twist = "ros2"`: the twist of `ros2.twist_type` is handed on to
//! `<prefix>/twist` (with its notification), where the twist thread gates it and the
//! loop judges its age exactly as for an iceoryx2 base controller.
//!
//! The thread signals the start barrier once its iceoryx2 ports are open; the zenoh
//! session comes after, retried every second while no router answers, so ROS 2 never
//! holds up the haptic loop.

use super::convert::{self, RangeModel};
use super::msgs::{
    Message, OccupancyGrid, Odometry, PointCloud2, Range, TfMessage, Time, Twist, TwistStamped,
    WrenchStamped,
};
use super::node::{Node, Publisher, Ros2Error, Subscription};
use crate::collision::Twist as PlanarTwist;
use crate::config::{Config, TwistSource, TwistType};
use crate::ingest::twist::TwistLimits;
use crate::ipc::{Ipc, IpcError, Sub, TwistOut, receive_newest};
use crate::run::start_gate::Ready;
use crate::telemetry::Counters;
use crate::time::monotonic_ns;
use crossbeam_channel::{Receiver, Sender, select};
use ipc_types::twist::TwistSample;
use ipc_types::wire::RangeFrame;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long to wait between attempts to open the session.
const RETRY: Duration = Duration::from_secs(1);
/// Longest sleep, so a shutdown is noticed.
const IDLE: Duration = Duration::from_millis(100);
/// Longest wait of the command forwarder for a notification before it looks anyway
/// (a publisher that does not notify is found within it).
const COMMAND_FALLBACK: Duration = Duration::from_millis(10);

/// Everything the thread needs, moved into it.
pub struct Ros2Thread {
    /// The configuration at start (`[ros2]`, `[ipc]`, the platform, the sonar).
    pub config: Config,
    /// Range frames, from the perception thread.
    pub frames: Receiver<RangeFrame>,
    /// The daemon's counters (`publish_failures`).
    pub counters: Arc<Counters>,
    /// Set to stop.
    pub shutdown: Arc<AtomicBool>,
    /// Signalled once the iceoryx2 ports are open.
    pub ready: Ready,
}

/// The iceoryx2 services read at `ros2.force_rate`.
struct Inputs {
    forces: Sub<ipc_types::force::ForceSample>,
    obstacles: Sub<ipc_types::obstacles::ObstacleSet>,
    maps: Sub<ipc_types::map::MapSample>,
}

/// The publishers of the node; a topic whose name is empty has none.
struct Outputs {
    sonars: Vec<(u8, Publisher<Range>)>,
    force: Option<Publisher<WrenchStamped>>,
    points: Option<Publisher<PointCloud2>>,
    map: Option<Publisher<OccupancyGrid>>,
    command: Option<Publisher<Twist>>,
    tf_static: Option<Publisher<TfMessage>>,
}

fn optional<M: Message>(
    node: &mut Node,
    topic: &str,
    qos: &crate::config::TopicQos,
) -> Result<Option<Publisher<M>>, Ros2Error> {
    if topic.is_empty() {
        Ok(None)
    } else {
        node.publisher(topic, qos).map(Some)
    }
}

impl Outputs {
    fn declare(node: &mut Node, config: &Config) -> Result<Self, Ros2Error> {
        let r = &config.ros2;
        let mut sonars = Vec::new();
        if !r.sonar_topic.is_empty() {
            for s in &config.platform.sensors {
                let topic = r.sonar_topic.replace("{id}", &s.id.to_string());
                sonars.push((s.id, node.publisher(&topic, &r.qos.sonar)?));
            }
        }
        Ok(Self {
            sonars,
            force: optional(node, &r.force_topic, &r.qos.force)?,
            points: optional(node, &r.points_topic, &r.qos.points)?,
            map: optional(node, &r.map_topic, &r.qos.map)?,
            command: optional(node, &r.command_topic, &r.qos.command)?,
            tf_static: optional(node, &r.tf_static_topic, &r.qos.tf_static)?,
        })
    }
}

/// The twist subscription of `ros2.twist_type`; each twist goes to `to`.
fn subscribe_twist(
    node: &mut Node,
    config: &Config,
    to: Sender<TwistSample>,
) -> Result<Subscription, Ros2Error> {
    let r = &config.ros2;
    // Logged once per run of bad samples, not per sample.
    let bad = Arc::new(AtomicBool::new(false));
    let take = move |t: Result<TwistSample, super::cdr::CdrError>| match t {
        Ok(t) => {
            if bad.swap(false, Ordering::Relaxed) {
                tracing::info!("ROS 2 twists decode again");
            }
            // The newest matters; when the thread is behind, one is dropped.
            let _ = to.try_send(t);
        }
        Err(e) => {
            if !bad.swap(true, Ordering::Relaxed) {
                tracing::warn!("a ROS 2 twist does not decode: {e}");
            }
        }
    };
    match r.twist_type {
        TwistType::Twist => {
            node.subscription::<Twist>(&r.cmd_vel_topic, &r.qos.cmd_vel, move |m| {
                take(m.map(|t| convert::twist_sample(&t, monotonic_ns())))
            })
        }
        TwistType::TwistStamped => node.subscription::<TwistStamped>(
            &r.twist_stamped_topic,
            &r.qos.twist_stamped,
            move |m| take(m.map(|t| convert::twist_stamped_sample(&t, monotonic_ns()))),
        ),
        TwistType::Odometry => {
            node.subscription::<Odometry>(&r.odom_topic, &r.qos.odom, move |m| {
                take(m.map(|o| convert::odometry_sample(&o, monotonic_ns())))
            })
        }
    }
}

/// Hands each new `<prefix>/command` sample to `to` as it comes, woken by the event
/// service beside it; until `stop` or `shutdown`. Its own iceoryx2 node, as the ports
/// stay on the thread that opened them.
fn forward_commands(
    config: &Config,
    to: &Sender<TwistSample>,
    stop: &AtomicBool,
    shutdown: &AtomicBool,
) -> Result<(), IpcError> {
    let ipc = Ipc::open(
        &config.ipc.prefix,
        &config.ipc.domain,
        "hapticd-ros2-command",
    )?;
    let input = ipc.command_in()?;
    while !stop.load(Ordering::Relaxed) && !shutdown.load(Ordering::Relaxed) {
        if let (Some(c), _) = input.wait(COMMAND_FALLBACK)?
            && let Err(crossbeam_channel::TrySendError::Disconnected(_)) = to.try_send(c)
        {
            break;
        }
    }
    Ok(())
}

impl Ros2Thread {
    fn publish<M: Message>(&self, p: &mut Publisher<M>, m: &M) {
        if let Err(e) = p.publish(m) {
            Counters::bump(&self.counters.publish_failures);
            tracing::debug!("{e}");
        }
    }

    /// Opens the session, retrying every [`RETRY`]; `None` on shutdown.
    fn open_node(&self) -> Option<Node> {
        let mut warned = false;
        loop {
            match Node::open(&self.config.ros2) {
                Ok(node) => {
                    tracing::info!(
                        "ROS 2: node {} in domain {} on zenoh session {}",
                        self.config.ros2.node_name,
                        self.config.ros2.domain_id,
                        node.zid()
                    );
                    return Some(node);
                }
                Err(e) => {
                    if !warned {
                        tracing::warn!("ROS 2: {e}; retrying every {RETRY:?}");
                        warned = true;
                    }
                }
            }
            let until = std::time::Instant::now() + RETRY;
            while std::time::Instant::now() < until {
                if self.shutdown.load(Ordering::Relaxed) {
                    return None;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }

    /// Runs until shutdown.
    pub fn run(mut self) -> Result<(), Ros2Error> {
        let c = &self.config;
        let ipc = Ipc::open(&c.ipc.prefix, &c.ipc.domain, "hapticd-ros2")?;
        let inputs = Inputs {
            forces: ipc.force_subscriber()?,
            obstacles: ipc.obstacles_subscriber()?,
            maps: ipc.map_subscriber()?,
        };
        let twist_out = if c.source.twist == TwistSource::Ros2 {
            Some(ipc.twist_out()?)
        } else {
            None
        };
        self.ready.signal();
        let Some(mut node) = self.open_node() else {
            return Ok(());
        };
        let config = self.config.clone();
        let mut out = Outputs::declare(&mut node, &config)?;
        let (twist_tx, twist_rx) = crossbeam_channel::bounded(16);
        let _twist_in = match &twist_out {
            Some(_) => Some(subscribe_twist(&mut node, &config, twist_tx)?),
            None => None,
        };
        if let Some(p) = &mut out.tf_static {
            let tf = convert::sonar_transforms(&config, &config.ros2.base_frame, Time::now());
            self.publish(p, &tf);
        }
        let (command_tx, command_rx) = crossbeam_channel::bounded(16);
        let stop = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let forwarder = out.command.is_some().then(|| {
                let (config, tx, stop, shutdown) = (&config, &command_tx, &stop, &*self.shutdown);
                scope.spawn(move || forward_commands(config, tx, stop, shutdown))
            });
            self.serve(
                &config,
                &mut out,
                &inputs,
                twist_out.as_ref(),
                &twist_rx,
                &command_rx,
            );
            stop.store(true, Ordering::Relaxed);
            match forwarder.map(|f| f.join()) {
                Some(Ok(Err(e))) => Err(e.into()),
                _ => Ok(()),
            }
        })
    }

    /// The loop, until shutdown or until the perception thread is gone: each frame's
    /// ranges, each twist in and each command out as they come; the force, obstacles
    /// and map at `ros2.force_rate`.
    fn serve(
        &self,
        config: &Config,
        out: &mut Outputs,
        inputs: &Inputs,
        twist_out: Option<&TwistOut>,
        twist_rx: &Receiver<TwistSample>,
        command_rx: &Receiver<TwistSample>,
    ) {
        let r = &config.ros2;
        let model = RangeModel::from_config(config);
        let limits = TwistLimits::from_config(config);
        let force_every_ns = (1e9 / r.force_rate) as u64;
        let stale_ns = (config.perception.stale_after * 1e9) as u64;
        let mut next_force_ns = monotonic_ns();
        let (mut obstacles_seq, mut map_seq) = (0u64, 0u64);
        // The stamp of the last command sent while it was fresh; None once the zero
        // twist that follows it is out.
        let mut forwarded_ns: Option<u64> = None;
        while !self.shutdown.load(Ordering::Relaxed) {
            let now = monotonic_ns();
            let wait = Duration::from_nanos(next_force_ns.saturating_sub(now)).min(IDLE);
            select! {
                recv(self.frames) -> f => match f {
                    Ok(frame) => {
                        let stamp = Time::now();
                        for (id, p) in &mut out.sonars {
                            if let Some(m) = model.message(&frame, *id, stamp) {
                                self.publish(p, &m);
                            }
                        }
                    }
                    Err(_) => break,
                },
                recv(twist_rx) -> t => {
                    if let (Ok(t), Some(o)) = (t, twist_out)
                        && o.send(t).is_err()
                    {
                        Counters::bump(&self.counters.publish_failures);
                    }
                },
                recv(command_rx) -> c => {
                    // A refused command (not finite, beyond source.twist_limit) is not
                    // passed to the base: the last sane one goes stale instead.
                    if let (Ok(c), Some(p)) = (c, &mut out.command)
                        && monotonic_ns().saturating_sub(c.stamp_ns) <= stale_ns
                        && limits.check(&PlanarTwist::new(c.vx_mps, c.vy_mps, c.wz_radps)).is_ok()
                    {
                        forwarded_ns = Some(c.stamp_ns);
                        self.publish(p, &convert::command_twist(&c));
                    }
                },
                default(wait) => {}
            }
            let now = monotonic_ns();
            if let (Some(p), Some(at)) = (&mut out.command, forwarded_ns)
                && now.saturating_sub(at) > stale_ns
            {
                forwarded_ns = None;
                self.publish(p, &Twist::default());
            }
            if now < next_force_ns {
                continue;
            }
            next_force_ns = next_force_ns.saturating_add(force_every_ns).max(now);
            let stamp = Time::now();
            if let Some(p) = &mut out.force
                && let Ok(Some(f)) = receive_newest(&inputs.forces)
            {
                self.publish(p, &convert::wrench(&f, &r.base_frame, stamp));
            }
            if let Some(p) = &mut out.points
                && let Ok(Some(set)) = receive_newest(&inputs.obstacles)
                && set.seq != obstacles_seq
            {
                obstacles_seq = set.seq;
                self.publish(p, &convert::obstacle_cloud(&set, &r.base_frame, stamp));
            }
            if let Some(p) = &mut out.map
                && let Ok(Some(m)) = receive_newest(&inputs.maps)
                && m.seq != map_seq
            {
                map_seq = m.seq;
                self.publish(p, &convert::occupancy_grid(&m, &r.odom_frame, stamp));
            }
        }
    }
}

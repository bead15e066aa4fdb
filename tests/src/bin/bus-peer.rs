//! `bus-peer`: a small process that speaks the coupling contract, for cross-process tests,
//! benchmarks and checking a bus by hand.
//!
//! - `bus-peer echo`: receives ocean→ice messages from `--from` and publishes each back, decoded
//!   and re-encoded under its own name, printing `recv <step> <hash of each field>` per message
//!   (`--view`: read in place as a borrowed view and forwarded from it, without decoding into
//!   vectors).
//! - `bus-peer send`: publishes `--count` synthetic ocean messages and exits.
//! - `bus-peer hold`: declares itself alive, publishes a message every 10 ms until killed.
//!
//! Every wait has a timeout; every error exits non-zero with a message.

use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, RunId, Stream, Topic};
use seaice_tests::testkit;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "A peer process on the sea-ice coupling bus (tests, benchmarks, diagnostics)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Debug, Clone)]
struct Common {
    /// Transport backend: iceoryx2, zenoh or inproc.
    #[arg(long, default_value = "iceoryx2")]
    backend: Backend,
    /// Run id (topics are seaice/<run>/...).
    #[arg(long)]
    run: RunId,
    /// This peer's component name.
    #[arg(long)]
    name: ComponentName,
    /// zenoh: endpoint(s) to listen on.
    #[arg(long)]
    listen: Vec<String>,
    /// zenoh: endpoint(s) to connect to.
    #[arg(long)]
    connect: Vec<String>,
    /// Microseconds a receive polls before sleeping on the wake-up event (0: event only).
    #[arg(long, default_value_t = 100)]
    spin_us: u64,
    /// Seconds to wait for anything before giving up.
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// Publish without scanning the field values (the receiver's decoder checks them).
    #[arg(long)]
    values_at_receiver: bool,
}

impl Common {
    fn open(&self) -> Result<Box<dyn transport::Transport>> {
        let mut cfg = TransportConfig::new(self.backend, self.run.clone(), self.name.clone());
        cfg.zenoh = ZenohConfig::from_endpoints(&self.listen, &self.connect);
        cfg.receive_spin = Duration::from_micros(self.spin_us);
        if self.values_at_receiver {
            cfg.send_values = interfaces::codec::Values::LeftToReceiver;
        }
        transport::open(&cfg).context("opening the transport")
    }
    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeout)
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Echo ocean→ice messages from `--from` back on this peer's own to-ice topic.
    Echo {
        #[command(flatten)]
        common: Common,
        /// Component whose to-ice topic is echoed.
        #[arg(long)]
        from: ComponentName,
        /// Number of messages to echo, then exit.
        #[arg(long)]
        count: u64,
        /// Do not print per-message hashes (benchmarks).
        #[arg(long)]
        quiet: bool,
        /// Read each message as a borrowed view of the received bytes and publish it from the
        /// view (no copy into vectors).
        #[arg(long)]
        view: bool,
    },
    /// Publish synthetic ocean messages.
    Send {
        #[command(flatten)]
        common: Common,
        /// Messages to send.
        #[arg(long, default_value_t = 10)]
        count: u64,
        /// Grid columns.
        #[arg(long, default_value_t = 600)]
        nx: u32,
        /// Grid rows.
        #[arg(long, default_value_t = 480)]
        ny: u32,
        /// Fields per message (1-6).
        #[arg(long, default_value_t = 6)]
        fields: usize,
        /// Seed of the synthetic values.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Number of subscribers to wait for before the first message.
        #[arg(long, default_value_t = 1)]
        subscribers: usize,
    },
    /// Stay alive and publish every 10 ms until killed (liveness and cleanup tests).
    Hold {
        #[command(flatten)]
        common: Common,
    },
}

fn main() -> Result<()> {
    interfaces::alloc::keep_freed_memory();
    let cli = Cli::parse();
    match cli.command {
        Command::Echo {
            common,
            from,
            count,
            quiet,
            view,
        } => {
            if view {
                echo_views(&common, &from, count, quiet)
            } else {
                echo(&common, &from, count, quiet)
            }
        }
        Command::Send {
            common,
            count,
            nx,
            ny,
            fields,
            seed,
            subscribers,
        } => {
            let mut t = common.open()?;
            let topic = Topic::new(&common.run, &common.name, Stream::ToIce);
            let mut publisher = t.publisher(&topic)?;
            publisher.wait_for_subscribers(subscribers, common.timeout())?;
            let grid = testkit::cartesian_grid(nx, ny);
            for step in 0..count {
                let mut msg = testkit::ocean_message(&common.run, &grid, fields, step, seed);
                msg.header.producer = common.name.clone();
                publisher.publish(&msg)?;
            }
            // Let the last message drain before the transport is dropped.
            std::thread::sleep(Duration::from_millis(200));
            Ok(())
        }
        Command::Hold { common } => {
            let mut t = common.open()?;
            let topic = Topic::new(&common.run, &common.name, Stream::ToIce);
            let mut publisher = t.publisher(&topic)?;
            let grid = testkit::cartesian_grid(64, 64);
            println!("ready");
            std::io::stdout().flush()?;
            let deadline = std::time::Instant::now() + common.timeout();
            let mut step = 0;
            while std::time::Instant::now() < deadline {
                let mut msg = testkit::ocean_message(&common.run, &grid, 2, step, 0);
                msg.header.producer = common.name.clone();
                // No subscriber is needed; a full buffer would block up to the send timeout.
                publisher.publish(&msg)?;
                step += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
            bail!("hold: not killed within {:?}", common.timeout())
        }
    }
}

type EchoEnds = (
    Box<dyn transport::Transport>,
    Box<dyn interfaces::Subscriber>,
    Box<dyn interfaces::Publisher>,
);

/// The ends of an echo: the transport (kept open while echoing), a subscriber to `from`'s
/// to-ice topic and a publisher on this peer's own, with its subscriber there; prints `ready`.
fn echo_ends(common: &Common, from: &ComponentName) -> Result<EchoEnds> {
    let mut t = common.open()?;
    let sub = t.subscriber(&Topic::new(&common.run, from, Stream::ToIce))?;
    let mut publisher = t.publisher(&Topic::new(&common.run, &common.name, Stream::ToIce))?;
    println!("ready");
    std::io::stdout().flush()?;
    publisher.wait_for_subscribers(1, common.timeout())?;
    Ok((t, sub, publisher))
}

/// [`echo`] through borrowed views.
fn echo_views(common: &Common, from: &ComponentName, count: u64, quiet: bool) -> Result<()> {
    let (_t, mut sub, mut publisher) = echo_ends(common, from)?;
    let mut out = std::io::stdout().lock();
    for _ in 0..count {
        let mut done: Result<()> = Ok(());
        sub.receive_view(common.timeout(), &mut |v| {
            done = (|| {
                if !quiet {
                    let (_, set) = v.body.field_set().context("echo expects field messages")?;
                    write!(out, "recv {}", v.header.step)?;
                    for f in &set.fields {
                        let hash = testkit::data_hash(&f.data.to_vec());
                        write!(out, " {}={hash:016x}", f.name)?;
                    }
                    writeln!(out)?;
                    out.flush()?;
                }
                let mut fwd = v.clone();
                fwd.header.producer = common.name.clone();
                publisher.publish_view(&fwd)?;
                Ok(())
            })();
        })?;
        done?;
    }
    std::thread::sleep(Duration::from_millis(200));
    Ok(())
}

fn echo(common: &Common, from: &ComponentName, count: u64, quiet: bool) -> Result<()> {
    let (_t, mut sub, mut publisher) = echo_ends(common, from)?;
    let mut out = std::io::stdout().lock();
    for _ in 0..count {
        let mut msg = sub.receive(common.timeout())?;
        if !quiet {
            let (_, set) = msg
                .body
                .field_set()
                .context("echo expects field messages")?;
            write!(out, "recv {}", msg.header.step)?;
            for f in &set.fields {
                write!(out, " {}={:016x}", f.name, testkit::data_hash(&f.data))?;
            }
            writeln!(out)?;
            out.flush()?;
        }
        msg.header.producer = common.name.clone();
        publisher.publish(&msg)?;
    }
    std::thread::sleep(Duration::from_millis(200));
    Ok(())
}

//! `ductile` command line: with no subcommand (optionally with `--ros-args …`) the ROS 2 node;
//! `static` and `simulate` run headless on a scene parameter file.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use ductile::config::{Scene, load_params};
use ductile_core::{Simulation, StaticSolver};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "ductile",
    version,
    about = "Soft, elasto-plastic, breakable objects for robotics: tetrahedral FEM"
)]
#[command(
    after_help = "With no subcommand, runs the ROS 2 node on the built-in scene; ROS arguments follow \
                  --ros-args: --params-file F, -p name:=value, -r __node:=NAME, -r __ns:=/NS, -r topic:=new, --log-level L."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Args)]
struct SceneArgs {
    /// ROS 2 parameter file (`ductile: ros__parameters: …`); default: the built-in scene.
    #[arg(long, value_name = "FILE")]
    params_file: Option<PathBuf>,
    /// Override a parameter, e.g. `-p material.youngs_modulus:=2.0e6` (repeatable).
    #[arg(short = 'p', value_name = "NAME:=VALUE")]
    param: Vec<String>,
    /// Worker threads (default: all cores; at most 256).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
}

#[derive(Subcommand)]
enum Command {
    /// Solve static equilibrium under gravity and write a VTK unstructured grid.
    Static {
        #[command(flatten)]
        scene: SceneArgs,
        /// Output `.vtu` file.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Run dynamics headless and write a ParaView `.pvd` series.
    Simulate {
        #[command(flatten)]
        scene: SceneArgs,
        /// Number of time steps (at most 10⁸).
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
        steps: u64,
        /// Output directory (created) for `ductile.pvd` and its `.vtu` frames.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Write a frame every K steps (and the last one).
        #[arg(long, default_value_t = 10, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
        every: u64,
    },
    /// List every parameter: type, default, unit, range, whether it changes at run time.
    Parameters {
        /// As the Markdown table of the README.
        #[arg(long)]
        markdown: bool,
    },
    /// Replay the inputs of a recorded rosbag2 (MCAP) directory headless and record the outputs.
    #[cfg(feature = "record")]
    Replay {
        /// The recorded bag directory (with metadata.yaml).
        in_bag: PathBuf,
        #[command(flatten)]
        scene: SceneArgs,
        /// Output bag directory (must not exist).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Simulated seconds per wall-clock second (0.001 to 1e6).
        #[arg(long, default_value_t = 1.0, conflicts_with = "fast")]
        rate: f64,
        /// As fast as possible.
        #[arg(long)]
        fast: bool,
    },
    /// Draw a PNG of a deformed object: its surface coloured by von Mises stress with a colour
    /// bar, and the colliders, from a `.vtu` or a bag.
    #[cfg(feature = "record")]
    Render {
        /// A `.vtu` of `static`/`simulate`, or a bag directory (its `~/mesh`).
        input: PathBuf,
        /// Output `.png` file.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Bag only: the last mesh at or before this simulation time [s] (default: the last).
        #[arg(long, value_name = "SECONDS")]
        time: Option<f64>,
        /// Camera azimuth and elevation [deg], e.g. `-60,25`.
        #[arg(long, value_name = "AZ,EL", default_value = "-60,25", allow_hyphen_values = true)]
        view: String,
        /// Image size [px], e.g. `640x400`.
        #[arg(long, value_name = "WxH", default_value = "640x400")]
        size: String,
        /// Colour-map range [Pa], e.g. `0,5e4` (default: 0 to the largest stress).
        #[arg(long, value_name = "LO,HI")]
        range: Option<String>,
    },
}

/// `result.vtu` → `result_surface.vtu`, beside it.
fn surface_path(out: &Path) -> PathBuf {
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("result");
    out.with_file_name(format!("{stem}_surface.vtu"))
}

fn build(scene: &SceneArgs) -> Result<(Simulation, Option<ductile::config::EmbeddedSurface>)> {
    let params = load_params(scene.params_file.as_deref(), &scene.param, "ductile")?;
    let sc = Scene::from_params(&params)?;
    let dir = scene.params_file.as_deref().and_then(Path::parent);
    let (sim, surfaces) = sc.simulation(dir)?;
    for (o, s) in sc.objects.iter().zip(&surfaces) {
        if let Some(s) = s {
            let of = if o.name.is_empty() {
                String::new()
            } else {
                format!("object '{}': ", o.name)
            };
            eprintln!("{of}{}", s.summary());
        }
    }
    let fixed = sim.fixed().iter().filter(|&&f| f).count();
    eprintln!(
        "mesh: {} vertices, {} tets, {fixed} fixed{}; model {}, integrator {}, h = {} s",
        sim.positions().len(),
        sim.mesh().num_tets(),
        if sc.named() {
            format!(", {} objects", sc.objects.len())
        } else {
            String::new()
        },
        sc.sim.model.name(),
        sc.sim.integrator.name(),
        sc.sim.time_step
    );
    if fixed == 0 {
        eprintln!("note: no vertex is fixed; the body is free (it falls under gravity)");
    }
    if surfaces.iter().flatten().count() > 1 {
        eprintln!(
            "note: the files hold the first object's user's surface (every object's tets are in the volume files)"
        );
    }
    let surface = surfaces.into_iter().flatten().next();
    Ok((sim, surface))
}

fn max_displacement(sim: &Simulation) -> f64 {
    sim.positions()
        .iter()
        .zip(sim.mesh().vertices())
        .map(|(x, x0)| (x - x0).norm())
        .fold(0.0, f64::max)
}

/// Default log filter: info for ductile; the DDS stack only from warnings, without the
/// routine events it reports at error level (`ductile::BENIGN_LOG_EVENTS`).
#[cfg(feature = "ros")]
fn init_logging(level: Option<&str>) -> Result<()> {
    use tracing_subscriber::{EnvFilter, Layer, layer::SubscriberExt, util::SubscriberInitExt};
    let base = match level {
        Some(l) => l.to_ascii_lowercase(),
        None => "info".into(),
    };
    let filter = match std::env::var("RUST_LOG") {
        Ok(f) if !f.trim().is_empty() => EnvFilter::try_new(f).context("RUST_LOG")?,
        _ => EnvFilter::try_new(format!(
            "{base},rustdds=warn,ros2_client=warn,ros2_client::rosout={base}"
        ))
        .context("--log-level")?,
    };
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_ansi(log_colours())
                .event_format(LogLine)
                .with_filter(filter)
                .with_filter(Benign),
        )
        .init();
    Ok(())
}

/// Colours on a terminal only; `NO_COLOR` (any value) turns them off, `RUST_LOG_STYLE`
/// (`always`, `never`, `auto`) decides when set.
#[cfg(feature = "ros")]
fn log_colours() -> bool {
    use std::io::IsTerminal;
    match std::env::var("RUST_LOG_STYLE").as_deref() {
        Ok("always") => true,
        Ok("never") => false,
        _ => std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none(),
    }
}

/// One log line: UTC time, level, target (the original one for events from the `log` crate),
/// message and fields; spans are left out (ros2-client wraps each /rosout line in one).
#[cfg(feature = "ros")]
struct LogLine;

#[cfg(feature = "ros")]
impl<S, N> tracing_subscriber::fmt::FormatEvent<S, N> for LogLine
where
    S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
    N: for<'a> tracing_subscriber::fmt::FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &tracing_subscriber::fmt::FmtContext<'_, S, N>,
        mut w: tracing_subscriber::fmt::format::Writer<'_>,
        event: &tracing::Event<'_>,
    ) -> std::fmt::Result {
        use tracing_subscriber::fmt::{FormatFields, time::FormatTime};
        tracing_subscriber::fmt::time::SystemTime.format_time(&mut w)?;
        let level = *event.metadata().level();
        let (start, end) = match (w.has_ansi_escapes(), level) {
            (false, _) => ("", ""),
            (true, tracing::Level::ERROR) => ("\x1b[31m", "\x1b[0m"),
            (true, tracing::Level::WARN) => ("\x1b[33m", "\x1b[0m"),
            (true, tracing::Level::INFO) => ("\x1b[32m", "\x1b[0m"),
            (true, _) => ("\x1b[2m", "\x1b[0m"),
        };
        let mut text = EventText::default();
        event.record(&mut text);
        let target = text.log_target.as_deref().unwrap_or(event.metadata().target());
        write!(w, " {start}{level:>5}{end} {target}: ")?;
        ctx.format_fields(w.by_ref(), event)?;
        writeln!(w)
    }
}

/// Drops the events of `ductile::BENIGN_LOG_EVENTS` (matched by target and message start).
#[cfg(feature = "ros")]
struct Benign;

/// The message and, for events forwarded from the `log` crate, their original target.
#[cfg(feature = "ros")]
#[derive(Default)]
struct EventText {
    message: String,
    log_target: Option<String>,
}

#[cfg(feature = "ros")]
impl tracing::field::Visit for EventText {
    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        match field.name() {
            "message" => self.message = value.to_string(),
            "log.target" => self.log_target = Some(value.to_string()),
            _ => {}
        }
    }
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.message = format!("{value:?}");
        }
    }
}

#[cfg(feature = "ros")]
impl<S> tracing_subscriber::layer::Filter<S> for Benign {
    fn enabled(&self, _: &tracing::Metadata<'_>, _: &tracing_subscriber::layer::Context<'_, S>) -> bool {
        true
    }
    fn event_enabled(&self, event: &tracing::Event<'_>, _: &tracing_subscriber::layer::Context<'_, S>) -> bool {
        if event.metadata().level() > &tracing::Level::WARN {
            return true;
        }
        let mut text = EventText::default();
        event.record(&mut text);
        let target = text.log_target.as_deref().unwrap_or(event.metadata().target());
        !ductile::BENIGN_LOG_EVENTS
            .iter()
            .any(|(t, m)| *t == target && text.message.starts_with(m))
    }
}

/// `ductile parameters`: the declared parameters, one per line (or the README's table). A
/// closed pipe (`| head`) ends the listing quietly.
fn parameters(markdown: bool) {
    use ductile::config::{PARAMS, default_text, number_text};
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if markdown {
        let _ = out.write_all(ductile::config::markdown_table().as_bytes());
        return;
    }
    for s in PARAMS {
        let range = s
            .range
            .map(|(lo, hi)| {
                let zero = if s.or_zero { " or 0" } else { "" };
                format!(" in [{}, {}]{zero}", number_text(lo), number_text(hi))
            })
            .unwrap_or_default();
        let choices = if s.choices.is_empty() {
            String::new()
        } else {
            format!(" one of {}", s.choices.join("|"))
        };
        let unit = if s.unit.is_empty() {
            String::new()
        } else {
            format!(" [{}]", s.unit)
        };
        let line = writeln!(
            out,
            "{} ({}{unit}, default {}{range}{choices}; {}): {}",
            s.name,
            s.kind().name(),
            default_text(&s.default),
            if s.runtime {
                "settable at run time"
            } else {
                "fixed while running"
            },
            s.description
        );
        if line.is_err() {
            return;
        }
    }
}

#[cfg(feature = "ros")]
fn run_node(ros: &ductile::rosargs::RosArgs) -> Result<()> {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    init_logging(ros.log_level.as_deref())?;
    let setup = ductile::node::NodeSetup::from_ros_args(ros)?;
    let stop = Arc::new(AtomicBool::new(false));
    // Until the node serves (a large surface can take seconds to import), a signal ends the
    // process at once; after, the first one stops the serving loop within its longest wait
    // (50 ms) and the node shuts down in order; a second one ends it at once.
    let starting = Arc::new(AtomicBool::new(true));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let code = 128 + sig;
        signal_hook::flag::register_conditional_shutdown(sig, code, Arc::clone(&starting))
            .and_then(|_| signal_hook::flag::register_conditional_shutdown(sig, code, Arc::clone(&stop)))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&stop)))
            .context("installing the signal handler")?;
    }
    ductile::node::run(setup, stop, move || {
        starting.store(false, std::sync::atomic::Ordering::SeqCst)
    })
}

#[cfg(not(feature = "ros"))]
fn run_node(_: &ductile::rosargs::RosArgs) -> Result<()> {
    bail!("this build has no ROS 2 node (built without the `ros` feature)")
}

fn run() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let (rest, ros) = ductile::rosargs::split(&args[1..])?;
    let has_ros = args.iter().any(|a| a == "--ros-args");
    if rest.is_empty() {
        return run_node(&ros);
    }
    let cli = Cli::parse_from(std::iter::once(args[0].clone()).chain(rest));
    let Some(command) = cli.command else {
        return run_node(&ros);
    };
    if has_ros {
        bail!("--ros-args apply to the node only; headless commands take --params-file and -p directly");
    }
    // The commands that simulate take `--threads`; the others run on all cores.
    let threads = match &command {
        Command::Static { scene, .. } | Command::Simulate { scene, .. } => scene.threads,
        #[cfg(feature = "record")]
        Command::Replay { scene, .. } => scene.threads,
        _ => None,
    };
    ductile_core::on_workers(threads.map(usize::from), move || dispatch(command))
        .context("starting the worker threads")?
}

/// Runs a headless command (on a worker thread of the simulation's pool).
fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Parameters { markdown } => parameters(markdown),
        #[cfg(feature = "record")]
        Command::Replay {
            in_bag,
            scene,
            out,
            rate,
            fast,
        } => replay(&in_bag, &scene, &out, rate, fast)?,
        #[cfg(feature = "record")]
        Command::Render {
            input,
            out,
            time,
            view,
            size,
            range,
        } => render(&input, &out, time, &view, &size, range.as_deref())?,
        Command::Static { scene, out } => {
            let (mut sim, surface) = build(&scene)?;
            let t = Instant::now();
            let rep = sim.solve_static(&[], StaticSolver::Direct)?;
            let elapsed = t.elapsed();
            ductile::vtk::write_vtu(&mut sim, &out).with_context(|| format!("writing {}", out.display()))?;
            let surface_out = surface.as_ref().map(|s| (s, surface_path(&out)));
            if let Some((s, path)) = &surface_out {
                ductile::vtk::write_surface_vtu(&mut sim, s, path)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            let vm = sim.tet_stresses().iter().map(|s| s.von_mises).fold(0.0, f64::max);
            println!(
                "static equilibrium: {}",
                if rep.converged { "converged" } else { "NOT converged" }
            );
            println!("  Newton iterations     {}", rep.newton_iterations);
            println!(
                "  linear solver         {}",
                if rep.direct {
                    "sparse Cholesky".to_string()
                } else {
                    format!("CG, {} iterations", rep.cg_iterations)
                }
            );
            println!("  relative residual     {:.3e}", rep.relative_residual);
            println!("  max displacement      {:.6e} m", max_displacement(&sim));
            println!("  max von Mises stress  {:.6e} Pa", vm);
            println!("  solve time            {:.1} ms", elapsed.as_secs_f64() * 1e3);
            println!("wrote {}", out.display());
            if let Some((_, path)) = &surface_out {
                println!("wrote {} (the surface)", path.display());
            }
            if !rep.converged {
                bail!(
                    "static solve did not converge (relative residual {:.3e})",
                    rep.relative_residual
                );
            }
        }
        Command::Simulate {
            scene,
            steps,
            out,
            every,
        } => {
            if every == 0 {
                bail!("--every must be at least 1");
            }
            // A frame is a whole .vtu: more than this many is a disk full, not a series.
            const MAX_FRAMES: u64 = 100_000;
            // The first, one every `every` steps, and the last.
            let frames = 1 + steps.div_ceil(every);
            if frames > MAX_FRAMES {
                bail!(
                    "--steps {steps} --every {every} writes {frames} frames, more than {MAX_FRAMES}: choose --every {} or more",
                    steps.div_ceil(MAX_FRAMES - 1)
                );
            }
            let (mut sim, surface) = build(&scene)?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let mut frames = Vec::new();
            // The collections list every frame so far: rewritten with each of the first 1,000
            // frames (ParaView can follow a run), then every 1,000th and at the end (rewriting
            // them every frame grew as the square of the frames).
            let write_pvds = |frames: &[(f64, String)]| -> Result<()> {
                ductile::vtk::write_pvd(&out.join("ductile.pvd"), frames).context("writing ductile.pvd")?;
                if surface.is_some() {
                    let surface_frames: Vec<(f64, String)> = frames
                        .iter()
                        .map(|(t, n)| (*t, n.replacen("frame_", "surface_", 1)))
                        .collect();
                    ductile::vtk::write_pvd(&out.join("surface.pvd"), &surface_frames)
                        .context("writing surface.pvd")?;
                }
                Ok(())
            };
            // With a user's surface, each frame also has surface_NNNNNN.vtu, listed in surface.pvd.
            let frame = |sim: &mut Simulation, frames: &mut Vec<(f64, String)>| -> Result<()> {
                let name = format!("frame_{:06}.vtu", sim.step_count());
                ductile::vtk::write_vtu(sim, &out.join(&name)).with_context(|| format!("writing {name}"))?;
                if let Some(s) = &surface {
                    let name = name.replacen("frame_", "surface_", 1);
                    ductile::vtk::write_surface_vtu(sim, s, &out.join(&name))
                        .with_context(|| format!("writing {name}"))?;
                }
                frames.push((sim.time(), name));
                if frames.len() <= 1000 || frames.len().is_multiple_of(1000) {
                    write_pvds(frames)?;
                }
                Ok(())
            };
            frame(&mut sim, &mut frames)?;
            let bar = ProgressBar::new(steps);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {elapsed_precise} eta {eta}  {msg}").unwrap(),
            );
            // Step times of at most 2^20 steps, evenly spaced, for the median.
            let stride = steps.div_ceil(1 << 20);
            let mut step_ms = Vec::with_capacity(steps.min(1 << 20) as usize);
            let mut cg_iters = 0usize;
            let mut capped = 0usize;
            let mut done = 0usize;
            let mut failure = None;
            for n in 1..=steps {
                let t = Instant::now();
                match sim.step(&ductile_core::StepInput::default()) {
                    Ok(r) => {
                        done += 1;
                        if n % stride == 0 {
                            step_ms.push(t.elapsed().as_secs_f64() * 1e3);
                        }
                        if let Some(cg) = r.cg {
                            cg_iters += cg.iterations;
                            capped += usize::from(!cg.converged());
                        }
                    }
                    Err(e) => {
                        failure = Some(e);
                        break;
                    }
                }
                if n % every == 0 || n == steps {
                    frame(&mut sim, &mut frames)?;
                }
                if n % 50 == 0 {
                    bar.set_message(format!("t = {:.3} s", sim.time()));
                }
                bar.inc(1);
            }
            bar.finish_and_clear();
            write_pvds(&frames)?;
            step_ms.sort_by(f64::total_cmp);
            let median = step_ms.get(step_ms.len() / 2).copied().unwrap_or(0.0);
            let vm = sim.tet_stresses().iter().map(|s| s.von_mises).fold(0.0, f64::max);
            println!("simulated {done} steps, t = {:.4} s", sim.time());
            println!("  median step time      {median:.3} ms");
            if done > 0 && sim.params().integrator == ductile_core::Integrator::ImplicitEuler {
                println!(
                    "  CG iterations/step    {:.1} ({capped} steps hit the cap)",
                    cg_iters as f64 / done as f64
                );
            }
            println!("  max displacement      {:.6e} m", max_displacement(&sim));
            println!("  max von Mises stress  {:.6e} Pa", vm);
            println!("wrote {} frames to {}", frames.len(), out.join("ductile.pvd").display());
            if let Some(e) = failure {
                bail!("stopped at step {}: {e}", done + 1);
            }
        }
    }
    Ok(())
}

#[cfg(feature = "record")]
fn replay(in_bag: &Path, scene: &SceneArgs, out: &Path, rate: f64, fast: bool) -> Result<()> {
    use ductile::replay::{Pace, read_inputs, replay};
    // As the node's real_time_factor: a thousandth of real time at the slowest.
    if !(rate.is_finite() && (1e-3..=1e6).contains(&rate)) {
        bail!("--rate must be a number from 0.001 to 1e6 (or use --fast), got {rate}");
    }
    let params = load_params(scene.params_file.as_deref(), &scene.param, "ductile")?;
    let bag = read_inputs(in_bag)?;
    if let Some(t) = &bag.truncated {
        eprintln!("warning: {t}");
    }
    eprintln!(
        "{}: {} inputs over {:.3} s ({} timeline)",
        in_bag.display(),
        bag.inputs.len(),
        bag.end_time as f64 * 1e-9,
        if bag.simulation_timeline {
            "simulation"
        } else {
            "recorded wall-clock, from its first message"
        }
    );
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% sim {msg} eta {eta}").expect("valid progress template"),
    );
    let t0 = Instant::now();
    let pace = if fast { Pace::Fast } else { Pace::Rate(rate) };
    let dir = scene.params_file.as_deref().and_then(Path::parent);
    let summary = replay(&bag, &params, dir, out, pace, |t, end| {
        bar.set_position(if end > 0.0 {
            (1000.0 * t / end).min(1000.0) as u64
        } else {
            1000
        });
        bar.set_message(format!("{t:.3}/{end:.3} s"));
    });
    bar.finish_and_clear();
    let summary = summary?;
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "replayed {} steps, t = {:.4} s, in {wall:.2} s ({:.0} steps/s)",
        summary.steps,
        summary.sim_time,
        summary.steps as f64 / wall
    );
    println!(
        "  inputs                {} forces, {} gripper states ({} rejected)",
        summary.forces, summary.grippers, summary.rejected
    );
    if let Some(why) = &summary.first_rejection {
        println!("  first rejection       {why}");
    }
    println!("  outputs               {} messages", summary.outputs);
    println!("wrote {} messages to {}", summary.messages_written, out.display());
    Ok(())
}

/// `ductile render`.
#[cfg(feature = "record")]
fn render(
    input: &std::path::Path,
    out: &std::path::Path,
    time: Option<f64>,
    view: &str,
    size: &str,
    range: Option<&str>,
) -> Result<()> {
    use ductile::render::{Picture, View};
    fn pair<T: std::str::FromStr>(text: &str, sep: char, what: &str) -> Result<(T, T)> {
        let (a, b) = text
            .split_once(sep)
            .with_context(|| format!("{what} '{text}': expected two values separated by '{sep}'"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<T>()
                .map_err(|_| anyhow::anyhow!("{what} '{text}': '{v}' is not a number"))
        };
        Ok((parse(a)?, parse(b)?))
    }
    let (azimuth, elevation) = pair::<f64>(view, ',', "--view")?;
    let (width, height) = pair::<u32>(size, 'x', "--size")?;
    let range = range.map(|r| pair::<f64>(r, ',', "--range")).transpose()?;
    if let Some(t) = time
        && !(t.is_finite() && t >= 0.0)
    {
        bail!("--time {t}: a simulation time >= 0 s");
    }
    let v = View {
        azimuth,
        elevation,
        width,
        height,
        range,
    };
    let picture = if input.is_dir() {
        Picture::from_bag(input, time)?
    } else {
        if time.is_some() {
            bail!("--time applies to a bag, not to {}", input.display());
        }
        Picture::from_vtu(input)?
    };
    let img = ductile::render::render(&picture, &v)?;
    ductile::render::save_png(&img, out)?;
    println!(
        "wrote {} ({width}x{height}: {} surface triangles, {} colliders)",
        out.display(),
        picture.triangles.len(),
        picture.colliders.len()
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {}", error_text(&e));
        std::process::exit(1);
    }
}

/// The error and its causes, each cause once: a cause whose text the message already holds
/// (errors that print their source) is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !text.contains(&c) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&c);
        }
    }
    text
}

//! `cnnslam`: monocular semantic SLAM (CNN-SLAM) from the command line.

/// Prints a report line to stdout. A closed pipe (`cnnslam … | head`) ends the output quietly
/// instead of panicking as `println!` does; other write errors are reported on stderr.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() != std::io::ErrorKind::BrokenPipe {
                eprintln!("error: cannot write to stdout: {e}");
            }
        }
    }};
}
pub(crate) use say;

mod bag;
mod bench;
mod bench_charts;
mod demo;
mod eval;
mod eval_map;
mod eval_report;
mod feed;
mod info;
mod keyframe_maps;
mod legacy;
mod map;
mod outputs;
mod plots;
mod predict;
mod predictors;
mod preview;
mod progress;
mod run;
mod synth;
mod truth;
mod visualise;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "cnnslam",
    version,
    about = "Monocular semantic SLAM (CNN-SLAM): tracking, dense metric mapping, semantic labels"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a synthetic indoor sequence with exact depth, labels and poses.
    Synth(synth::SynthArgs),
    /// Describe a dataset folder or a ROS 2 bag: format, frames, duration, intrinsics,
    /// ground truth (a bag: its topics).
    Info(info::InfoArgs),
    /// Run SLAM on a dataset folder or a bag: track every frame, make keyframes with the
    /// network's depth, write the trajectory, the keyframe maps, the semantic point map and
    /// `run.json` (the ATE too where there is ground truth).
    Run(run::RunArgs),
    /// Run a depth/label predictor (the shipped network, an ONNX model, …) on images or a
    /// dataset and write its depth and label maps.
    Predict(predict::PredictArgs),
    /// Score a trajectory, a run folder or a predictor's maps against ground truth (ATE,
    /// RPE, depth, labels, the point map).
    Eval(eval::EvalArgs),
    /// Write the semantic point map of a finished run again (PLY) with other settings.
    Map(map::MapArgs),
    /// Run a benchmark suite (sequences × methods × predictors × seeds) and write its
    /// Table-5.1 report; resumable, shardable (`bench merge` combines shards).
    Bench(bench::BenchArgs),
    /// Try cnnslam in one command: render a synthetic room, run SLAM on it with the shipped
    /// network, record it for Rerun (streamed live when a viewer listens) and score it.
    Demo(demo::DemoArgs),
}

fn main() -> ExitCode {
    let (args, deprecated) = legacy::rewrite(std::env::args_os().collect());
    for warning in deprecated {
        eprintln!("warning: {warning}");
    }
    let cli = Cli::parse_from(args);
    // The long commands stop at their next frame and keep what they have; the others have
    // nothing half done worth keeping and end at once.
    let stop = match cli.command {
        Command::Run(_) | Command::Synth(_) | Command::Predict(_) | Command::Bench(_) => {
            cnnslam_interrupt::Stop::Graceful
        }
        Command::Info(_) | Command::Demo(_) | Command::Eval(_) | Command::Map(_) => {
            cnnslam_interrupt::Stop::Immediate
        }
    };
    if let Err(e) = cnnslam_interrupt::install(stop) {
        eprintln!("warning: {e}");
    }
    let result = match cli.command {
        Command::Synth(args) => synth::run(&args),
        Command::Info(args) => info::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Map(args) => map::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Predict(args) => predict::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<cnnslam_interrupt::Interrupted>().is_some() => {
            eprintln!("{e:#}");
            ExitCode::from(cnnslam_interrupt::EXIT_CODE)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

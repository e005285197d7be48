//! `cnnslam bench SUITE.toml --out BENCH_DIR`: renders the suite's synthetic sequences, runs
//! and scores every cell (each one `cnnslam run` and `cnnslam eval` process of this binary, so
//! a crash stays in its cell), skips cells that finished before, and writes the report.
//! `cnnslam bench merge --out DIR BENCH_DIR…` combines the folders of shards.
//!
//! BENCH_DIR: `suite.toml` (the suite it belongs to), `sequences/NAME` (renders),
//! `cells/ID/` (`settings.toml`, `run/`, `run.log`, `eval.json`, `cell.json` — written last,
//! it marks the cell finished), `bench.log`, `report.md`, `report.json`, `cells.csv`,
//! `charts/METRIC.png`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use cnnslam_bench::{shard, Cell, CellResult, Report, Sequence, SequenceSource, Shard, Suite};
use cnnslam_dataset::{partial_name, write_atomic};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: Option<BenchCommand>,
    /// The suite file (`configs/bench/*.toml`).
    #[arg(required = true)]
    pub suite: Option<PathBuf>,
    /// The bench folder: made if new, resumed if it holds this suite already.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
    /// Where the suite's recordings (`path = …`) are.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Cells run at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run only every N-th cell, from the K-th (`K/N`); a Slurm array task's own shard when
    /// `SLURM_ARRAY_TASK_ID` and `SLURM_ARRAY_TASK_COUNT` are set.
    #[arg(long)]
    pub shard: Option<String>,
    /// Print the suite's cell ids, one per line, and exit.
    #[arg(long)]
    pub list: bool,
    /// Run only this cell (repeatable); ids as `--list` prints them.
    #[arg(long)]
    pub cell: Vec<String>,
}

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Combine bench folders of the same suite (shards) into one and write its report.
    Merge {
        #[arg(long)]
        out: PathBuf,
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

pub fn run(args: &BenchArgs) -> Result<()> {
    if let Some(BenchCommand::Merge { out, dirs }) = &args.command {
        return merge(out, dirs);
    }
    let path = args.suite.as_ref().context("give the suite file")?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let suite = Suite::from_toml(&text, &path.display().to_string())?;
    let cells = suite.cells();
    if args.list {
        for c in &cells {
            say!("{}", c.id);
        }
        return Ok(());
    }
    let out = args.out.as_ref().context("give --out BENCH_DIR")?;
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let shard_of = match &args.shard {
        Some(s) => Some(Shard::parse(s).map_err(anyhow::Error::msg)?),
        None => Shard::from_slurm(|k| std::env::var(k).ok()).map_err(anyhow::Error::msg)?,
    };
    let mut chosen = shard(&cells, shard_of);
    if !args.cell.is_empty() {
        for id in &args.cell {
            if !cells.iter().any(|c| &c.id == id) {
                bail!("{}: no cell {id:?} (see --list)", path.display());
            }
        }
        chosen.retain(|c| args.cell.contains(&c.id));
    }
    claim(out, &text, path)?;
    let bench = Bench::new(out, &suite, args.data.as_deref())?;
    bench.log(&format!(
        "bench {} : {} of {} cells, {} jobs",
        suite.name,
        chosen.len(),
        cells.len(),
        args.jobs
    ));
    let rendered = bench.render(&chosen, args.jobs);
    if cnnslam_interrupt::requested() {
        return Err(cnnslam_interrupt::Interrupted {
            kept: format!(
                "{}: the sequences rendered so far are kept; the same command goes on",
                out.display()
            ),
        }
        .into());
    }
    rendered?;
    in_parallel(args.jobs, &chosen, |cell| bench.run_cell(cell))?;
    let report = write_report(out, &suite)?;
    if cnnslam_interrupt::requested() {
        return Err(cnnslam_interrupt::Interrupted {
            kept: format!(
                "{} has {} finished cells (report.md written); the same command goes on with the rest",
                out.display(),
                report.results.len()
            ),
        }
        .into());
    }
    say!(
        "{} cells finished, {} missing, {} failed; report in {}",
        report.results.len(),
        report.missing.len(),
        report.failed.len(),
        out.join("report.md").display()
    );
    if report.failed.is_empty() {
        Ok(())
    } else {
        bail!(
            "{} cells failed (see {})",
            report.failed.len(),
            out.join("report.md").display()
        )
    }
}

/// Calls `work` on every item, `jobs` at once (each item its own task, so a long cell does
/// not hold up the ones queued behind it).
fn in_parallel<T: Sync>(jobs: usize, items: &[T], work: impl Fn(&T) + Sync) -> Result<()> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("cannot start the bench's threads")?;
    pool.install(|| items.par_iter().with_max_len(1).for_each(&work));
    Ok(())
}

/// The folder of `cell` in the bench folder `out`.
fn cell_dir(out: &Path, cell: &Cell) -> PathBuf {
    out.join("cells").join(&cell.id)
}

/// Makes `out` this suite's folder, or checks that it is one already.
fn claim(out: &Path, text: &str, path: &Path) -> Result<()> {
    let copy = out.join("suite.toml");
    if copy.exists() {
        let old = std::fs::read_to_string(&copy)
            .with_context(|| format!("cannot read {}", copy.display()))?;
        if old != text {
            bail!(
                "{} belongs to another suite (its suite.toml differs from {}); give another --out",
                out.display(),
                path.display()
            );
        }
        return Ok(());
    }
    if out.exists()
        && std::fs::read_dir(out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(true)
    {
        bail!(
            "{} exists and is not a bench folder (no suite.toml); give another --out",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    Ok(write_atomic(&copy, text.as_bytes())?)
}

struct Bench<'a> {
    out: &'a Path,
    suite: &'a Suite,
    data: Option<&'a Path>,
    exe: PathBuf,
    log: Mutex<std::fs::File>,
}

/// How a cell ended.
enum Outcome {
    Done(Box<CellResult>),
    Missing(String),
    Failed(String),
}

impl<'a> Bench<'a> {
    fn new(out: &'a Path, suite: &'a Suite, data: Option<&'a Path>) -> Result<Self> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(out.join("bench.log"))
            .with_context(|| format!("cannot write {}", out.join("bench.log").display()))?;
        Ok(Self {
            out,
            suite,
            data,
            exe: std::env::current_exe().context("cannot find this program's path")?,
            log: Mutex::new(log),
        })
    }

    fn log(&self, line: &str) {
        say!("{line}");
        if let Ok(mut f) = self.log.lock() {
            let _ = writeln!(f, "{line}");
        }
    }

    /// The folder of sequence `s`, or why it is missing.
    fn sequence_dir(&self, s: &Sequence) -> Result<PathBuf, String> {
        match s.source() {
            SequenceSource::Preset(_) => Ok(self.out.join("sequences").join(&s.name)),
            SequenceSource::Path(p) => {
                let path = Path::new(p);
                let full = match (path.is_absolute(), self.data) {
                    (true, _) => path.to_path_buf(),
                    (false, Some(d)) => d.join(path),
                    (false, None) => {
                        return Err(format!("{p} is relative and no --data DIR was given"))
                    }
                };
                if full.exists() {
                    Ok(full)
                } else {
                    Err(format!("{} does not exist", full.display()))
                }
            }
        }
    }

    /// Renders the presets that `cells` need and that are not rendered yet, `jobs` at once.
    fn render(&self, cells: &[&Cell], jobs: usize) -> Result<()> {
        let mut names: Vec<&str> = Vec::new();
        for c in cells {
            if !names.contains(&c.sequence.as_str()) {
                names.push(&c.sequence);
            }
        }
        let todo: Vec<_> = self
            .suite
            .sequences
            .iter()
            .filter(|s| names.contains(&s.name.as_str()) && s.preset.is_some())
            .filter(|s| !self.out.join("sequences").join(&s.name).exists())
            .collect();
        let errors = Mutex::new(Vec::new());
        in_parallel(jobs, &todo, |s| {
            if cnnslam_interrupt::requested() {
                return;
            }
            let dir = self.out.join("sequences").join(&s.name);
            // Per process: `--cell` runs started by GNU parallel may render at once.
            let partial = partial_name(&dir);
            let _ = std::fs::remove_dir_all(&partial);
            self.log(&format!("render {}", s.name));
            let mut args = vec![
                "synth".to_owned(),
                "--preset".into(),
                s.preset.clone().unwrap_or_default(),
            ];
            args.extend(s.synth_arguments());
            args.extend(["--out".into(), partial.display().to_string()]);
            let result = self
                .call(
                    &args,
                    &self.out.join("sequences").join(format!("{}.log", s.name)),
                )
                .and_then(|()| match std::fs::rename(&partial, &dir) {
                    // Another process rendered the same sequence first: keep its copy.
                    Err(_) if dir.exists() => {
                        let _ = std::fs::remove_dir_all(&partial);
                        Ok(())
                    }
                    other => other.map_err(|e| e.to_string()),
                });
            if let Err(e) = result {
                if let Ok(mut v) = errors.lock() {
                    v.push(format!("rendering {}: {e}", s.name));
                }
            }
        })?;
        let errors = errors.into_inner().unwrap_or_default();
        if errors.is_empty() {
            Ok(())
        } else {
            bail!("{}", errors.join("; "))
        }
    }

    /// Runs this binary with `args`, its output into `log`; the log's last lines on failure.
    fn call(&self, args: &[String], log: &Path) -> Result<(), String> {
        if let Some(parent) = log.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
        }
        let file = std::fs::File::create(log)
            .map_err(|e| format!("cannot write {}: {e}", log.display()))?;
        let err = file.try_clone().map_err(|e| e.to_string())?;
        let mut child = Command::new(&self.exe)
            .args(args)
            .stdout(file)
            .stderr(err)
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", self.exe.display()))?;
        // An interrupted bench stops its cells too (a Ctrl-C in the terminal reaches them
        // anyway; a SIGTERM to the bench alone does not): their folders are removed and run
        // again when the bench goes on.
        let status = loop {
            if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
                break status;
            }
            if cnnslam_interrupt::requested() {
                let _ = child.kill();
                let _ = child.wait();
                return Err("interrupted".into());
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        if status.success() {
            return Ok(());
        }
        let text = std::fs::read_to_string(log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        Err(format!(
            "`cnnslam {}` failed ({status}): {}",
            args[0],
            lines[lines.len().saturating_sub(3)..].join(" / ")
        ))
    }

    fn run_cell(&self, cell: &Cell) {
        let dir = cell_dir(self.out, cell);
        if dir.join("cell.json").exists() {
            self.log(&format!("skip {} (finished)", cell.id));
            return;
        }
        if cnnslam_interrupt::requested() {
            return;
        }
        let started = Instant::now();
        let outcome = self.compute(cell, &dir, started);
        match outcome {
            // Not a failure: the cell is run again when the bench goes on.
            Outcome::Failed(_) if cnnslam_interrupt::requested() => {
                self.log(&format!("interrupted {}", cell.id));
            }
            Outcome::Done(result) => {
                let text = serde_json::to_string_pretty(&result).unwrap_or_default();
                match write_atomic(&dir.join("cell.json"), text.as_bytes()) {
                    Ok(()) => self.log(&format!(
                        "done {} ({:.1} s)",
                        cell.id,
                        started.elapsed().as_secs_f64()
                    )),
                    Err(e) => self.fail(&dir, cell, &e.to_string()),
                }
            }
            Outcome::Missing(why) => {
                let _ = write_atomic(&dir.join("missing.txt"), why.as_bytes());
                self.log(&format!("missing {}: {why}", cell.id));
            }
            Outcome::Failed(why) => self.fail(&dir, cell, &why),
        }
    }

    fn fail(&self, dir: &Path, cell: &Cell, why: &str) {
        let _ = write_atomic(&dir.join("failed.txt"), why.as_bytes());
        self.log(&format!("failed {}: {why}", cell.id));
    }

    fn compute(&self, cell: &Cell, dir: &Path, started: Instant) -> Outcome {
        // A cell left unfinished by an interrupted bench starts again from nothing.
        let _ = std::fs::remove_dir_all(dir);
        if let Err(e) = std::fs::create_dir_all(dir) {
            return Outcome::Failed(format!("cannot create {}: {e}", dir.display()));
        }
        let Some(spec) = self
            .suite
            .sequences
            .iter()
            .find(|s| s.name == cell.sequence)
        else {
            return Outcome::Failed(format!("no sequence {:?} in the suite", cell.sequence));
        };
        let sequence = match self.sequence_dir(spec) {
            Ok(s) => s,
            Err(why) => return Outcome::Missing(why),
        };
        let settings = dir.join("settings.toml");
        if let Err(e) = std::fs::write(&settings, &cell.settings) {
            return Outcome::Failed(format!("cannot write {}: {e}", settings.display()));
        }
        let input = if sequence.extension().is_some_and(|e| e == "mcap") {
            "--mcap-in"
        } else {
            "--dataset"
        };
        let (run_dir, eval_json) = (dir.join("run"), dir.join("eval.json"));
        let mut args: Vec<String> = vec![
            "run".into(),
            input.into(),
            path_text(&sequence),
            "--out".into(),
            path_text(&run_dir),
        ];
        args.extend(spec.arguments.iter().cloned());
        args.extend([
            "--config".into(),
            path_text(&settings),
            "--mode".into(),
            "lock-step".into(),
            "--quiet".into(),
        ]);
        args.extend(cell.run_arguments.iter().cloned());
        if let Err(e) = self.call(&args, &dir.join("run.log")) {
            return Outcome::Failed(e);
        }
        let mut eval_args: Vec<String> = vec![
            "eval".into(),
            "run".into(),
            input.into(),
            path_text(&sequence),
            "--run".into(),
            path_text(&run_dir),
            "--json".into(),
            path_text(&eval_json),
        ];
        eval_args.extend(spec.arguments.iter().cloned());
        if let Err(e) = self.call(&eval_args, &dir.join("eval.log")) {
            return Outcome::Failed(e);
        }
        let read = |p: &Path| -> Result<serde_json::Value, String> {
            let text = std::fs::read_to_string(p)
                .map_err(|e| format!("cannot read {}: {e}", p.display()))?;
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
        };
        let timings = read(&run_dir.join("timings.json")).unwrap_or_default();
        match (read(&run_dir.join("run.json")), read(&eval_json)) {
            (Ok(run), Ok(eval)) => Outcome::Done(Box::new(CellResult::from_outputs(
                cell,
                (&run, &timings, &eval),
                (
                    env!("CARGO_PKG_VERSION"),
                    option_env!("CNNSLAM_GIT_REVISION"),
                    started.elapsed().as_secs_f64(),
                ),
            ))),
            (Err(e), _) | (_, Err(e)) => Outcome::Failed(e),
        }
    }
}

fn path_text(p: &Path) -> String {
    p.display().to_string()
}

/// Reads every cell's state under `out` and writes `report.md`, `report.json`, `cells.csv`
/// and the charts.
fn write_report(out: &Path, suite: &Suite) -> Result<Report> {
    let (mut results, mut missing, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    for cell in suite.cells() {
        let dir = cell_dir(out, &cell);
        let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok();
        if let Some(text) = read("cell.json") {
            let result: CellResult = serde_json::from_str(&text).with_context(|| {
                format!(
                    "{}: not a finished cell's record",
                    dir.join("cell.json").display()
                )
            })?;
            results.push(result);
        } else if let Some(why) = read("missing.txt") {
            missing.push((cell.id, why));
        } else if let Some(why) = read("failed.txt") {
            failed.push((cell.id, why));
        }
    }
    let report = Report::new(suite, results, missing, failed);
    write_atomic(&out.join("report.md"), report.markdown().as_bytes())?;
    write_atomic(
        &out.join("report.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_atomic(&out.join("cells.csv"), report.csv().as_bytes())?;
    crate::bench_charts::write(&report, &out.join("charts"))?;
    Ok(report)
}

/// `bench merge`: the cells of every folder (all of the same suite) copied into `out`.
fn merge(out: &Path, dirs: &[PathBuf]) -> Result<()> {
    let mut suite_text: Option<(String, &Path)> = None;
    for d in dirs {
        let p = d.join("suite.toml");
        let text = std::fs::read_to_string(&p)
            .with_context(|| format!("{}: not a bench folder (no suite.toml)", d.display()))?;
        match &suite_text {
            Some((t, first)) if *t != text => bail!(
                "{} and {} are benches of different suites; merge only shards of one",
                first.display(),
                d.display()
            ),
            Some(_) => {}
            None => suite_text = Some((text, d)),
        }
    }
    let (text, first) = suite_text.context("give the bench folders to merge")?;
    let suite = Suite::from_toml(&text, &first.join("suite.toml").display().to_string())?;
    claim(out, &text, &first.join("suite.toml"))?;
    for cell in suite.cells() {
        let target = cell_dir(out, &cell);
        if target.join("cell.json").exists() {
            continue;
        }
        // A finished copy wins over a missing or failed one.
        let copies: Vec<PathBuf> = dirs.iter().map(|d| cell_dir(d, &cell)).collect();
        let source = copies
            .iter()
            .find(|s| s.join("cell.json").exists())
            .or_else(|| copies.iter().find(|s| s.exists()));
        if let Some(source) = source {
            let _ = std::fs::remove_dir_all(&target);
            copy_dir(source, &target)?;
        }
    }
    let report = write_report(out, &suite)?;
    say!(
        "merged {} folders: {} cells finished, {} missing, {} failed; report in {}",
        dirs.len(),
        report.results.len(),
        report.missing.len(),
        report.failed.len(),
        out.join("report.md").display()
    );
    Ok(())
}

fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("cannot create {}", to.display()))?;
    for entry in
        std::fs::read_dir(from).with_context(|| format!("cannot read {}", from.display()))?
    {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), &target).with_context(|| {
                format!(
                    "cannot copy {} to {}",
                    entry.path().display(),
                    target.display()
                )
            })?;
        }
    }
    Ok(())
}

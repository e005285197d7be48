//! The command-line spellings of cnnslam 0.1, still accepted in 0.2 with a deprecation warning
//! and removed in 0.3: `run --deterministic | --realtime | --free-running` (now `--mode`),
//! `info DIR` (now `info --dataset DIR` or `info --mcap-in BAG.mcap`) and `eval` told apart by
//! its flags (now `eval trajectory | run | predictions`). They are rewritten into the new
//! spelling before parsing, so that the rest of the program knows only one.

use std::ffi::OsString;
use std::path::Path;

/// The arguments in today's spelling, and one warning per old spelling found.
pub fn rewrite(mut args: Vec<OsString>) -> (Vec<OsString>, Vec<String>) {
    let mut warnings = Vec::new();
    let command = args.get(1).and_then(|c| c.to_str()).map(str::to_owned);
    match command.as_deref() {
        Some("run") => rewrite_mode_flags(&mut args, &mut warnings),
        Some("info") => rewrite_info_folder(&mut args, &mut warnings),
        Some("eval") => insert_eval_subcommand(&mut args, &mut warnings),
        _ => {}
    }
    (args, warnings)
}

/// `--deterministic` → `--mode lock-step`, `--realtime` → `--mode realtime`,
/// `--free-running` → `--mode free-running`.
fn rewrite_mode_flags(args: &mut Vec<OsString>, warnings: &mut Vec<String>) {
    let mut i = 2;
    while i < args.len() {
        let mode = match args[i].to_str() {
            Some("--deterministic") => Some("lock-step"),
            Some("--realtime") => Some("realtime"),
            Some("--free-running") => Some("free-running"),
            _ => None,
        };
        if let Some(mode) = mode {
            warnings.push(format!(
                "`{}` is deprecated and goes in 0.3: use `--mode {mode}`",
                args[i].to_string_lossy()
            ));
            args[i] = "--mode".into();
            args.insert(i + 1, mode.into());
            i += 1;
        }
        i += 1;
    }
}

/// `info PATH` → `info --dataset PATH`, or `info --mcap-in PATH` for a `.mcap` file.
fn rewrite_info_folder(args: &mut Vec<OsString>, warnings: &mut Vec<String>) {
    let mut i = 2;
    while i < args.len() {
        let arg = args[i].to_string_lossy();
        if arg == "--format" || arg == "--calib" || arg == "--dataset" || arg == "--mcap-in" {
            i += 2;
            continue;
        }
        if arg.starts_with('-') {
            i += 1;
            continue;
        }
        let is_bag = Path::new(&args[i])
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
        let flag = if is_bag { "--mcap-in" } else { "--dataset" };
        warnings.push(format!(
            "`cnnslam info {arg}` is deprecated and goes in 0.3: use `cnnslam info {flag} {arg}`"
        ));
        args.insert(i, flag.into());
        return;
    }
}

/// `eval --gt … --est …` → `eval trajectory …`, `eval --run …` → `eval run …`,
/// `eval --predictions …` → `eval predictions …`.
fn insert_eval_subcommand(args: &mut Vec<OsString>, warnings: &mut Vec<String>) {
    let Some(first) = args.get(2).and_then(|a| a.to_str()) else {
        return;
    };
    if !first.starts_with("--") || first == "--help" {
        return;
    }
    let has = |flag: &str| {
        args[2..].iter().any(|a| {
            a.to_str()
                .is_some_and(|a| a == flag || a.starts_with(&format!("{flag}=")))
        })
    };
    let subcommand = if has("--gt") || has("--est") {
        "trajectory"
    } else if has("--predictions") {
        "predictions"
    } else if has("--run") {
        "run"
    } else {
        return;
    };
    warnings.push(format!(
        "`cnnslam eval` without a subcommand is deprecated and goes in 0.3: use `cnnslam eval \
         {subcommand} …` (the same flags)"
    ));
    args.insert(2, subcommand.into());
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rewritten(line: &str) -> (String, usize) {
        let args = line.split(' ').map(OsString::from).collect();
        let (args, warnings) = rewrite(args);
        let text: Vec<String> = args
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        (text.join(" "), warnings.len())
    }

    #[test]
    fn old_spellings_become_new_ones_with_a_warning_each() {
        assert_eq!(
            rewritten("cnnslam run --dataset d --realtime --out o"),
            ("cnnslam run --dataset d --mode realtime --out o".into(), 1)
        );
        assert_eq!(
            rewritten("cnnslam run --deterministic --dataset d"),
            ("cnnslam run --mode lock-step --dataset d".into(), 1)
        );
        assert_eq!(
            rewritten("cnnslam info --calib c.yaml seq"),
            ("cnnslam info --calib c.yaml --dataset seq".into(), 1)
        );
        assert_eq!(
            rewritten("cnnslam info bag.MCAP"),
            ("cnnslam info --mcap-in bag.MCAP".into(), 1)
        );
        assert_eq!(
            rewritten("cnnslam eval --gt g --est e"),
            ("cnnslam eval trajectory --gt g --est e".into(), 1)
        );
        assert_eq!(
            rewritten("cnnslam eval --dataset d --run r"),
            ("cnnslam eval run --dataset d --run r".into(), 1)
        );
        assert_eq!(
            rewritten("cnnslam eval --dataset d --predictions p"),
            (
                "cnnslam eval predictions --dataset d --predictions p".into(),
                1
            )
        );
    }

    #[test]
    fn todays_spellings_pass_unchanged() {
        for line in [
            "cnnslam run --dataset d --mode realtime",
            "cnnslam info --dataset seq",
            "cnnslam info --mcap-in b.mcap",
            "cnnslam eval run --run r --dataset d",
            "cnnslam eval --help",
            "cnnslam synth --out realtime",
            "cnnslam",
        ] {
            assert_eq!(rewritten(line), (line.to_owned(), 0), "{line}");
        }
    }
}

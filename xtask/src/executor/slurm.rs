//! The Slurm executor: the runs of a grid as one job array (`OUT/.slurm/train.sh`, task
//! N = the N-th run still to do), the report as a job that starts when every task has
//! succeeded (`--dependency=afterok`, `OUT/.slurm/report.sh`), and `--wait` following
//! both through `squeue` until the grid's status is known.
//!
//! Faults: the array is submitted with `--requeue`, and a task that starts on a run
//! folder with a checkpoint resumes it (`garm train --resume`), so a preempted, killed
//! or requeued task finishes the run it started, equal to an uninterrupted one. Each task
//! leaves `OUT/.slurm/status/STAGE.ok` or `STAGE.failed` (its exit code), from which
//! `--wait` names what failed and where its log is.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use super::TrainJob;
use crate::Ctx;

/// What a submission made: the scripts' folder and, unless it was a dry run, the job ids.
#[derive(Debug, Clone)]
pub struct Submission {
    /// `OUT/.slurm`.
    pub dir: PathBuf,
    /// The runs, in task order.
    pub tasks: Vec<TrainJob>,
    /// The job array's id (`None`: dry run, or no run left to do).
    pub array_job: Option<String>,
    /// The report job's id (`None`: dry run, or not asked for).
    pub report_job: Option<String>,
}

/// `OUT/.slurm`: the scripts, the task logs (`logs/`) and the task status files.
pub fn slurm_dir(ctx: &Ctx) -> PathBuf {
    ctx.out.join(".slurm")
}

/// `text` as one shell word: single-quoted, each `'` written as `'\''`.
pub fn quote(text: &str) -> String {
    if !text.is_empty()
        && text
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"/._-=:,+@".contains(&b))
    {
        return text.to_string();
    }
    format!("'{}'", text.replace('\'', r"'\''"))
}

fn q(path: &Path) -> String {
    quote(&path.display().to_string())
}

/// What `garm train` writes into a run folder: a folder holding only these (and `*.tmp`)
/// without a checkpoint is a run killed before its first epoch, removed and started again.
const RUN_FILES: &str = "config.json|taxonomy.json|run.mcap|model.bpk|checkpoint|checkpoint.tmp|checkpoint.old|real|*.tmp";

/// The job array's script: task N runs `tasks[N]`, resuming it when its folder has a
/// checkpoint, then predicts the real photos with the finished run (`crate::real`: into
/// `OUT/.real-tmp/RUN`, renamed to `RUN/real`, its stamp written as the local stage writes it;
/// skipped when that stamp is current); it records `status/STAGE.ok` or
/// `status/STAGE.failed`.
pub fn train_script(ctx: &Ctx, tasks: &[TrainJob]) -> Result<String> {
    let dir = slurm_dir(ctx);
    let mut cases = String::new();
    for (i, job) in tasks.iter().enumerate() {
        let args: Vec<String> = job
            .args
            .iter()
            .filter(|a| a.as_str() != "--resume")
            .map(|a| quote(a))
            .collect();
        let real = match crate::real::slurm_task_real(ctx, job)? {
            Some(r) => format!(
                " REAL_STAMP={}; REAL_FP={}; REAL_TMP={}; REAL=({});",
                q(&r.stamp),
                quote(&r.fingerprint),
                q(&r.staging),
                r.args
                    .iter()
                    .map(|a| quote(a))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            None => " REAL_STAMP=; REAL_FP=; REAL_TMP=; REAL=();".to_string(),
        };
        cases.push_str(&format!(
            "    {i}) STAGE={}; RUN={}; ARGS=({});{real} ;;\n",
            quote(&job.stage),
            q(&job.run),
            args.join(" ")
        ));
    }
    Ok(format!(
        r#"#!/usr/bin/env bash
# The training runs of a GarmNet grid, one per task of a Slurm job array, written by
# `cargo xtask reproduce --executor slurm` (profile {profile}). Task N runs the N-th run
# below with the task's cores; submit it again as it is with
#   sbatch --array=0-{last} --requeue --cpus-per-task=N {script}
# A task whose run folder has a checkpoint resumes it, so a requeued or resubmitted task
# continues where the run stopped; a finished run is left as it is.
set -euo pipefail
cd {root}
STATUS={status}
case "${{SLURM_ARRAY_TASK_ID:?run this script as a task of a job array}}" in
{cases}    *) echo "no run for task $SLURM_ARRAY_TASK_ID" >&2; exit 2 ;;
esac
mkdir -p "$STATUS"
rm -f "$STATUS/$STAGE.ok" "$STATUS/$STAGE.failed"
echo "$STAGE on $(hostname), attempt ${{SLURM_RESTART_COUNT:-0}}, run $RUN"
# The finished run predicts the real photos into $RUN/real (--real-photos; none: REAL_FP
# is empty), unless its stamp says they are current.
predict_real() {{
    [ -n "$REAL_FP" ] || return 0
    if [ -f "$RUN/real/predictions.json" ] && [ "$(cat "$REAL_STAMP" 2>/dev/null)" = "$REAL_FP" ]; then
        echo "$STAGE: real photos up to date"
        return 0
    fi
    rm -rf "$REAL_TMP"
    mkdir -p "$REAL_TMP"
    {garm} --threads "${{SLURM_CPUS_PER_TASK:-1}}" "${{REAL[@]}}" || return
    rm -rf "$RUN/real"
    mv "$REAL_TMP" "$RUN/real"
    mkdir -p "$(dirname "$REAL_STAMP")"
    printf %s "$REAL_FP" > "$REAL_STAMP"
}}
finish() {{
    set +e
    predict_real
    code=$?
    set -e
    if [ "$code" = 0 ]; then
        touch "$STATUS/$STAGE.ok"
    else
        echo "$STAGE: predicting the real photos failed" >&2
        echo "$code" > "$STATUS/$STAGE.failed"
    fi
    exit "$code"
}}
if [ -f "$RUN/model.bpk" ]; then
    echo "$STAGE: already finished"
    finish
fi
RESUME=()
if [ -f "$RUN/checkpoint/state.json" ]; then
    echo "$STAGE: resuming $RUN from its last checkpoint"
    RESUME=(--resume)
elif [ -d "$RUN" ]; then
    # Killed before its first epoch ended: nothing to resume. Only a folder holding just
    # what `garm train` writes is removed.
    for f in "$RUN"/* "$RUN"/.[!.]*; do
        [ -e "$f" ] || continue
        case "$(basename "$f")" in
            {run_files}) ;;
            *) echo "$STAGE: $RUN holds $f, which garm train does not write; not replacing it" >&2
               echo 3 > "$STATUS/$STAGE.failed"; exit 3 ;;
        esac
    done
    rm -rf "$RUN"
fi
set +e
{garm} --threads "${{SLURM_CPUS_PER_TASK:-1}}" "${{ARGS[@]}}" "${{RESUME[@]}}" --quiet
code=$?
set -e
if [ "$code" = 0 ]; then
    finish
fi
echo "$code" > "$STATUS/$STAGE.failed"
exit "$code"
"#,
        profile = ctx.profile,
        last = tasks.len().saturating_sub(1),
        script = q(&dir.join("train.sh")),
        root = q(&ctx.root),
        status = q(&dir.join("status")),
        run_files = RUN_FILES,
        garm = q(&ctx.bin.join("garm")),
    ))
}

/// The report job's script: `garm-report` over the runs folder, as the local stage runs it.
pub fn report_script(ctx: &Ctx) -> String {
    let dir = slurm_dir(ctx);
    format!(
        r#"#!/usr/bin/env bash
# The report of a GarmNet grid from its run logs, written by `cargo xtask reproduce
# --executor slurm`; submitted to start when every task of the training array has
# succeeded (sbatch --dependency=afterok:ARRAY_JOB).
set -euo pipefail
cd {root}
mkdir -p {status}
rm -f {status}/report.ok
{report} --runs {out} --out {out}/report --force
touch {status}/report.ok
"#,
        root = q(&ctx.root),
        status = q(&dir.join("status")),
        report = q(&ctx.bin.join("garm-report")),
        out = q(&ctx.out),
    )
}

/// The `sbatch` options every job gets from the command line.
fn common_args(ctx: &Ctx) -> Vec<String> {
    let e = &ctx.executor;
    let mut args = Vec::new();
    if let Some(p) = &e.partition {
        args.push(format!("--partition={p}"));
    }
    args.extend(e.sbatch_args.iter().cloned());
    args
}

/// `sbatch` of the job array of `n` tasks.
pub fn array_command(ctx: &Ctx, n: usize) -> Vec<String> {
    let e = &ctx.executor;
    let dir = slurm_dir(ctx);
    let mut args = vec![
        "--parsable".to_string(),
        format!("--job-name=garmnet-{}", ctx.profile),
        format!("--array=0-{}", n.saturating_sub(1)),
        "--requeue".to_string(),
        format!("--cpus-per-task={}", e.cpus_per_task),
        format!("--output={}", dir.join("logs/train-%A_%a.out").display()),
    ];
    if let Some(t) = &e.time {
        args.push(format!("--time={t}"));
    }
    if let Some(g) = &e.gres {
        args.push(format!("--gres={g}"));
    }
    args.extend(common_args(ctx));
    args.push(dir.join("train.sh").display().to_string());
    args
}

/// `sbatch` of the report job, after `array_job` (none: it can start at once).
pub fn report_command(ctx: &Ctx, array_job: Option<&str>) -> Vec<String> {
    let dir = slurm_dir(ctx);
    let mut args = vec![
        "--parsable".to_string(),
        format!("--job-name=garmnet-{}-report", ctx.profile),
        "--cpus-per-task=1".to_string(),
        format!("--output={}", dir.join("logs/report-%j.out").display()),
    ];
    if let Some(id) = array_job {
        // A failed task makes the dependency unsatisfiable: cancel the report then.
        args.push(format!("--dependency=afterok:{id}"));
        args.push("--kill-on-invalid-dep=yes".to_string());
    }
    args.extend(common_args(ctx));
    args.push(dir.join("report.sh").display().to_string());
    args
}

fn write_script(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("cannot make {} executable", path.display()))?;
    }
    Ok(())
}

/// Runs `sbatch ARGS` and returns the job id it prints (`--parsable`: `ID` or `ID;CLUSTER`).
fn sbatch(args: &[String]) -> Result<String> {
    let out = Command::new("sbatch").args(args).output().context(
        "cannot run sbatch (is this a Slurm login node? --dry-run writes the scripts without it)",
    )?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        bail!("sbatch printed {text:?}, not a job id");
    }
    Ok(id)
}

/// Writes the scripts for `tasks` (and the report's when `with_report`) and submits them
/// (prints the commands instead with `--dry-run`).
pub fn submit(ctx: &Ctx, tasks: Vec<TrainJob>, with_report: bool) -> Result<Submission> {
    let dir = slurm_dir(ctx);
    for sub in ["logs", "status"] {
        std::fs::create_dir_all(dir.join(sub))
            .with_context(|| format!("cannot create {}", dir.join(sub).display()))?;
    }
    write_script(&dir.join("train.sh"), &train_script(ctx, &tasks)?)?;
    write_script(&dir.join("report.sh"), &report_script(ctx))?;
    for (i, job) in tasks.iter().enumerate() {
        println!("== slurm task {i}: {} -> {}", job.stage, job.run.display());
    }
    // The shell variable of the array's id stays expandable: double quotes, not single.
    let word = |a: &String| {
        if a.contains("$TRAIN_JOB") {
            format!("\"{a}\"")
        } else {
            quote(a)
        }
    };
    let line = |args: &[String]| {
        format!(
            "sbatch {}",
            args.iter().map(word).collect::<Vec<_>>().join(" ")
        )
    };
    if ctx.executor.dry_run {
        if !tasks.is_empty() {
            println!("TRAIN_JOB=$({})", line(&array_command(ctx, tasks.len())));
        }
        if with_report {
            let dep = (!tasks.is_empty()).then_some("$TRAIN_JOB");
            println!("{}", line(&report_command(ctx, dep)));
        }
        println!("dry run: scripts in {}, nothing submitted", dir.display());
        return Ok(Submission {
            dir,
            tasks,
            array_job: None,
            report_job: None,
        });
    }
    let array_job = if tasks.is_empty() {
        println!("== slurm: every run is finished, no training job");
        None
    } else {
        let id = sbatch(&array_command(ctx, tasks.len()))?;
        println!(
            "== slurm: training array job {id} ({} tasks; logs {}/logs/train-{id}_N.out)",
            tasks.len(),
            dir.display()
        );
        Some(id)
    };
    let report_job = if with_report {
        let id = sbatch(&report_command(ctx, array_job.as_deref()))?;
        println!(
            "== slurm: report job {id} (after the array; log {}/logs/report-{id}.out)",
            dir.display()
        );
        Some(id)
    } else {
        None
    };
    Ok(Submission {
        dir,
        tasks,
        array_job,
        report_job,
    })
}

/// Whether any of `jobs` is still in the queue (`squeue -h -j IDS`).
fn queued(jobs: &[&str]) -> Result<bool> {
    let out = Command::new("squeue")
        .args(["-h", "-o", "%i %T", "-j", &jobs.join(",")])
        .output()
        .context("cannot run squeue")?;
    // squeue fails for ids the controller has already forgotten: none queued then.
    Ok(out.status.success() && !String::from_utf8_lossy(&out.stdout).trim().is_empty())
}

/// Blocks until the submission's jobs have left the queue; then succeeds when every task
/// and the report have succeeded, else names each task that did not, with its log.
pub fn wait(ctx: &Ctx, sub: &Submission) -> Result<()> {
    let jobs: Vec<&str> = [&sub.array_job, &sub.report_job]
        .into_iter()
        .flatten()
        .map(String::as_str)
        .collect();
    if jobs.is_empty() {
        return Ok(());
    }
    let started = Instant::now();
    let poll = Duration::from_secs(ctx.executor.poll_secs);
    while queued(&jobs)? {
        std::thread::sleep(poll);
    }
    let problems = grid_problems(sub);
    if !problems.is_empty() {
        bail!(
            "the grid did not finish:\n  {}\nrun the same command again: finished runs are \
             skipped, interrupted ones resume",
            problems.join("\n  ")
        );
    }
    println!(
        "== slurm: the grid finished ({:.0} s waited)",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// What did not succeed once the submission's jobs have left the queue, one sentence
/// each: every task without its `.ok` status (failed with its exit code, or never
/// finished) with its log, then the report job.
pub fn grid_problems(sub: &Submission) -> Vec<String> {
    let status = sub.dir.join("status");
    let mut problems = Vec::new();
    for (i, job) in sub.tasks.iter().enumerate() {
        let log = match &sub.array_job {
            Some(id) => sub.dir.join(format!("logs/train-{id}_{i}.out")),
            None => sub.dir.join("logs"),
        };
        if status.join(format!("{}.ok", job.stage)).exists() {
            continue;
        }
        let failed = status.join(format!("{}.failed", job.stage));
        let how = match std::fs::read_to_string(&failed) {
            Ok(code) => format!("failed with exit code {}", code.trim()),
            Err(_) => "did not finish (cancelled, or killed past its time limit)".to_string(),
        };
        problems.push(format!(
            "task {i} ({}) {how}; log {}",
            job.stage,
            log.display()
        ));
    }
    if sub.report_job.is_some() && !status.join("report.ok").exists() {
        let log = sub
            .report_job
            .as_ref()
            .map(|id| sub.dir.join(format!("logs/report-{id}.out")));
        problems.push(match (problems.is_empty(), log) {
            (true, Some(log)) => format!("the report job failed; log {}", log.display()),
            _ => "the report job did not run (a task failed)".to_string(),
        });
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pipeline;
    use crate::executor::{ExecutorArgs, ExecutorKind};

    /// A context of the tiny profile writing into `out`, its binaries in `bin`.
    fn ctx(out: &Path, bin: &Path, executor: ExecutorArgs) -> Ctx {
        crate::context(&Pipeline {
            executor,
            ..crate::real::tests::pipeline(out, bin, None)
        })
        .unwrap()
    }

    fn slurm() -> ExecutorArgs {
        ExecutorArgs {
            executor: ExecutorKind::Slurm,
            ..ExecutorArgs::default()
        }
    }

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("xtask-slurm-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn words_are_quoted_only_when_the_shell_needs_it() {
        assert_eq!(quote("/runs/tiny/base-s0"), "/runs/tiny/base-s0");
        assert_eq!(quote("--time=02:00:00"), "--time=02:00:00");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
        assert_eq!(quote(""), "''");
        assert_eq!(quote("$HOME"), "'$HOME'");
    }

    #[test]
    fn sbatch_lines_carry_the_options_and_the_dependency() {
        let dir = temp("lines");
        let c = ctx(
            &dir.join("out"),
            &dir,
            ExecutorArgs {
                partition: Some("cpu".into()),
                time: Some("01:00:00".into()),
                gres: Some("gpu:1".into()),
                cpus_per_task: 4,
                sbatch_args: vec!["--account=lab".into()],
                ..slurm()
            },
        );
        let array = array_command(&c, 8);
        for want in [
            "--array=0-7",
            "--requeue",
            "--cpus-per-task=4",
            "--time=01:00:00",
            "--gres=gpu:1",
            "--partition=cpu",
            "--account=lab",
        ] {
            assert!(array.iter().any(|a| a == want), "{want} not in {array:?}");
        }
        assert!(array.last().unwrap().ends_with(".slurm/train.sh"));
        let report = report_command(&c, Some("41"));
        assert!(
            report.contains(&"--dependency=afterok:41".to_string()),
            "{report:?}"
        );
        assert!(report.contains(&"--kill-on-invalid-dep=yes".to_string()));
        // The report needs neither the array's time limit nor its GPU.
        assert!(
            !report
                .iter()
                .any(|a| a.starts_with("--gres") || a.starts_with("--time"))
        );
        assert!(
            !report_command(&c, None)
                .iter()
                .any(|a| a.starts_with("--dependency"))
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn slurm_options_with_the_local_executor_are_refused() {
        let local = ExecutorArgs {
            wait: true,
            ..ExecutorArgs::default()
        };
        assert_eq!(
            local.check().unwrap_err().to_string(),
            "--wait is an option of --executor slurm"
        );
        assert!(slurm().check().is_ok());
    }

    /// The task script run by bash as Slurm would run task N, with a stand-in `garm` that
    /// records its arguments and finishes the run: a fresh run starts without `--resume`,
    /// one with a checkpoint resumes, one killed before its first checkpoint starts again,
    /// a finished one is left alone, and a folder holding a foreign file is refused. Every
    /// finished run then predicts the real photos into `RUN/real` with the stamp the local
    /// stage writes, and a second task of a run with current predictions predicts nothing.
    #[test]
    fn the_task_script_resumes_restarts_and_refuses_as_documented() {
        let dir = temp("script");
        let bin = dir.join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        let fake = bin.join("garm");
        std::fs::write(
            &fake,
            "#!/usr/bin/env bash\n\
             echo \"$*\" >> \"$FAKE_LOG\"\n\
             case \" $* \" in *\" predict \"*) predict=1 ;; *) predict= ;; esac\n\
             while [ \"$1\" != --out ]; do shift; done\n\
             if [ -n \"$predict\" ]; then echo '{}' > \"$2\"; exit 0; fi\n\
             mkdir -p \"$2\" && touch \"$2/model.bpk\"\n",
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
        let out = dir.join("out");
        let c = ctx(&out, &bin, slurm());
        let c2 = ctx(&out, &bin, slurm());
        let runs: Vec<TrainJob> = ["a", "b", "c", "d", "e"]
            .iter()
            .map(|n| TrainJob {
                stage: format!("train-{n}"),
                run: out.join(n),
                args: vec![
                    "train".into(),
                    "--out".into(),
                    out.join(n).display().to_string(),
                    "--resume".into(),
                ],
            })
            .collect();
        std::fs::create_dir_all(out.join("b/checkpoint")).unwrap();
        std::fs::write(out.join("b/checkpoint/state.json"), "{}").unwrap();
        std::fs::create_dir_all(out.join("c")).unwrap();
        std::fs::write(out.join("c/run.mcap"), "killed early").unwrap();
        std::fs::create_dir_all(out.join("d")).unwrap();
        std::fs::write(out.join("d/model.bpk"), "done").unwrap();
        std::fs::create_dir_all(out.join("e")).unwrap();
        std::fs::write(out.join("e/notes.txt"), "mine").unwrap();
        let sub = submit(
            &Ctx {
                executor: ExecutorArgs {
                    dry_run: true,
                    ..slurm()
                },
                ..c
            },
            runs,
            true,
        )
        .unwrap();
        let log = dir.join("garm.log");
        let task = |i: usize| {
            Command::new("bash")
                .arg(sub.dir.join("train.sh"))
                .env("SLURM_ARRAY_TASK_ID", i.to_string())
                .env("SLURM_CPUS_PER_TASK", "3")
                .env("FAKE_LOG", &log)
                .output()
                .unwrap()
        };
        let codes: Vec<Option<i32>> = (0..5).map(|i| task(i).status.code()).collect();
        assert_eq!(codes, [Some(0), Some(0), Some(0), Some(0), Some(3)]);
        let calls = std::fs::read_to_string(&log).unwrap();
        let (predicts, lines): (Vec<&str>, Vec<&str>) =
            calls.lines().partition(|l| l.contains(" predict "));
        // Three trainings (d was finished, e refused), each with the task's cores; only b
        // resumes.
        assert_eq!(lines.len(), 3, "{calls}");
        assert!(
            lines
                .iter()
                .all(|l| l.starts_with("--threads 3 train --out"))
        );
        // Four predictions of the real photos (a, b, c after training, d finished before),
        // each into its staging folder OUT/.real-tmp/RUN, renamed into RUN/real with the
        // local stamp.
        assert_eq!(predicts.len(), 4, "{calls}");
        for (n, call) in ["a", "b", "c", "d"].iter().zip(&predicts) {
            let run = out.join(n).display().to_string();
            assert!(
                call.starts_with("--threads 3 --backend cpu predict --run "),
                "{call}"
            );
            let staging = out.join(".real-tmp").join(n).display().to_string();
            assert!(call.contains(&format!("--run {run} ")), "{call}");
            assert!(
                call.contains(&format!("--out {staging}/predictions.json")),
                "{call}"
            );
            assert!(
                call.contains("--decode per-class") && call.contains("--ctu "),
                "{call}"
            );
            assert!(out.join(n).join("real/predictions.json").is_file(), "{n}");
            assert!(!out.join(".real-tmp").join(n).exists(), "{n}");
            let stamp = out.join(format!(".stamps/real-{n}.stamp"));
            let want = crate::real::slurm_task_real(&c2, &sub.tasks["abcd".find(n).unwrap()])
                .unwrap()
                .unwrap();
            assert_eq!(stamp, want.stamp);
            assert_eq!(std::fs::read_to_string(&stamp).unwrap(), want.fingerprint);
        }
        // The same task again: trained and predicted, it calls garm no more.
        assert_eq!(task(0).status.code(), Some(0));
        assert_eq!(std::fs::read_to_string(&log).unwrap(), calls);
        assert!(!lines[0].contains("--resume") && lines[1].ends_with("--resume --quiet"));
        assert!(!lines[2].contains("--resume"), "c starts again");
        assert!(
            !out.join("c/run.mcap").exists(),
            "the killed run's log was cleared"
        );
        assert_eq!(
            std::fs::read_to_string(out.join("d/model.bpk")).unwrap(),
            "done"
        );
        assert!(out.join("e/notes.txt").is_file());
        let status = sub.dir.join("status");
        for n in ["a", "b", "c", "d"] {
            assert!(status.join(format!("train-{n}.ok")).is_file(), "{n}");
        }
        assert_eq!(
            std::fs::read_to_string(status.join("train-e.failed"))
                .unwrap()
                .trim(),
            "3"
        );
        // A task number past the array is an error, not a silent success.
        assert_eq!(task(9).status.code(), Some(2));
        // What --wait says after the jobs left the queue: e failed, with its log; the
        // report did not run.
        let waited = Submission {
            array_job: Some("41".into()),
            report_job: Some("42".into()),
            ..sub
        };
        let problems = grid_problems(&waited);
        assert_eq!(problems.len(), 2, "{problems:?}");
        assert!(problems[0].starts_with("task 4 (train-e) failed with exit code 3; log "));
        assert!(
            problems[0].ends_with("logs/train-41_4.out"),
            "{}",
            problems[0]
        );
        assert_eq!(problems[1], "the report job did not run (a task failed)");
        std::fs::remove_file(waited.dir.join("status/train-a.ok")).unwrap();
        let problems = grid_problems(&waited);
        assert!(
            problems[0].starts_with("task 0 (train-a) did not finish"),
            "{problems:?}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

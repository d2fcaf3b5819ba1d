//! `stopgo slurm`: a batch as a Slurm array job of shards plus a merge job.
//!
//! stopgo does not schedule anything itself. This command writes, under
//! `OUT/slurm/`, the batch's scenario (normalised, with every override
//! applied, so that editing the original file later cannot change the
//! batch), `array.sh` (an sbatch array, task I running `stopgo mc
//! --shard I/N --resume` into `OUT/shards/I`), `merge.sh` (`stopgo merge`
//! of `OUT/shards/*` into `OUT`) and `resubmit.sh` (the array tasks given
//! as its argument, then the merge again). With `--submit` it runs
//! `sbatch` for the array and for the merge with
//! `--dependency=afterok:<array job id>` and prints both job ids; without,
//! it prints the commands it would run. A task that fails leaves its shard
//! resumable (the checkpoint keeps every finished run) and prints the
//! resubmit command in its log.

use crate::batch::{batch_identity, units};
use crate::checkpoint::Shard;
use crate::cli::{ScenarioArgs, folder_of, load_plan};
use crate::error::InputError;
use crate::outdir::check_folder_or;
use crate::output::{prepare_out_dir, write_atomic};
use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `stopgo slurm`.
#[derive(Debug, Args)]
pub struct SlurmArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Array tasks, one shard each (1 to the batch's runs x arms).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub shards: u32,
    /// Output folder: the merged results, with shards/ and slurm/ inside.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Slurm partition (default: the cluster's default partition).
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// Time limit of each task and of the merge, in Slurm's format (e.g. 2:00:00).
    #[arg(long, value_name = "T")]
    pub time: Option<String>,
    /// CPUs of each task, which runs that many worker threads.
    #[arg(long, value_name = "C", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub cpus_per_task: u32,
    /// Submit with sbatch and print the job ids (default: print what would be run).
    #[arg(long)]
    pub submit: bool,
}

/// `text` quoted for a POSIX shell.
pub fn shell_quote(text: &str) -> String {
    if !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=@%+,".contains(c))
    {
        text.to_string()
    } else {
        format!("'{}'", text.replace('\'', "'\\''"))
    }
}

fn quote_path(p: &Path) -> String {
    shell_quote(&p.display().to_string())
}

/// A Slurm option value: one line, no shell or `#SBATCH` surprises.
fn check_option(field: &str, value: &str) -> Result<()> {
    if value.is_empty()
        || !value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.:,+".contains(c))
    {
        return Err(InputError::field(
            field,
            format_args!("{:?}", value.chars().take(200).collect::<String>()),
            "letters, digits and - _ . : , + (a Slurm partition name or time limit)",
        )
        .into());
    }
    Ok(())
}

/// The scripts of a Slurm submission.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Scripts {
    /// `array.sh`.
    pub array: String,
    /// `merge.sh`.
    pub merge: String,
    /// `resubmit.sh`.
    pub resubmit: String,
}

/// Where things go under `out`.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The merged results.
    pub out: PathBuf,
    /// `out/slurm`: scenario, scripts, logs.
    pub slurm: PathBuf,
    /// `out/shards`: one folder per task.
    pub shards: PathBuf,
}

impl Layout {
    /// The layout under `out` (made absolute, since jobs start elsewhere).
    pub fn new(out: &Path) -> Result<Self> {
        let out = std::path::absolute(out)
            .with_context(|| format!("resolving --out {}", out.display()))?;
        Ok(Self {
            slurm: out.join("slurm"),
            shards: out.join("shards"),
            out,
        })
    }
}

/// The scripts for `shards` tasks of the batch in `layout`, run by the
/// stopgo binary `stopgo`.
pub fn scripts(
    args: &SlurmArgs,
    name: &str,
    batch: u64,
    stopgo: &Path,
    layout: &Layout,
) -> Scripts {
    let n = args.shards;
    let mut common = String::new();
    if let Some(p) = &args.partition {
        common.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &args.time {
        common.push_str(&format!("#SBATCH --time={t}\n"));
    }
    let stopgo = quote_path(stopgo);
    let scenario = quote_path(&layout.slurm.join("scenario.toml"));
    let shards = quote_path(&layout.shards);
    let resubmit = quote_path(&layout.slurm.join("resubmit.sh"));
    let c = args.cpus_per_task;
    let array = format!(
        "#!/bin/bash\n\
         # stopgo batch {batch:016x} ({name}): shard $SLURM_ARRAY_TASK_ID of {n}, written by `stopgo slurm`.\n\
         #SBATCH --job-name=stopgo-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --cpus-per-task={c}\n\
         #SBATCH --output={log}\n\
         {common}\
         set -u\n\
         i=$SLURM_ARRAY_TASK_ID\n\
         if ! {stopgo} mc {scenario} --shard \"$i/{n}\" --threads {c} --out {shards}/\"$i\" --resume; then\n\
         \x20 echo \"stopgo: shard $i/{n} failed; its folder keeps every finished run. Resubmit it and the merge with:\" >&2\n\
         \x20 echo \"  bash {resubmit_q} $i\" >&2\n\
         \x20 exit 1\n\
         fi\n",
        last = n - 1,
        log = layout.slurm.join("shard-%a.log").display(),
        resubmit_q = resubmit.replace('"', "\\\""),
    );
    let merge = format!(
        "#!/bin/bash\n\
         # stopgo batch {batch:016x} ({name}): merges the {n} shards, written by `stopgo slurm`.\n\
         #SBATCH --job-name=stopgo-{name}-merge\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={log}\n\
         {common}\
         set -u\n\
         exec {stopgo} merge --out {out} {shards}'/*'\n",
        log = layout.slurm.join("merge.log").display(),
        out = quote_path(&layout.out),
    );
    let array_q = quote_path(&layout.slurm.join("array.sh"));
    let merge_q = quote_path(&layout.slurm.join("merge.sh"));
    let resubmit = format!(
        "#!/bin/bash\n\
         # Resubmits array tasks of stopgo batch {batch:016x} ({name}) and the merge after them.\n\
         # Usage: bash resubmit.sh TASKS   (Slurm's --array syntax, e.g. 2 or 1,3 or 0-{last})\n\
         set -euo pipefail\n\
         tasks=${{1:?which array tasks to resubmit, e.g. 2 or 1,3}}\n\
         array=$(sbatch --parsable --array=\"$tasks\" {array_q})\n\
         array=${{array%%;*}}\n\
         merge=$(sbatch --parsable --dependency=afterok:\"$array\" --kill-on-invalid-dep=yes {merge_q})\n\
         echo \"array job $array (tasks $tasks), merge job ${{merge%%;*}}\"\n",
        last = n - 1,
    );
    Scripts {
        array,
        merge,
        resubmit,
    }
}

/// Runs `sbatch --parsable ARGS` and returns the job id.
fn sbatch(args: &[String]) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .context("running sbatch (is Slurm installed and on the PATH?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id: {:?}", text.trim());
    }
    Ok(id)
}

/// Runs `stopgo slurm`.
pub fn cmd_slurm(args: &SlurmArgs) -> Result<()> {
    let plan = load_plan(&args.scenario)?;
    if u64::from(args.shards) > units(&plan) {
        return Err(InputError::field(
            "--shards",
            args.shards,
            format_args!(
                "1 to {} (the batch's runs x arms, so that no shard is empty)",
                units(&plan)
            ),
        )
        .into());
    }
    for (field, value) in [("--partition", &args.partition), ("--time", &args.time)] {
        if let Some(v) = value {
            check_option(field, v)?;
        }
    }
    let layout = Layout::new(&args.out)?;
    // Refused now rather than by the merge job after the tasks' work: a
    // folder (or a shard folder in it) of another batch.
    let allowed = "another --out (or removing them)";
    check_folder_or(&layout.out, &folder_of(&plan, "mc")?, false, allowed)?;
    for i in 0..args.shards {
        let shard = Shard {
            index: i,
            count: args.shards,
        };
        let now = folder_of(&plan, &format!("mc --shard {shard}"))?;
        check_folder_or(&layout.shards.join(i.to_string()), &now, false, allowed)?;
    }
    prepare_out_dir(&layout.out)?;
    prepare_out_dir(&layout.slurm)?;
    prepare_out_dir(&layout.shards)?;
    let identity = batch_identity(&plan)?;
    // The tasks read the scenario from here; it must be the same batch.
    let scenario_file = layout.slurm.join("scenario.toml");
    write_atomic(&scenario_file, identity.scenario_toml().as_bytes())?;
    let reread = load_plan(&ScenarioArgs {
        scenario: scenario_file.display().to_string(),
        set: Vec::new(),
        seed: None,
        runs: None,
    })?;
    if batch_identity(&reread)? != identity {
        bail!(
            "{} does not read back as the same batch (a bug: please report it with the scenario)",
            scenario_file.display()
        );
    }
    let stopgo = std::env::current_exe().context("locating the stopgo binary")?;
    let s = scripts(args, &plan.scenario.name, identity.hash(), &stopgo, &layout);
    let array = layout.slurm.join("array.sh");
    let merge = layout.slurm.join("merge.sh");
    let resubmit = layout.slurm.join("resubmit.sh");
    write_atomic(&array, s.array.as_bytes())?;
    write_atomic(&merge, s.merge.as_bytes())?;
    write_atomic(&resubmit, s.resubmit.as_bytes())?;
    let n = args.shards;
    if !args.submit {
        println!(
            "wrote {} and {} for batch {:016x} ({} runs in {n} shards); to submit:",
            array.display(),
            merge.display(),
            identity.hash(),
            units(&plan)
        );
        println!("  array=$(sbatch --parsable {})", quote_path(&array));
        println!(
            "  sbatch --parsable --dependency=afterok:\"${{array%%;*}}\" --kill-on-invalid-dep=yes {}",
            quote_path(&merge)
        );
        println!("(or run this command again with --submit)");
        return Ok(());
    }
    let array_id = sbatch(&[array.display().to_string()])?;
    let merge_id = sbatch(&[
        format!("--dependency=afterok:{array_id}"),
        "--kill-on-invalid-dep=yes".into(),
        merge.display().to_string(),
    ])?;
    println!("array job {array_id}");
    println!("merge job {merge_id}");
    println!(
        "batch {:016x}: {n} tasks into {}, merged into {} when all succeed",
        identity.hash(),
        layout.shards.display(),
        layout.out.display()
    );
    println!(
        "if a task fails, its shard keeps its finished runs: resubmit it and the merge with \
         `bash {} TASK`",
        quote_path(&resubmit)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_survives_the_shell() {
        assert_eq!(shell_quote("out/a-b.toml"), "out/a-b.toml");
        assert_eq!(shell_quote("it's here"), "'it'\\''s here'");
        assert_eq!(shell_quote(""), "''");
    }

    #[test]
    fn slurm_options_are_one_plain_word() {
        assert!(check_option("--time", "2:00:00").is_ok());
        assert!(check_option("--partition", "debug").is_ok());
        for bad in ["a b", "x\n#SBATCH --mem=1", "$(id)", ""] {
            assert!(check_option("--partition", bad).is_err(), "{bad:?}");
        }
    }
}

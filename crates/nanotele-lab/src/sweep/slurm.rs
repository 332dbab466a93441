//! `nanotele sweep ... --emit-slurm FILE`: an sbatch script that runs the sweep as a Slurm job
//! array, one task per shard, and a merge job that runs when every shard has succeeded.
//!
//! Submit it with `bash FILE` (outside a job it queues itself as the array, then the merge with
//! `--dependency=afterok`), or queue the array by hand with `sbatch FILE`. Inside the array each
//! task runs `nanotele sweep ARGS --shard $SLURM_ARRAY_TASK_ID/N --out OUT/shard-I`; the merge
//! runs `nanotele sweep-merge OUT/shard-* --out OUT`.

use crate::output::{OutputError, write_atomic};
use std::path::Path;

/// Quote `s` for a POSIX shell.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The script's text: `exe` is the `nanotele` binary, `args` the sweep's arguments (without
/// `--out`, `--shard`, `--emit-slurm`), `out` the sweep folder, `shards` the array's size.
pub fn script(exe: &Path, args: &[String], out: &Path, shards: usize) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let args: Vec<String> = args.iter().map(|a| shell_quote(a)).collect();
    format!(
        r#"#!/bin/bash
# A nanotele sweep as a Slurm job array of {shards} shards and a merge job after them.
# Submit with `bash THIS_FILE` (or queue the array alone with `sbatch THIS_FILE`).
#SBATCH --job-name=nanotele-sweep
#SBATCH --array=0-{last}
#SBATCH --ntasks=1
#SBATCH --output={logs}/shard-%a.out
set -euo pipefail
NANOTELE={exe}
OUT={out}
N={shards}
SCRIPT="$(readlink -f "${{BASH_SOURCE[0]}}")"
if [ "${{1:-}}" = merge ]; then
  exec "$NANOTELE" sweep-merge "$OUT"/shard-* --out "$OUT"
fi
if [ -z "${{SLURM_ARRAY_TASK_ID:-}}" ]; then
  mkdir -p "$OUT/logs"
  array=$(sbatch --parsable "$SCRIPT")
  array=${{array%%;*}}
  merge=$(sbatch --parsable --job-name=nanotele-merge --dependency=afterok:"$array" \
    --output="$OUT/logs/merge.out" --wrap="bash $SCRIPT merge")
  echo "submitted array $array and merge ${{merge%%;*}}"
  exit 0
fi
exec "$NANOTELE" sweep {args} --shard "$SLURM_ARRAY_TASK_ID/$N" --out "$OUT/shard-$SLURM_ARRAY_TASK_ID"
"#,
        last = shards.saturating_sub(1),
        logs = out.join("logs").display(),
        exe = q(exe),
        out = q(out),
        args = args.join(" "),
    )
}

/// Write the script to `path` (executable).
pub fn emit(path: &Path, text: &str) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        std::io::Write::write_all(w, text.as_bytes()).map_err(|e| e.to_string())
    })?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_and_array_size() {
        assert_eq!(shell_quote("a=b"), "a=b");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        let s = script(
            Path::new("/bin/nanotele"),
            &["--study".into(), "zwidth".into()],
            Path::new("/tmp/o"),
            4,
        );
        assert!(s.contains("#SBATCH --array=0-3"));
        assert!(s.contains("sweep --study zwidth --shard"));
        assert!(s.contains("--dependency=afterok"));
    }
}

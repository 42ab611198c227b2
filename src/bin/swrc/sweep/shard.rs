//! Which slice of a sweep's grid one process runs (`--shard K/N`, or the index a cluster
//! scheduler gives its array tasks), and the balanced assignment of points to slices.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use swrc::config::{Backend, TaskKind, ValidConfig};
use swrc::{Error, Result};

/// Slice `index` (0-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// Environment variables a shard index or count may come from.
pub const SLURM_INDEX: &str = "SLURM_ARRAY_TASK_ID";
pub const SLURM_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// Kubernetes Indexed Jobs give only the index: the count comes from `--shard-count` or
/// [`COUNT_VAR`].
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";
pub const COUNT_VAR: &str = "SWRC_SHARD_COUNT";

const SHARD_FORM: &str =
    "K/N with whole numbers 0 <= K < N (K is 0-based: 0/4 is the first of 4 shards)";

fn whole(field: &str, text: &str, allowed: &str) -> Result<usize> {
    text.trim()
        .parse()
        .map_err(|_| Error::invalid(field, text, allowed))
}

/// The shard this process runs: `--shard K/N` wins; else `SLURM_ARRAY_TASK_ID` with
/// `SLURM_ARRAY_TASK_COUNT`; else `JOB_COMPLETION_INDEX` with `--shard-count` or
/// `SWRC_SHARD_COUNT` (either also overrides Slurm's count). `None`: the whole grid.
/// `env` looks a variable up (empty counts as unset).
///
/// # Errors
/// A value that is not a whole number, K >= N, N = 0, an index without a count or a count
/// without an index, naming the flag or variable.
pub fn resolve(
    flag: Option<&str>,
    count_flag: Option<&str>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Option<Shard>> {
    let env = |name: &str| env(name).filter(|v| !v.trim().is_empty());
    if let Some(text) = flag {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| Error::invalid("--shard", text, SHARD_FORM))?;
        let refuse = |_| Error::invalid("--shard", text, SHARD_FORM);
        let k: usize = k.trim().parse().map_err(refuse)?;
        let n: usize = n.trim().parse().map_err(refuse)?;
        if n == 0 || k >= n {
            return Err(Error::invalid("--shard", text, SHARD_FORM));
        }
        return Ok(Some(Shard { index: k, count: n }));
    }
    let count_given = match count_flag {
        Some(t) => Some((
            "--shard-count",
            whole("--shard-count", t, "a whole number of shards >= 1")?,
        )),
        None => match env(COUNT_VAR) {
            Some(t) => Some((
                COUNT_VAR,
                whole(COUNT_VAR, &t, "a whole number of shards >= 1")?,
            )),
            None => None,
        },
    };
    let (index_var, index_text, count) = if let Some(t) = env(SLURM_INDEX) {
        let count = match count_given {
            Some(c) => c,
            None => {
                let c = env(SLURM_COUNT).ok_or_else(|| {
                    Error::invalid(
                        SLURM_COUNT,
                        "(unset)",
                        &format!(
                            "the number of array tasks, with {SLURM_INDEX} = {t} (or --shard-count)"
                        ),
                    )
                })?;
                (
                    SLURM_COUNT,
                    whole(SLURM_COUNT, &c, "a whole number of array tasks >= 1")?,
                )
            }
        };
        (SLURM_INDEX, t, count)
    } else if let Some(t) = env(K8S_INDEX) {
        let count = count_given.ok_or_else(|| {
            Error::invalid(
                "--shard-count",
                "(unset)",
                &format!(
                    "the number of shards (--shard-count or {COUNT_VAR}) with {K8S_INDEX} = {t}"
                ),
            )
        })?;
        (K8S_INDEX, t, count)
    } else {
        if let Some((name, n)) = count_given {
            return Err(Error::invalid(
                name,
                n,
                &format!(
                    "a count together with an index: --shard K/N, {SLURM_INDEX} or {K8S_INDEX}"
                ),
            ));
        }
        return Ok(None);
    };
    let (count_name, n) = count;
    if n == 0 {
        return Err(Error::invalid(count_name, n, "a number of shards >= 1"));
    }
    let allowed = format!(
        "a whole number 0 <= K < {n} ({count_name} = {n}; indices are 0-based: Slurm --array=0-{})",
        n - 1
    );
    let k = whole(index_var, &index_text, &allowed)?;
    if k >= n {
        return Err(Error::invalid(index_var, k, &allowed));
    }
    Ok(Some(Shard { index: k, count: n }))
}

/// The expected cost of one grid point, in arbitrary units that only compare within a
/// sweep: the device and the least-squares readout both grow with the steps and the
/// features (Np Nv, or twice that), the micromagnetic film with its cells too.
pub fn point_cost(cfg: &ValidConfig, tasks: &[String]) -> u128 {
    let features = cfg.readout.count(cfg.np, cfg.nv).max(1) as u128;
    let film = match cfg.backend {
        Backend::Llg => (cfg.mesh as u128).pow(2).max(1),
        _ => 1,
    };
    tasks
        .iter()
        .map(|t| {
            // IPC scores on the training steps, without a test block.
            let steps = match TaskKind::parse(t) {
                Ok(TaskKind::Ipc) => cfg.burn_in + cfg.train,
                _ => cfg.total_steps(),
            };
            (steps.max(1) as u128) * features * film
        })
        .sum()
}

/// The shard of each point: greedy longest-processing-time, the most expensive point
/// first (ties by grid index) onto the least loaded shard (ties by shard index). The
/// same costs and count give the same assignment in every process; no shard ends more
/// than one point's cost above another.
pub fn assign(costs: &[u128], count: usize) -> Vec<usize> {
    let count = count.max(1);
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].cmp(&costs[a]).then(a.cmp(&b)));
    let mut loads: BinaryHeap<Reverse<(u128, usize)>> =
        (0..count).map(|s| Reverse((0, s))).collect();
    let mut shard = vec![0; costs.len()];
    for i in order {
        if let Some(Reverse((load, s))) = loads.pop() {
            shard[i] = s;
            loads.push(Reverse((load + costs[i], s)));
        }
    }
    shard
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
    }

    fn shard(index: usize, count: usize) -> Option<Shard> {
        Some(Shard { index, count })
    }

    #[test]
    fn assignment_is_disjoint_covering_deterministic_and_balanced() {
        // Costs as a grid over np x nv would give them, with many ties.
        let costs: Vec<u128> = (0..37u128)
            .map(|i| 1 + (i % 5) * (i % 3) * 100 + i % 2)
            .collect();
        for count in [1, 2, 3, 4, 7, 40] {
            let a = assign(&costs, count);
            assert_eq!(a, assign(&costs, count), "deterministic");
            // Each point has exactly one shard, a valid one.
            assert_eq!(a.len(), costs.len());
            assert!(a.iter().all(|&s| s < count));
            let mut loads = vec![0u128; count];
            for (i, &s) in a.iter().enumerate() {
                loads[s] += costs[i];
            }
            assert_eq!(loads.iter().sum::<u128>(), costs.iter().sum::<u128>());
            let (max, min) = (loads.iter().max().unwrap(), loads.iter().min().unwrap());
            let biggest = costs.iter().max().unwrap();
            assert!(max - min <= *biggest, "{count} shards: loads {loads:?}");
        }
    }

    #[test]
    fn expensive_points_are_spread_not_dealt_in_grid_order() {
        // Round-robin by index would put both expensive points (0 and 2) on shard 0.
        let a = assign(&[100, 1, 100, 1], 2);
        assert_ne!(a[0], a[2], "{a:?}");
        assert_eq!(a, vec![0, 0, 1, 1]);
    }

    #[test]
    fn flag_wins_then_slurm_then_indexed_jobs() {
        let slurm = env(&[(SLURM_INDEX, "2"), (SLURM_COUNT, "5"), (K8S_INDEX, "1")]);
        assert_eq!(resolve(Some("1/4"), None, &slurm).unwrap(), shard(1, 4));
        assert_eq!(resolve(None, None, &slurm).unwrap(), shard(2, 5));
        assert_eq!(resolve(None, Some("3"), &slurm).unwrap(), shard(2, 3));
        let k8s = env(&[(K8S_INDEX, "1"), (COUNT_VAR, "3")]);
        assert_eq!(resolve(None, None, &k8s).unwrap(), shard(1, 3));
        assert_eq!(resolve(None, Some("2"), &k8s).unwrap(), shard(1, 2));
        assert_eq!(
            resolve(None, None, env(&[(SLURM_INDEX, "")])).unwrap(),
            None
        );
        assert_eq!(resolve(None, None, env(&[])).unwrap(), None);
    }

    #[test]
    fn bad_values_name_the_flag_or_variable() {
        let none = || env(&[]);
        for (flag, needle) in [
            ("4/4", "invalid --shard = 4/4"),
            ("0/0", "invalid --shard = 0/0"),
            ("1", "invalid --shard = 1"),
            ("a/b", "invalid --shard = a/b"),
            ("-1/4", "invalid --shard = -1/4"),
            ("1/4/2", "invalid --shard = 1/4/2"),
        ] {
            let e = resolve(Some(flag), None, none()).unwrap_err().to_string();
            assert!(
                e.contains(needle) && e.contains("0 <= K < N"),
                "{flag}: {e}"
            );
        }
        let e = |c: Option<&str>, vars: &[(&str, &str)]| {
            resolve(None, c, env(vars)).unwrap_err().to_string()
        };
        assert!(
            e(None, &[(SLURM_INDEX, "4"), (SLURM_COUNT, "4")]).contains("SLURM_ARRAY_TASK_ID = 4")
        );
        assert!(
            e(None, &[(SLURM_INDEX, "x"), (SLURM_COUNT, "4")]).contains("SLURM_ARRAY_TASK_ID = x")
        );
        assert!(e(None, &[(SLURM_INDEX, "1")]).contains("SLURM_ARRAY_TASK_COUNT"));
        assert!(
            e(None, &[(SLURM_INDEX, "0"), (SLURM_COUNT, "0")])
                .contains("SLURM_ARRAY_TASK_COUNT = 0")
        );
        assert!(e(None, &[(K8S_INDEX, "1")]).contains("--shard-count"));
        assert!(
            e(None, &[(K8S_INDEX, "1"), (COUNT_VAR, "many")]).contains("SWRC_SHARD_COUNT = many")
        );
        assert!(e(Some("4"), &[]).contains("invalid --shard-count = 4"));
        assert!(e(Some("-2"), &[(K8S_INDEX, "0")]).contains("--shard-count = -2"));
    }
}
